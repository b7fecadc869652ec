"""`doorway train`: the project's own training flows for its offline learned defaults.

    doorway train depth [OPTIONS]     the `net` panoramic depth network (plugins/panodepth)
    doorway train density [OPTIONS]   the `ldm` density-map denoiser (plugins/density)
    doorway train semantics [OPTIONS] the `net` door / window labeller (plugins/panosemantics)
    doorway train walls [OPTIONS]     the `net` depth plugin's wall head (plugins/panodepth)
    doorway train segmenter [OVERRIDES] --out FILE   the `classical` segmenter's thresholds for
                                      one kind of map, as a segmenter preset (conf/segmenter)

Each trains on the synthetic homes of conf/suite/homes.yaml (train split) from an explicit seed
and writes small weights plus a JSON card (command, seed, data, losses, time) next to them, so a
committed weight file says how to reproduce it. `doorway train NAME --help` lists the options.
"""

from __future__ import annotations

import importlib

from engine.errors import ConfigError, did_you_mean

TRAINERS = {
    "depth": "flows.train.depth:main",
    "density": "flows.train.density:main",
    "segmenter": "flows.train.segmenter:main",
    "semantics": "flows.train.semantics:main",
    "walls": "flows.train.walls:main",
}


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(__doc__.strip())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in TRAINERS:
        raise ConfigError(f"doorway train: unknown trainer '{name}'{did_you_mean(name, list(TRAINERS))}; "
                          f"trainers: {', '.join(TRAINERS)}")
    module, _, attr = TRAINERS[name].partition(":")
    return int(getattr(importlib.import_module(module), attr)(rest) or 0)
