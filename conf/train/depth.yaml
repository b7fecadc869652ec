# @package _global_
# `doorway train depth`: the `net` depth network (pano_depth/net, plugins/panodepth/train_depth.py)
# on the synthetic homes. Settings: plugins/panodepth/train_settings.py DepthTrainConfig plus the
# homes' (flows/train/data.py HomesSettings); `doorway train depth --help` lists them.
#   doorway train depth out=DIR seed=0 steps=1000 batch=8 lr=2e-3 width=128
#   doorway train depth out=DIR limit=1 panofloor.homes.set.panoramas.width=64   # data override
#   doorway train depth -m lr=1e-3,2e-3 steps=200                                # one job each
defaults:
  - /train_schema/depth@settings
  - _self_
