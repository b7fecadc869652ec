# Wing wall: two full-height wall stubs (LEFT, RIGHT) flanking an opening, on a BASE floor slab.
kind: wing_wall
depth: 0.5            # metres along the passage (x)
opening_width: 1.8    # metres, the passage between LEFT and RIGHT
opening_offset: 0.0   # metres, lateral shift of the opening
width: null           # metres across (null: the wider anchor's width)
height: null          # metres (null: the taller anchor's height)
base_thickness: 0.1
prompt: null          # text prompt y (null: "a wing wall connecting two rooms")
