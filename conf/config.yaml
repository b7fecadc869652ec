# Doorway's primary config. Stage groups (inpainter, depth, renderer, ...) are filled by the
# plugins' ConfigStore entries; each flow preset in flow/ selects the plugins it needs.
defaults:
  - flow: transition
  - executor: local
  - _self_

seed: 0
# cache: "on" (read and write), "refresh" (recompute and overwrite), "off" (in memory only)
cache: "on"
cache_dir: ${oc.env:DOORWAY_CACHE,${oc.env:HOME}/.cache/doorway}
record:
  enabled: true
  images: true      # false: keep poses, metrics and decisions but no pixels
  downscale: 1      # integer factor applied to recorded images and depth
  cached: true      # also record steps whose results come from the cache
quiet: false
# BLAS (OpenBLAS / MKL) threads per process while a flow runs; 0 keeps the library default (one
# per core). The engine already runs steps, map elements and anchoring passes in parallel, and an
# idle OpenBLAS thread spins: with the default, the anchoring loop spent 240 ms of CPU per frame,
# with 1 thread 185 ms, same results (`doorway bench transition` measures both).
blas_threads: 1

hydra:
  run:
    dir: outputs/${flow.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${flow.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
