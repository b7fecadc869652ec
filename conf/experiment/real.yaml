# @package _global_
# PanoFloor on real captures (photographs without depth): the route `doorway eval floorplan`
# runs by default. Doorway's own photo route: `layout` depth (a classical room layout per
# photograph from its pose and the camera height, no weights), the `layouts` segmenter (rooms
# from those per-panorama outlines) and the `net` labeller (doors and windows; trained on the
# synthetic homes alone, torch), its doors placed from its labels. `flow=panofloor
# scene_source=zind` picks the same
# plugins by itself (pano_depth / pano_semantics `by_source`); this preset names them.
#   doorway eval floorplan DIR
#   doorway run +experiment=real scene_source=zind scene_source.path=DIR panofloor.homes.seeds=[] panofloor.homes.set=null
defaults:
  - override /flow: panofloor
  - override /pano_depth: layout
  - override /segmenter: layouts
  - override /pano_semantics: net
  - _self_
pano_semantics:
  place_doors: true
