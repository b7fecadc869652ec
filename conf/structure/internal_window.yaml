# Internal window: LEFT and RIGHT are walls with an interior window (wall below the sill and above
# the head), beside a walk-through opening.
kind: internal_window
depth: 0.4
opening_width: 1.8
opening_offset: 0.0
sill_height: 0.9      # metres
head_height: 2.0      # metres
width: null
height: null
base_thickness: 0.1
prompt: null
