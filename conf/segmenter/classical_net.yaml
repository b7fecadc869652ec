# The `classical` segmenter for density maps from `net` depth (`pano_depth=net segmenter=classical_net`):
# weaker walls accepted, outlines simplified harder, more walls snapped to the axes, weaker door
# gaps accepted. About 600 settings searched on the `net` maps of homes' train split, chosen on
# its val split + homes_dev; spike_turn_deg set by hand on the train split.
defaults:
  - classical
  - _self_
wall_contrast: 2.449  # classical: 3.0
floor_window_px: 13  # classical: 9
wall_min: 0.146  # classical: 0.05
room_dynamic: 0.467  # classical: 0.3
merge_wall_fraction: 0.551  # classical: 0.6
simplify_px: 4.873  # classical: 3.0
min_edge_px: 13.71  # classical: 9.0
collinear_deg: 24.182  # classical: 12.0
ridge_inward_px: 3.131  # classical: 4.0
ridge_outward_px: 2.677  # classical: 1.5
line_fit_min_iou: 0.767  # classical: 0.85
line_band_px: 3.104  # classical: 3.0
line_max_shift_px: 8.888  # classical: 6.0
corner_min_turn_deg: 40.021  # classical: 30.0
fitted_tolerance_px: 4.956  # classical: 5.0
snap_deg: 10.809  # classical: 8.0
wall_window_px: 3  # classical: 2
wall_reach: 1.511  # classical: 1.5
max_opening_width_px: 6.0  # classical: 4.0
door_ratio: 0.941  # classical: 0.8
window_shift_px: 0.525  # classical: 0.35
window_widening_px: 0.182  # classical: 0.2
door_max: 1.96  # classical: 2.2
window_min: 0.631  # classical: 0.6
window_max: 2.441  # classical: 2.5
spike_turn_deg: 150.0  # classical: 180.0 (chosen by hand on the training homes)
