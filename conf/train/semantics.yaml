# @package _global_
# `doorway train semantics`: the `net` door / window labeller (pano_semantics/net,
# plugins/panosemantics/train.py) on the homes' rendered labels. Settings:
# plugins/panosemantics/train_settings.py SemanticsTrainConfig plus the homes' (flows/train/data.py
# HomesSettings); `doorway train semantics --help` lists them.
#   doorway train semantics out=DIR seed=0 steps=2000 width=128 views_per_room=2 threads=2
#   doorway train semantics out=DIR class_weights=[1,2,4]
defaults:
  - /train_schema/semantics@settings
  - _self_
