# @package _global_
defaults:
  - /inpainter: ???  # chosen by each test: inpainter=NAME
flow:
  name: toy
  build: toyflow.build
toy:
  views: 3
  width: 64
  height: 48
  gain: 1.0
  fail_on: null
