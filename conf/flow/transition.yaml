# @package _global_
# TranSpace (seed 000): connect two scenes with a synthesized transition. `doorway run` runs this.
defaults:
  - /renderer: captured_views_320           # photographs of captured rooms, else raycast
  - /scene_source@scene_a: apartment_room   # the built-in pair (conf/scene_source/); any source:
  - /scene_source@scene_b: office_room      #   scene_source@scene_b=colmap scene_b.path=DIR
  - /capture@capture_a: fusion              # captures -> aligned mesh (TSDF); generated scenes pass
  - /capture@capture_b: fusion
  - /inpainter: blueprint
  - /depth: oracle
  - /video: blueprint
  - /localizer: sift_pnp
  - /anchoring_policy: bidirectional        # the passes and what follows them (meet_distance, closing)
  - /reconstructor: tsdf
  - /metric@metrics.psnr: psnr
  - /metric@metrics.ssim: ssim
  - /metric@metrics.lpips: lpips
  - /metric@metrics.epipolar: epipolar
  - /structure: wing_wall
  - _self_

flow:
  name: transition
  build: flows.transition.build
  settings: flows.transition.settings.SECTIONS  # types and ranges of its sections, checked before a run

layout:
  cut_a: null          # x (scene A's own frame) where A is cut; null: keep_fraction of it stays
  cut_b: null
  keep_fraction: 0.75
  placement: auto      # extent (keep_fraction) | geometry (free floor in front of a wall) | auto: geometry for captures
  free_strip: 2.0      # metres of floor in front of a wall scored as the transition's approach
  cut_inset: 0.3       # metres inside the chosen wall where a captured room is cut
  yaw_a: 0.0           # degrees, turn each anchor before cutting
  yaw_b: 0.0
  offset_a: 0.0        # metres along x (negative moves A away from T)
  offset_b: 0.0
  offset: [0.0, 0.0, 0.0]  # metres, moves the transition boxes

keyframes:             # shared intrinsics + where the keyframe cameras stand
  width: 320
  height: 240
  hfov_deg: 70.0
  camera_height: 1.5
  standoff: 1.6        # metres from the transition centre along x (front in A, rear in B)
  standoff_search: [1.2, 2.0, 0.9]
  lateral_offset: 0.3  # metres past the opening centre, away from the region
  lateral_search: [0.0, 0.7]
  arc_clearance: 0.2   # metres the arc keeps from the far side of the opening
  target_height: 0.7  # look slightly down: the anchors' floors carry texture
  target_inset: 0.5
  base_height: 2.2     # the BASE downward view's height
  base_y: null
  min_mask: 0.06
  min_anchor: 0.05
  min_anchor_balance: 0.3  # A and B pixel shares at least 1:3 (localization needs both)
  min_clearance: 0.5

selection:
  candidates: 3
  max_mae: 0.25        # metres: reject candidates whose aligned depth MAE inside M exceeds it
  choose: {}           # e.g. {LEFT_front: 2}: pick a candidate by index instead of the best
  levels: 5
  seed: 0
  keep_candidates: true

base:
  grid_m: 0.02
  max_tilt_deg: 5.0

anchoring:
  frames: 16           # frames of the first video per region (ends included)
  iterative: true      # false: one video, no re-generation (Table 2 "w/o Iterative Gen.")
  blending: true       # false: anchors are raw generated frames (Table 2 "w/o Vol. Blending")
  max_iterations: 4
  heldout_every: 4     # every 4th frame of the first video is held out for evaluation
  levels: 5
  seed: 0
  require_localized: true  # false: a region whose video never localizes reports 0 frames instead of failing
  concurrent_passes: true # forward and backward passes on two threads (same results as sequential)

evaluation: {}

export:
  flythrough_frames: 30
  fps: 15
