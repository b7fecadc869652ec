# The `ldm` denoiser (ldm_v3 weights, 1 step, residual) for the maps of +experiment=panofloor_net:
# only the positive part of its correction (density where the map saw too little, such as a wall
# ridge broken behind furniture), at 0.7 of its size. Chosen among 11 settings on homes' val
# split, homes_dev, homes_dev2 and homes_walls:
#   doorway run flow=panofloor +experiment=panofloor_net denoiser=ldm_walls
defaults:
  - ldm
  - _self_
correction: add
strength: 0.7
