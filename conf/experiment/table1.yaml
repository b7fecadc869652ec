# @package _global_
# Table 1 analogue: every method x every pair of the built-in 12-pair suite, one run
# per (method, pair); each run scores both regions (LEFT, RIGHT) of its pair.
#   doorway run +experiment=table1 -m                                  # local, joblib workers
#   doorway run +experiment=table1 -m hydra/launcher=submitit_slurm     # cluster (add partition etc.)
#   doorway report multirun/table1 --by baselines.method
# Shrink it from the command line, e.g. `baselines.pair=0,1 baselines.method=anchoring,colmap`.
defaults:
  - override /flow: baselines
  - override /hydra/launcher: joblib
  - _self_

quiet: true
record:
  enabled: false          # 60 runs: metrics and series only

baselines:
  timeout_s: 600          # a region slower than this is recorded as a failure

hydra:
  sweep:
    dir: multirun/table1/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${baselines.method}/${baselines.pair}
  sweeper:
    params:
      baselines.method: anchoring,forward_only,colmap,sift_chain,prescribed
      baselines.pair: range(0,12)
# the launcher keeps its defaults (joblib: one process per core), so hydra/launcher=submitit_slurm
# (or submitit_local) replaces it from the command line without edits
