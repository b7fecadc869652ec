# The transition flow's built-in scene A: one synthetic apartment room (seed 1). Only the mesh is
# used, so no sequences or panoramas are captured. Choosing another source for the slot
# (`scene_source@scene_a=colmap scene_a.path=DIR`) replaces all of this.
defaults:
  - synthetic
  - _self_
seed: 1
style: apartment
sequences: {count: 0}
panoramas: {per_room: 0}
