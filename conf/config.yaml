# Doorway's primary config. Stage groups (inpainter, depth, renderer, ...) are filled by the
# plugins' ConfigStore entries; each flow preset in flow/ selects the plugins it needs.
defaults:
  - flow: transition
  - executor: local
  - cache: "on"
  - _self_

seed: 0
# cache=on (read and write), cache=refresh (recompute and overwrite), cache=off (in memory only);
# cache.fingerprint=stat|content: how input files enter the step keys (conf/cache/).
cache_dir: ${oc.env:DOORWAY_CACHE,${oc.env:HOME}/.cache/doorway}
record:
  enabled: true
  images: true      # false: keep poses, metrics and decisions but no pixels
  downscale: 1      # integer factor applied to recorded images and depth
  cached: true      # also record steps whose results come from the cache
quiet: false
# A batch run (several homes) whose items partly fail exits 0 with one `failed:` line per item;
# strict=true makes any failed item exit 1. A run where every item failed always exits 1.
strict: false
# BLAS (OpenBLAS / MKL) threads per process while a flow runs; 0 keeps the library default (one
# per core). The engine already runs steps, map elements and anchoring passes in parallel, and an
# idle OpenBLAS thread spins: with the default, the anchoring loop spent 240 ms of CPU per frame,
# with 1 thread 185 ms, same results (`doorway bench transition` measures both).
blas_threads: 1

hydra:
  run:
    # the run id (process id, PID-N for a process's later runs) keeps two runs started in the
    # same second apart
    dir: outputs/${flow.name}/${now:%Y-%m-%d_%H-%M-%S}-${doorway_run_id:}
  sweep:
    dir: multirun/${flow.name}/${now:%Y-%m-%d_%H-%M-%S}-${doorway_run_id:}
    subdir: ${hydra.job.num}
  job:
    chdir: false
