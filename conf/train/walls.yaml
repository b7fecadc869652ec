# @package _global_
# `doorway train walls`: the `net` depth plugin's wall head (pano_depth/net,
# plugins/panodepth/train_walls.py) on the frozen depth network's features. Settings:
# plugins/panodepth/train_settings.py WallsTrainConfig plus the homes' (flows/train/data.py
# HomesSettings); `doorway train walls --help` lists them.
#   doorway train walls out=DIR seed=0 steps=5000 views_per_room=6 threads=2
#   doorway train walls out=DIR depth_weights=DIR/net.pt suite=homes_walls
defaults:
  - /train_schema/walls@settings
  - _self_
