# @package _global_
# PanoFloor on real captures (photographs without depth): the route `doorway eval floorplan`
# runs by default. Doorway's own photo route: `layout` depth (a classical room layout per
# photograph from its pose and the camera height, no weights), the `layouts` segmenter (rooms
# from those per-panorama outlines) and `by_source`'s labels for photographs (`net`, trained on
# the synthetic homes alone, its doors placed; `layout` when torch is not installed).
# `flow=panofloor scene_source=zind` picks the same plugins by itself (pano_depth /
# pano_semantics `by_source`); this preset names the first two.
#   doorway eval floorplan DIR
#   doorway run +experiment=real scene_source=zind scene_source.path=DIR panofloor.homes.seeds=[] panofloor.homes.set=null
defaults:
  - override /flow: panofloor
  - override /pano_depth: layout
  - override /segmenter: layouts
  - _self_
