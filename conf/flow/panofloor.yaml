# @package _global_
# PanoFloor (seed 002). Part 1 (Sec. 4): panoramas -> depth -> density map -> denoise -> floorplan.
# Part 2 (Secs. 5-6): door graph -> optimised paths -> MCOP stereo + 360 videos -> tour export.
#   doorway run flow=panofloor                                   # 1 synthetic home -> tour (docs/tour.md)
#   doorway run flow=panofloor panofloor.homes.suite=homes panofloor.homes.split=test
#   doorway run -m flow=panofloor denoiser=none,classical,ldm    # the denoising ablation (ldm: torch)
#   doorway run flow=panofloor scene_source=zind scene_source.path=DIR   # photographs: the real-photo route
defaults:
  # by what the source provides: with a ground-truth range `oracle` depth (labels: `net` for a
  # generated home, `none` for Structured3D); for
  # photographs alone (ZInD) `layout` depth and labels (the real-photo route, docs/panofloor.md
  # "Real photographs"), whose room outlines the segmenter then uses. Logged per home; name a
  # plugin (pano_depth=net) or set pano_depth.photos=... to choose otherwise.
  - /pano_depth: by_source
  - /density_map: roomformer  # the point-density map (density_map.size, min_range, xy_step, ...)
  - /denoiser: none        # the classical baseline lowers F1 here (docs/results.md)
  - /segmenter: classical  # with room outlines from the depth stage: rooms from them (segmenter.outlines)
  - /pano_semantics: by_source  # net: windows and door checks from labelled panoramas (the openings stage)
  - /openings: labelled          # openings from the labels (plugins/openings/labelled.py; openings.doors_from_labels, ...)
  - /metric@metrics.floorplan: floorplan
  - /metric@metrics.depth: depth
  - /renderer: raycast                       # ground-truth renders for the view-synthesis scores
  - /graph_builder: door_graph                # the navigation graph (graph_builder.room_links, bridges, ...)
  - /path_planner: hermite_annealing
  - /path_planner@path_baseline: straight    # the seed's Fig. 8 baseline, scored alongside
  - /view_synth: forward_warp               # stereo and the view-synthesis scores
  - /view_synth@video_synth: forward_warp   # transition video frames (two per frame: kept cheaper)
  - /upsampler: bicubic
  - /exporter: tour
  - /metric@metrics.psnr: psnr
  - /metric@metrics.ssim: ssim
  - _self_
  # after _self_: the preset's home list (panofloor.homes.seeds, set) replaces the empty one below
  - /scene_source: synthetic_homes  # synthetic homes; scene_source=zind scene_source.path=DIR: one ZInD home

view_synth:
  supersample: 2           # anti-aliased forward warping (+0.5 dB at 0.25 m, ~2x time; docs/tour.md)
video_synth:
  supersample: 1           # video frames: two syntheses each, so the default run stays < 3 min

flow:
  name: panofloor
  build: flows.panofloor.build
  settings: flows.panofloor.settings.SECTIONS  # types and ranges of its sections, checked before a run

panofloor:
  homes:
    suite: null          # a scene suite (conf/suite/NAME.yaml), e.g. homes
    split: test          # its split: train | val | test | all
    seeds: []            # extra homes: scene_source.<key>=<seed> each (synthetic_homes: [3048])
    key: seed
    overrides: []        # extra homes as explicit scene-source overrides
    limit: null          # keep the first N homes
    set: {}              # merged into every home's scene-source config (synthetic_homes: kind home, ...)
                         # none of suite, seeds, overrides: one home, the source as configured
  input:
    inside_tolerance: 0.3   # metres: a camera farther than this outside every GT room is an error
    per_room: null          # keep the first N panoramas of each room (primary first); null: all
  density:                  # the map's grid and voxels: density_map.size, min_range, ...
    source: predicted       # predicted | exact: the full map from the ground-truth range, on the
                            # predicted map's grid (the ceiling of any denoiser; a diagnostic)
    exact_drop_beyond: 0.0  # with source=exact: drop what lies beyond the true walls, as
                            # pano_depth.drop_beyond drops it from `net` depth (0 = keep all)
  clutter:
    threshold: 0.1          # the seed's 10 % occurrence threshold on the below-horizon map
    wall_margin: 0.15       # metres along room outlines that are wall, not clutter
    min_area: 0.1           # square metres
    capture_radius: 0.3     # metres around every capture position that are never clutter (the camera stood there)
  tour:
    enabled: true          # false: part 1 only
    floorplan: predicted   # graph on the predicted floorplan | reference (ground truth)
    reverse: true          # plan each node pair once; the way back is the same path reversed
    max_homes: 1           # stereo, videos and the view-synthesis scores for the first N homes (null: all; a tour's floors count once)
    stereo:
      head_radius: 0.10    # metres
      ipd: 0.065           # metres
      slice_deg: 56.0      # slice per eye view covering both eyes -> 19 views
      blend_deg: 6.0       # neighbouring slices cross-faded over this much longitude (0: hard seams)
      width: 512           # stereo pairs at most this wide (wider captures are downscaled; 19 views per node)
      mono_width: 2048     # mono panoramas (the photo, turned world-aligned) at most this wide
      quality: 90          # JPEG
      max_homes: ${..max_homes}
    video:
      fps: 30
      speed: 1.5           # metres per second along the path (walking pace; frames = length / speed * fps)
      width: 1024          # output width (> synthesis width: upsampler)
      synth_width: 512     # frames synthesised at most this wide (wider captures are downscaled first)
      crf: 23              # libx264 quality
      max_homes: ${..max_homes}
    eval:
      views: 3             # target views per node and distance band (PNVS: 3 at 0.2-0.3 m, 3 at 1-2 m)
      margin: 0.3          # metres the targets keep from the room outline
      max_homes: ${..max_homes}
