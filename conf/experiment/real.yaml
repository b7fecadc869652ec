# @package _global_
# PanoFloor on real captures (photographs without depth): the route `doorway eval floorplan`
# runs by default. Today the learned route of +experiment=panofloor_net (`net` depth with its
# wall head, the `net` labeller's windows and doors, segmenter classical_walls).
#   doorway eval floorplan /data/zind/sample_tour/000
#   doorway run +experiment=real scene_source=zind scene_source.path=DIR panofloor.homes.seeds=[] panofloor.homes.set=null
defaults:
  - panofloor_net
  - _self_
