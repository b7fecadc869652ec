# @package _global_
# The panofloor flow's default source: the `synthetic` plugin as it is, plus the home list that
# only makes sense for it (seeds, and `set`: multi-room homes, 512-wide panoramas, no pinhole
# sequences, merged into every home, suite homes included). Choosing another source
# (`scene_source=zind scene_source.path=DIR`) drops this file, so the batch is that one home.
defaults:
  - synthetic@scene_source
  - _self_
panofloor:
  homes:
    seeds: [3048]        # scene_source.<key>=<seed> each (one: the default run is the tour demo)
    set:
      kind: home
      panoramas: {width: 512}
      sequences: {count: 0}
