# The transition flow's renderer: captured rooms are coloured from their photographs
# (captured_views, image-based: `doorway eval anchors` measures it against the TSDF's colours),
# everything else is ray cast with textures baked at 400k texels per material, plenty at 320x240
# and 3x faster to bake than raycast's default. A generated scene has no photographs, so it
# renders exactly as `raycast` would. renderer=raycast (or any renderer) replaces it.
defaults:
  - captured_views
  - _self_

base_settings:
  max_texels: 400000
