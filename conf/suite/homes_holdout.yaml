# Built-in suite: 100 held-out homes (seeds 3300-3399), made with exactly the settings of the
# `homes` suite (conf/suite/homes.yaml), outside every other suite's seeds. No model, preset or
# setting is trained, tuned or chosen on them: each shipped preset is run here once, for figures
# on homes no choice has seen (docs/results.md).
#   doorway run flow=panofloor panofloor.homes.suite=homes_holdout panofloor.homes.split=holdout
name: homes_holdout
description: 100 held-out homes, never used for any choice (homes-suite settings, seeds 3300-3399)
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
  holdout: [3300, 3400]
