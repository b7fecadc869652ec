# Built-in suite: 12 scene pairs for the transition flow (TranSpace), generated on demand.
# Each pair is two `synthetic` scene-source configs captured "separately" (different seeds, so
# different materials and light). 6 same-style pairs, 6 cross-style pairs.
# Read with flows.scenes.load_suite("transition_pairs"); preview with
#   doorway scenes preview transition_pairs/same-apartment-0
name: transition_pairs
description: 12 single-room pairs (6 same-style, 6 cross-style) for transition synthesis
base:
  kind: room
  room_size: [3.5, 5.5]
  clutter: 6
  posters: 3
  windows: 1
pairs:
  - {name: same-apartment-0, type: same, a: {seed: 1101, style: apartment}, b: {seed: 1102, style: apartment}}
  - {name: same-apartment-1, type: same, a: {seed: 1103, style: apartment, room_size: [4.0, 6.0]}, b: {seed: 1104, style: apartment}}
  - {name: same-office-0, type: same, a: {seed: 1201, style: office}, b: {seed: 1202, style: office}}
  - {name: same-office-1, type: same, a: {seed: 1203, style: office, room_size: [4.0, 6.0]}, b: {seed: 1204, style: office}}
  - {name: same-gallery-0, type: same, a: {seed: 1301, style: gallery}, b: {seed: 1302, style: gallery}}
  - {name: same-gallery-1, type: same, a: {seed: 1303, style: gallery, room_size: [4.5, 6.5]}, b: {seed: 1304, style: gallery}}
  - {name: cross-apartment-office-0, type: cross, a: {seed: 2101, style: apartment}, b: {seed: 2102, style: office}}
  - {name: cross-apartment-office-1, type: cross, a: {seed: 2103, style: office}, b: {seed: 2104, style: apartment}}
  - {name: cross-apartment-gallery-0, type: cross, a: {seed: 2201, style: apartment}, b: {seed: 2202, style: gallery}}
  - {name: cross-apartment-gallery-1, type: cross, a: {seed: 2203, style: gallery}, b: {seed: 2204, style: apartment}}
  - {name: cross-office-gallery-0, type: cross, a: {seed: 2301, style: office}, b: {seed: 2302, style: gallery}}
  - {name: cross-office-gallery-1, type: cross, a: {seed: 2303, style: gallery}, b: {seed: 2304, style: office}}
