# Built-in suite: 100 more homes for training the `net` plugin's wall head (seeds 3200-3299), made
# with exactly the settings of the `homes` suite (conf/suite/homes.yaml), outside its seed range and
# those of homes_dev and homes_dev2. The depth network was trained on homes' train split, so a
# head trained here sees the errors it makes on new homes. Session 9 trained one (val columns
# more than 10 % off: 7.4 % -> 6.5 %), but through the maps it did not beat the shipped head, which
# was trained on homes' train split; it was not shipped (docs/panofloor.md, "Wall head").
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
