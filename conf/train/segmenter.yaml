# @package _global_
# `doorway train segmenter`: the `classical` segmenter's thresholds searched on the maps the
# panofloor flow makes with the overrides given (flows/train/segmenter.py), written as a preset.
# Settings: SegmenterTrainConfig there; `doorway train segmenter --help` lists them.
#   doorway train segmenter pano_depth=net denoiser=none out=conf/segmenter/classical_mine.yaml \
#       select=[val,dev:homes_dev] log=LOG
defaults:
  - /train_schema/segmenter@settings
  - _self_
