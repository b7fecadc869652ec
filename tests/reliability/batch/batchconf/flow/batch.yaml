# @package _global_
flow:
  name: batch
  build: batchflow.build
batch:
  files: []
  sleep_s: 0.0
