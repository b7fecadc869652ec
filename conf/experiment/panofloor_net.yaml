# @package _global_
# PanoFloor part 1 with the learned stages (issue 6): `net` depth, the segmenter preset tuned for
# its maps, and the `net` labeller's windows and door checks (docs/panofloor.md, "Openings from
# labelled panoramas"). Needs torch (`pip install 'doorway[torch]'`).
#   doorway run +experiment=panofloor_net panofloor.homes.suite=homes panofloor.homes.split=test
defaults:
  - override /flow: panofloor
  - override /pano_depth: net
  - override /segmenter: classical_net
  - override /pano_semantics: net
  - _self_
