# @package _global_
# `doorway train density`: the `ldm` denoiser (denoiser/ldm, plugins/density/ldm_train.py) on
# (noisy, GT) density-map pairs. Settings: plugins/density/train_settings.py LdmTrainConfig plus
# the pairs' (flows/train/density.py DensitySettings); `doorway train density --help` lists them.
# With `out` unset the weights go to outputs/train/density/ldm.pt.
#   doorway train density out=DIR seed=0 ae_from=plugins/density/weights/ldm_v3.pt unet_patch=1 \
#       depth=[oracle,net] balance_depth=true unet_zero_out=true last_t_share=0.5 val_steps=1 \
#       net_views=4 diffusion_steps=4000
#   doorway train density diagnose=WEIGHTS out=DIR    # trains nothing: where the denoiser loses
defaults:
  - /train_schema/density@settings
  - _self_
