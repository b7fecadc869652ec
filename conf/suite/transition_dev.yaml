# Development pairs for the transition flow: the settings tuned on the transition flow are chosen
# on these 6 pairs, never on the reported suite (transition_pairs.yaml, whose seeds they share
# none of). Same base as the reported suite; 3 same-style, 3 cross-style.
#   python -m flows.transition.suite --suite transition_dev --variants full [KEY=VALUE ...]
name: transition_dev
description: 6 single-room development pairs (3 same-style, 3 cross-style), disjoint from transition_pairs
base:
  kind: room
  room_size: [3.5, 5.5]
  clutter: 6
  posters: 3
  windows: 1
pairs:
  - {name: dev-same-apartment, type: same, a: {seed: 5101, style: apartment}, b: {seed: 5102, style: apartment}}
  - {name: dev-same-office, type: same, a: {seed: 5201, style: office, room_size: [4.0, 6.0]}, b: {seed: 5202, style: office}}
  - {name: dev-same-gallery, type: same, a: {seed: 5301, style: gallery}, b: {seed: 5302, style: gallery}}
  - {name: dev-cross-apartment-office, type: cross, a: {seed: 5401, style: apartment}, b: {seed: 5402, style: office}}
  - {name: dev-cross-apartment-gallery, type: cross, a: {seed: 5501, style: gallery}, b: {seed: 5502, style: apartment}}
  - {name: dev-cross-office-gallery, type: cross, a: {seed: 5601, style: office}, b: {seed: 5602, style: gallery}}
