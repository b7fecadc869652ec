# Built-in suite: 24 more homes for model selection (seeds 3124-3147), made with exactly the
# settings of the `homes` suite (conf/suite/homes.yaml), outside its and homes_dev's seed ranges.
#   doorway run flow=panofloor panofloor.homes.suite=homes_dev2 panofloor.homes.split=dev2
name: homes_dev2
description: 24 more held-out homes for model selection (homes-suite settings, seeds 3124-3147)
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
  dev2: [3124, 3148]
