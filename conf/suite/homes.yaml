# Built-in suite: 100 multi-room homes for the panorama flow (PanoFloor), generated on demand.
# Entry `home<seed>` is a `synthetic` config with kind=home, seed=<seed>; its style cycles
# through `styles` (seed modulo 3) and its room count through `rooms` (seed modulo the list).
# Splits are half-open seed ranges [start, stop). train and val are fixed: the `net` depth model
# and the `ldm` denoiser were trained on them (their weight cards list those homes); test holds
# the >= 50 homes the floorplan targets are measured on.
# Read with flows.scenes.load_suite("homes"); preview with doorway scenes preview homes/home3000
name: homes
description: 100 multi-room homes with train/val/test splits (40/8/52) for floorplan reconstruction
base:
  kind: home
  room_size: [3.0, 5.0]
  clutter: 5
  posters: 2
  windows: 1
  slanted_walls: 0.3
  sequences: {count: 0}
  panoramas: {per_room: 1, width: 1024}
styles: [apartment, office, gallery]
rooms: [3, 4, 5, 6]
splits:
  train: [3000, 3040]
  val: [3040, 3048]
  test: [3048, 3100]
