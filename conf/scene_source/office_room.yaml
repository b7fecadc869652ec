# The transition flow's built-in scene B: one synthetic office room (seed 2), mesh only.
# Choosing another source for the slot (`scene_source@scene_b=colmap scene_b.path=DIR`)
# replaces all of this.
defaults:
  - synthetic
  - _self_
seed: 2
style: office
sequences: {count: 0}
panoramas: {per_room: 0}
