# @package _global_
# PanoFloor part 1 with the learned stages: `net` depth with its wall head (the floor flattened,
# what is seen through openings dropped), the segmenter preset tuned for those maps
# (`classical_walls`), and the `net` labeller's windows, door checks and doors. Needs torch
# (`pip install 'doorway[torch]'`); which data chose each value: docs/results.md.
#   doorway run +experiment=panofloor_net panofloor.homes.suite=homes panofloor.homes.split=test
defaults:
  - override /flow: panofloor
  - override /pano_depth: net
  - override /segmenter: classical_walls
  - override /pano_semantics: net
  - _self_
pano_depth:
  wall_head: true
  flatten_floor: true
  drop_beyond: 0.2
openings:
  doors_from_labels: true
