# The `ldm` denoiser (the committed ldm_v3 weights, 1 step, residual) for the maps of
# +experiment=panofloor_net (`net` depth with its wall head, flatten_floor, drop_beyond 0.2):
# only the correction's positive part (density put where the map saw too little, such as a
# wall ridge broken where furniture hid the wall's foot), at 0.7 of its size. Those maps hold
# little spurious density (drop_beyond removes most of it), and v3's negative corrections were
# learned on older maps: on the 156 selection homes they alone (`remove`) cost 0.015 openings
# F1. Chosen in session 12 among 11 settings on val, homes_dev, homes_dev2 and homes_walls; on
# the test split and the 100 held-out homes it ties plain (docs/panofloor.md, `ldm`,
# "Session 12: one sign of the correction"):
#   doorway run flow=panofloor +experiment=panofloor_net denoiser=ldm_walls
defaults:
  - ldm
  - _self_
correction: add
strength: 0.7
