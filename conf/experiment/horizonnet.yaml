# @package _global_
# Layouts from another model as the baseline route: HorizonNet-format predictions, one JSON per
# panorama in pano_depth.path (plugins/panodepth/layout_json.py), give the range (floor, walls,
# ceiling) and the door / window spans (plugins/panosemantics/layout_json.py); the flow places
# the doors from those labels. Segmenter classical_exact: its settings were tuned on exact-range
# synthetic maps, which planar layout ranges resemble (not chosen on real data).
#   doorway eval floorplan ZIND_HOME --route horizonnet pano_depth.path=PREDICTIONS
defaults:
  - override /flow: panofloor
  - override /pano_depth: layout_json
  - override /pano_semantics: layout_json
  - override /segmenter: classical_exact
  - _self_
pano_semantics:
  path: ${pano_depth.path}
openings:
  doors_from_labels: true
