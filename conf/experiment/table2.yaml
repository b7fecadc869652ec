# @package _global_
# Table 2 analogue: Progressive Anchoring and its two ablations (w/o iterative
# generation, w/o volumetric blending) on the first 6 pairs of the built-in suite.
#   doorway run +experiment=table2 -m
#   doorway run +experiment=table2 -m hydra/launcher=submitit_slurm
#   doorway report multirun/table2 --by baselines.ablation
defaults:
  - override /flow: baselines
  - override /hydra/launcher: joblib
  - _self_

quiet: true
record:
  enabled: false

baselines:
  method: anchoring
  timeout_s: 600

hydra:
  sweep:
    dir: multirun/table2/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${baselines.ablation}/${baselines.pair}
  sweeper:
    params:
      baselines.ablation: none,no_iterative,no_blending
      baselines.pair: range(0,6)
