# Pony wall: half-height walls (LEFT, RIGHT) beside an opening, open above.
kind: pony_wall
depth: 0.4
opening_width: 1.8
opening_offset: 0.0
wall_height: 1.1      # metres
width: null
height: null
base_thickness: 0.1
prompt: null
