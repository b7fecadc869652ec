"""`doorway scenes`: the built-in scene suites and a contact-sheet preview of any scene.

    doorway scenes list [SUITE]                       suites, or one suite's entries
    doorway scenes preview NAME [KEY=VALUE ...] [--out FILE]

NAME is `SUITE/ENTRY` (e.g. `transition_pairs/same-office-0`, `homes/home3007`) or `synthetic`;
KEY=VALUE pairs override the `synthetic` settings (`seed=3 kind=home rooms=5 style=office
sequences.width=640`). The sheet shows a few pinhole renders, one panorama and a top-down
floorplan (rooms, doors, windows, clutter, capture positions) per scene.

Suites live in conf/suite/NAME.yaml (read through importlib.resources, so they work from an
installed wheel); `load_suite` and `suite_entries` give flows the same configs.
"""

from __future__ import annotations

import argparse
import copy
import importlib.resources
import os

import yaml

from engine.errors import ConfigError, did_you_mean

SUITE_PACKAGE = "conf"


# -- suites ---------------------------------------------------------------------------------------


def available_suites() -> list[str]:
    folder = importlib.resources.files(SUITE_PACKAGE) / "suite"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_suite(name: str) -> dict:
    """The raw suite document conf/suite/NAME.yaml."""
    resource = importlib.resources.files(SUITE_PACKAGE) / "suite" / f"{name}.yaml"
    if not resource.is_file():
        suites = available_suites()
        raise ConfigError(f"no scene suite named '{name}'{did_you_mean(name, suites)}; "
                          f"suites: {', '.join(suites) or 'none'}")
    try:
        doc = yaml.safe_load(resource.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(f"conf/suite/{name}.yaml is not valid YAML: {err}") from None
    if not isinstance(doc, dict) or not ("pairs" in doc or "splits" in doc):
        raise ConfigError(f"conf/suite/{name}.yaml needs a 'pairs' or a 'splits' section")
    return doc


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in (over or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def suite_entries(name: str) -> dict[str, dict]:
    """Entry name -> {"scenes": {label: synthetic config dict}, "split"/"type": ...}.

    Pair suites give scenes "a" and "b"; split suites one scene "scene" per seed."""
    doc = load_suite(name)
    base = doc.get("base", {}) or {}
    entries: dict[str, dict] = {}
    for pair in doc.get("pairs", []):
        try:
            entries[pair["name"]] = {"type": pair.get("type", ""), "scenes": {
                "a": _merge(base, pair["a"]), "b": _merge(base, pair["b"])}}
        except (KeyError, TypeError) as err:
            raise ConfigError(f"conf/suite/{name}.yaml: pair {pair!r} needs name, a and b ({err})") from None
    styles = doc.get("styles", ["apartment"])
    rooms = doc.get("rooms", [4])
    for split, (start, stop) in (doc.get("splits") or {}).items():
        for seed in range(int(start), int(stop)):
            cfg = _merge(base, {"seed": seed, "style": styles[seed % len(styles)],
                                "rooms": rooms[seed % len(rooms)]})
            entries[f"home{seed}"] = {"split": split, "scenes": {"scene": cfg}}
    return entries


def split_seeds(name: str, split: str) -> list[int]:
    """Seeds of one split of a split suite (e.g. homes/test)."""
    doc = load_suite(name)
    splits = doc.get("splits") or {}
    if split not in splits:
        raise ConfigError(f"suite '{name}' has no split '{split}'{did_you_mean(split, splits)}; "
                          f"splits: {', '.join(splits)}")
    start, stop = splits[split]
    return list(range(int(start), int(stop)))


def resolve(name: str, overrides: list[str] | None = None) -> dict[str, dict]:
    """Scene label -> synthetic config dict for NAME (`SUITE/ENTRY` or `synthetic`)."""
    extra = parse_overrides(overrides or [])
    if name == "synthetic":
        return {"synthetic": extra}
    if "/" not in name:
        raise ConfigError(f"'{name}': give SUITE/ENTRY (e.g. transition_pairs/same-office-0) or "
                          f"'synthetic'; `doorway scenes list` shows the suites")
    suite, entry = name.split("/", 1)
    entries = suite_entries(suite)
    if entry not in entries:
        raise ConfigError(f"suite '{suite}' has no entry '{entry}'{did_you_mean(entry, entries)}; "
                          f"`doorway scenes list {suite}` shows them")
    return {label: _merge(cfg, extra) for label, cfg in entries[entry]["scenes"].items()}


def parse_overrides(items: list[str]) -> dict:
    out: dict = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"'{item}' is not KEY=VALUE (e.g. seed=3, sequences.width=640)")
        key, value = item.split("=", 1)
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = yaml.safe_load(value)
    return out


# -- preview --------------------------------------------------------------------------------------


def generate(cfg: dict):
    """SceneData of a synthetic config dict, through the registry (flows name plugins by slot)."""
    from engine.registry import registry

    cls = registry().get("scene_source", "synthetic").load_class()
    names = set(cls.Config.__dataclass_fields__)
    unknown = sorted(set(cfg) - names)
    if unknown:
        raise ConfigError(f"synthetic: unknown setting '{unknown[0]}'"
                          f"{did_you_mean(unknown[0], names)}; `doorway plugins show synthetic`")
    return cls(cls.Config(**cfg)).load()


def preview_config(cfg: dict) -> dict:
    """Capture settings for a contact sheet (3 views, one panorama per room) over `cfg`."""
    sheet = {"sequences": {"count": 3, "frames": 1, "width": 320, "height": 240, "hfov": 70.0},
             "panoramas": {"per_room": 1, "width": 1024}}
    return _merge(sheet, {k: v for k, v in cfg.items() if k not in ("sequences", "panoramas")}) | \
        {"sequences": _merge(sheet["sequences"], cfg.get("sequences", {}) or {}) | {"count": 3},
         "panoramas": _merge(sheet["panoramas"], cfg.get("panoramas", {}) or {}) | {"per_room": 1}}


def contact_sheet(scenes: dict, out: str) -> str:
    """Write a PNG with, per scene: 3 pinhole renders, the floorplan, and one panorama."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    n = len(scenes)
    fig = plt.figure(figsize=(16, 7.2 * n), dpi=90)
    grid = fig.add_gridspec(2 * n, 4, height_ratios=[1, 1.05] * n, hspace=0.12, wspace=0.04)
    for row, (label, data) in enumerate(scenes.items()):
        frames = [s.frames[0] for s in data.sequences][:3]
        for col in range(3):
            ax = fig.add_subplot(grid[2 * row, col])
            ax.axis("off")
            if col < len(frames):
                ax.imshow(np.clip(frames[col].image, 0, 1))
                ax.set_title(f"{label}: view {col}", fontsize=9)
        ax = fig.add_subplot(grid[2 * row, 3])
        draw_floorplan(ax, data)
        ax = fig.add_subplot(grid[2 * row + 1, :])
        ax.axis("off")
        if data.panoramas:
            p = data.panoramas[0]
            ax.imshow(np.clip(p.image, 0, 1))
            ax.set_title(f"{data.name}: panorama {p.name} ({data.meta.get('style')}, "
                         f"{data.meta.get('rooms')} rooms, {data.meta.get('triangles')} triangles)",
                         fontsize=10)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out


def draw_floorplan(ax, data) -> None:
    """Top-down plot: rooms (labelled), walls, doors (green), windows (blue), clutter, captures."""
    import numpy as np
    from matplotlib.patches import Polygon as Patch

    fp = data.floorplan
    colors = ["#f3e3c3", "#d9e8f5", "#e2f0d9", "#f6d8d8", "#e8dcf2", "#f9f1c9", "#d6f0ee"]
    for k, room in enumerate(fp.rooms):
        poly = np.asarray(room.polygon)
        ax.add_patch(Patch(poly, closed=True, facecolor=colors[k % len(colors)], edgecolor="k", lw=1.5))
        c = poly.mean(axis=0)
        ax.text(c[0], c[1], f"{room.room_id}: {room.label}", ha="center", va="center", fontsize=7)
    for c in fp.clutter:
        ax.add_patch(Patch(np.asarray(c), closed=True, facecolor="#999999", edgecolor="#555555",
                           lw=0.5, alpha=0.8))
    for o in fp.openings:
        seg = np.asarray(o.segment)
        ax.plot(seg[:, 0], seg[:, 1], color="#1a9e3a" if o.kind == "door" else "#1f5fd1",
                lw=5 if o.kind == "door" else 3, solid_capstyle="butt")
    for p in data.panoramas:
        ax.plot(*p.pose[:2, 3], marker="o", color="#d62728", ms=6)
    for s in data.sequences:
        for f in s.frames[:1]:
            pos, fwd = f.pose[:2, 3], f.pose[:2, 2]
            ax.arrow(pos[0], pos[1], 0.6 * fwd[0], 0.6 * fwd[1], width=0.04, color="#ff7f0e")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.05)
    ax.set_title("floorplan: doors green, windows blue, panoramas red, views orange", fontsize=8)
    ax.tick_params(labelsize=7)


def cmd_preview(args: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="doorway scenes preview")
    parser.add_argument("name", help="SUITE/ENTRY or 'synthetic'")
    parser.add_argument("--out", default="", help="PNG path (default scene_preview_NAME.png)")
    opts, rest = parser.parse_known_args(args)
    configs = resolve(opts.name, rest)
    scenes = {label: generate(preview_config(cfg)) for label, cfg in configs.items()}
    out = opts.out or f"scene_preview_{opts.name.replace('/', '_')}.png"
    contact_sheet(scenes, out)
    print(f"wrote {out}")
    return 0


def cmd_list(args: list[str]) -> int:
    if not args:
        for name in available_suites():
            doc = load_suite(name)
            print(f"{name}: {doc.get('description', '')} ({len(suite_entries(name))} entries)")
        print("synthetic: any `synthetic` config, e.g. doorway scenes preview synthetic seed=3 kind=home")
        return 0
    for entry, info in suite_entries(args[0]).items():
        tag = info.get("type") or info.get("split", "")
        scenes = ", ".join(f"{k}: {v.get('style', 'apartment')} seed {v.get('seed', 0)}"
                           for k, v in info["scenes"].items())
        print(f"{args[0]}/{entry}  [{tag}]  {scenes}")
    return 0


def main(args: list[str]) -> int:
    if not args or args[0] in ("-h", "--help", "help"):
        print(__doc__.strip())
        return 0
    if args[0] == "preview":
        return cmd_preview(args[1:])
    if args[0] == "list":
        return cmd_list(args[1:])
    raise ConfigError(f"unknown scenes command '{args[0]}'{did_you_mean(args[0], ['preview', 'list'])}; "
                      "use `doorway scenes list` or `doorway scenes preview NAME`")
