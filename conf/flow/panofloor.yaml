# @package _global_
# PanoFloor part 1 (seed 002, Sec. 4): panoramas -> depth -> density map -> denoise -> floorplan.
#   doorway run flow=panofloor                                   # 2 synthetic homes, oracle depth
#   doorway run flow=panofloor panofloor.homes.suite=homes panofloor.homes.split=test
#   doorway run -m flow=panofloor denoiser=none,classical        # the denoising ablation
defaults:
  - /scene_source: synthetic
  - /pano_depth: oracle
  - /denoiser: none        # the classical baseline lowers F1 here (docs/results.md)
  - /segmenter: classical
  - /metric@metrics.floorplan: floorplan
  - /metric@metrics.depth: depth
  - _self_

flow:
  name: panofloor
  build: flows.panofloor.build

panofloor:
  homes:
    suite: null          # a scene suite (conf/suite/NAME.yaml), e.g. homes
    split: test          # its split: train | val | test | all
    seeds: [3048, 3049]  # extra homes: scene_source.<key>=<seed> each
    key: seed
    overrides: []        # extra homes as explicit scene-source overrides
    limit: null          # keep the first N homes
    set:                 # merged into every home's scene-source config ({} for ZInD/Structured3D)
      kind: home
      panoramas: {width: 512}
      sequences: {count: 0}
  input:
    inside_tolerance: 0.3   # metres: a camera farther than this outside every GT room is an error
  density:
    size: 256
    min_range: 0.5
    xy_step: 0.01
    z_step: 0.1
    pad: 0.1
    floor_band: 0.1         # metres above the floor bin left out of the clutter map
  clutter:
    threshold: 0.1          # the seed's 10 % occurrence threshold on the below-horizon map
    wall_margin: 0.15       # metres along room outlines that are wall, not clutter
    min_area: 0.1           # square metres
