# @package _global_
# Learned pose: the kornia learned matcher (localizer `learned_pnp`: LoFTR, or DISK +
# LightGlue, then the same space-balanced gated PnP as sift_pnp) in both localizer slots of the
# baselines flow: Progressive Anchoring's frame localizer, and the frame-to-frame chain estimator
# added here as `learned_chain` (the sift_chain estimator with localizer=learned_pnp).
#   doorway run +experiment=learned_pose localizer.weights=/path/to/loftr_indoor.ckpt
#   doorway run +experiment=learned_pose localizer.weights=/path/to/loftr_indoor.ckpt baselines.method=learned_chain
#   doorway run +experiment=learned_pose localizer.local_files_only=false      # let kornia download "indoor"
# Needs `pip install 'doorway[kornia]'`; the chain reuses the localizer's weights and device.
defaults:
  - /pose_estimator@estimators.learned_chain: sift_chain
  - override /flow: baselines
  - override /localizer: learned_pnp
  - _self_

baselines:
  method: anchoring   # anchoring | forward_only | learned_chain | colmap | sift_chain | prescribed
  end_gap_for: [forward_only, colmap, sift_chain, learned_chain]  # the chain starts at the front keyframe

estimators:
  learned_chain:
    localizer: learned_pnp
    localizer_settings:
      min_balance: 0.0    # raw frames carry no A/B labels (as sift_chain): no balance gate
      cap_floor: 1000000  # ... and no cap on the dominant space
      matcher: ${localizer.matcher}
      weights: ${localizer.weights}
      feature_weights: ${localizer.feature_weights}
      model_config: ${localizer.model_config}
      resolution: ${localizer.resolution}
      device: ${localizer.device}
      dtype: ${localizer.dtype}
      local_files_only: ${localizer.local_files_only}
