# @package _global_
# Baselines: pose-estimation methods on the same generated videos as the transition flow.
#   doorway run flow=baselines baselines.method=colmap baselines.pair=3
# Everything upstream (scenes, keyframes, the one video per region) is the transition preset, so
# the two flows share cached steps; this file adds the estimator slots and two pose metrics.
defaults:
  - transition
  - /pose_estimator@estimators.colmap: colmap
  - /pose_estimator@estimators.sift_chain: sift_chain
  - /pose_estimator@estimators.prescribed: prescribed
  - /metric@metrics.pose: pose
  - /metric@metrics.end_gap: end_gap
  - _self_

flow:
  name: baselines
  build: flows.baselines.build
  settings: flows.baselines.settings.SECTIONS  # types and ranges of its sections, checked before a run

baselines:
  method: anchoring   # anchoring | forward_only | a slot under `estimators` (colmap, sift_chain, prescribed)
  pair: null          # a pair of conf/suite/transition_pairs.yaml (index or name); null: scene_a/scene_b as configured
  ablation: none      # none | no_iterative | no_blending: anchoring.iterative / anchoring.blending off (Table 2)
  timeout_s: 0        # seconds per region; a method slower than this is recorded as failed (0: no limit)
  end_gap_for: [forward_only, colmap, sift_chain]  # methods whose poses start at the front keyframe only

