# Built-in suite: 24 homes for model selection (seeds 3100-3123), made with exactly the settings
# of the `homes` suite (conf/suite/homes.yaml) outside its seed range, so no shipped model was
# trained on them; the `ldm` weights and the segmenter presets were chosen on them.
#   doorway run flow=panofloor panofloor.homes.suite=homes_dev panofloor.homes.split=dev
name: homes_dev
description: 24 held-out homes for model selection (homes-suite settings, seeds 3100-3123)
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
  dev: [3100, 3124]
