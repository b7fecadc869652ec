# Built-in suite: 100 homes (seeds 3200-3299) made with exactly the settings of the `homes` suite
# (conf/suite/homes.yaml), outside the seeds of homes, homes_dev and homes_dev2: homes the depth
# network was not trained on, for training a wall head on its errors there, and for selection.
#   doorway train walls --suite homes_walls --seed 0 --steps 5000 --views-per-room 6 --threads 2 --out DIR
name: homes_walls
description: 100 training homes for the wall head (homes-suite settings, seeds 3200-3299)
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
  train: [3200, 3300]
  val: [3040, 3048]  # the homes suite's val homes (same seeds, same settings), for comparable cards
