# The `classical` segmenter for the maps of +experiment=panofloor_net (`net` depth with its wall
# head, flatten_floor, drop_beyond 0.2). Searched on homes_dev (222 settings, seed 0), chosen on
# homes' val split + homes_dev2 (`doorway train segmenter`); the last five settings by hand (below):
#   doorway train segmenter +experiment=panofloor_net pano_depth.wall_head=true pano_depth.flatten_floor=true pano_depth.drop_beyond=0.2 --suite homes_dev --split dev --select val:homes --select dev2:homes_dev2 --include classical_net --random 40 --rounds 3 --perturb 15 --keep 4 --workers 2 --seed 0 --out conf/segmenter/classical_walls.yaml
defaults:
  - classical
  - _self_
wall_contrast: 2.567  # classical: 3.0
floor_window_px: 13  # classical: 9
wall_min: 0.116  # classical: 0.05
wall_speck_px: 256  # classical: 48
room_dynamic: 0.375  # classical: 0.3
merge_wall_fraction: 0.682  # classical: 0.6
merge_tolerance_px: 2  # classical: 1
min_room_area: 2.528  # classical: 3.0
simplify_px: 3.713  # classical: 3.0
min_edge_px: 15.712  # classical: 9.0
collinear_deg: 15.4  # classical: 12.0
ridge_inward_px: 3.59  # classical: 4.0
ridge_outward_px: 2.418  # classical: 1.5
line_fit_min_iou: 0.871  # classical: 0.85
line_band_px: 2.388  # classical: 3.0
line_max_shift_px: 9.462  # classical: 6.0
corner_min_turn_deg: 32.448  # classical: 30.0
fitted_tolerance_px: 8.534  # classical: 5.0
spike_turn_deg: 131.205  # classical: 180.0
snap_deg: 7.722  # classical: 8.0
wall_window_px: 3  # classical: 2
wall_reach: 1.828  # classical: 1.5
max_opening_width_px: 5.367  # classical: 4.0
door_ratio: 0.878  # classical: 0.8
window_shift_px: 0.59  # classical: 0.35
window_widening_px: 0.366  # classical: 0.2
door_min: 0.466  # classical: 0.6
door_max: 2.144  # classical: 2.2
window_min: 0.517  # classical: 0.6
window_max: 2.0  # classical: 2.5
# Chosen by hand on val, homes_dev and homes_dev2 (56 homes):
support_snap_ratio: 1.0  # classical: 0 (off); among 0.85 / 1.0 / 1.2
corner_cut_px: 40.0  # classical: 0 (off); chosen the same way among 30 / 40 / 50 / 80
corner_cut_edges: 2  # classical: 1; chosen on val, homes_dev2 and homes_dev among 1 / 2 / 3 (2 and 3 tie)
# Chosen on those 56 homes and homes_walls (156 homes):
pair_snap_deg: 14.0  # classical: 0 (off); among 10-20
clash_fallback_single: true  # classical: false
