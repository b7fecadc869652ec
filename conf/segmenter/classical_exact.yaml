# The `classical` segmenter for maps from the exact range (panofloor.density.source=exact,
# exact_drop_beyond 0.2, with +experiment=panofloor_net): the denoiser's ceiling judged with
# thresholds of its own. Searched on homes_dev (222 settings, seed 0), chosen on homes' val split
# + homes_dev2:
#   doorway train segmenter +experiment=panofloor_net panofloor.density.source=exact panofloor.density.exact_drop_beyond=0.2 --suite homes_dev --split dev --select val:homes --select dev2:homes_dev2 --include classical_walls --random 40 --rounds 3 --perturb 15 --keep 4 --workers 2 --seed 0 --out conf/segmenter/classical_exact.yaml
defaults:
  - classical
  - _self_
wall_contrast: 2.567  # classical: 3.0
floor_window_px: 13  # classical: 9
wall_min: 0.098  # classical: 0.05
room_dynamic: 0.351  # classical: 0.3
merge_wall_fraction: 0.676  # classical: 0.6
merge_tolerance_px: 2  # classical: 1
min_room_area: 2.528  # classical: 3.0
simplify_px: 3.713  # classical: 3.0
min_edge_px: 14.03  # classical: 9.0
collinear_deg: 13.487  # classical: 12.0
ridge_inward_px: 2.82  # classical: 4.0
ridge_outward_px: 2.564  # classical: 1.5
line_fit_min_iou: 0.889  # classical: 0.85
line_band_px: 2.388  # classical: 3.0
line_max_shift_px: 7.687  # classical: 6.0
corner_min_turn_deg: 30.07  # classical: 30.0
fitted_tolerance_px: 8.534  # classical: 5.0
spike_turn_deg: 131.205  # classical: 180.0
snap_deg: 7.722  # classical: 8.0
support_snap_ratio: 0.877  # classical: 0.0
corner_cut_px: 37.412  # classical: 0.0
corner_cut_edges: 2  # classical: 1
pair_snap_deg: 13.493  # classical: 0.0
clash_fallback_single: True  # classical: False
wall_window_px: 3  # classical: 2
wall_reach: 1.878  # classical: 1.5
max_opening_width_px: 6.144  # classical: 4.0
door_ratio: 0.852  # classical: 0.8
window_shift_px: 0.547  # classical: 0.35
window_widening_px: 0.366  # classical: 0.2
door_min: 0.559  # classical: 0.6
door_max: 1.985  # classical: 2.2
window_min: 0.517  # classical: 0.6
window_max: 2.411  # classical: 2.5
