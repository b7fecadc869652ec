# @package _global_
# PanoFloor on real captures (photographs without depth): the route `doorway eval floorplan`
# runs by default. Doorway's own photo route: `layout` depth (a classical room layout per
# photograph from its pose and the camera height, no weights) and the `layouts` segmenter (rooms
# from those per-panorama outlines). No labeller: doors and windows come from the density map.
#   doorway eval floorplan DIR
#   doorway run +experiment=real scene_source=zind scene_source.path=DIR panofloor.homes.seeds=[] panofloor.homes.set=null
defaults:
  - override /flow: panofloor
  - override /pano_depth: layout
  - override /segmenter: layouts
  - _self_
