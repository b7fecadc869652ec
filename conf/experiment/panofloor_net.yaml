# @package _global_
# PanoFloor part 1 with the learned stages (issue 6): `net` depth with its wall head (and, with
# walls that can be trusted, the floor flattened and what is seen through openings dropped), the
# segmenter preset tuned for those maps, and the `net` labeller's windows and door checks
# (docs/panofloor.md, "Wall head" and "Openings from labelled panoramas"), doors placed from the
# labelled door pixels too (session 10: the wall head's maps show few door gaps). Needs torch
# (`pip install 'doorway[torch]'`).
#   doorway run +experiment=panofloor_net panofloor.homes.suite=homes panofloor.homes.split=test
# Session 7's experiment (no wall head, `classical_net`) is
#   +experiment=panofloor_net segmenter=classical_net pano_depth.wall_head=false
#   pano_depth.flatten_floor=false pano_depth.drop_beyond=0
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
panofloor:
  openings:
    doors_from_labels: true
