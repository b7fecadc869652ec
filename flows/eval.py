"""`doorway eval floorplan DIR`: the floorplan scores of one ZInD home folder
(`doorway eval anchors ...`: anchors rendered from a capture against its held-out photographs,
flows/eval_anchors.py).

    doorway eval floorplan DIR [--route NAME] [--out OUT] [KEY=VALUE ...]
    doorway eval anchors scene_source=NAME scene_source.path=DIR [--renderers A,B] [--hold-out K]

DIR is a ZInD home (its `zind_data.json` and `panos/`) or a folder of them (ZInD's own layout);
each floor with a metric scale is one home of the batch. The command runs the panofloor flow on it
twice, part 1 only (the tour is off): with all panoramas, and with one panorama per room
(`panofloor.input.per_room=1`: each room's primary panorama), each a `doorway run` into
`OUT/all` and `OUT/one_per_room` (OUT default: outputs/eval/<folder name>). The route is the
preset `conf/experiment/NAME.yaml` (default `real`: Doorway's route for photographs without
depth; `horizonnet`: another model's layouts, with `pano_depth.path=PRED`; `panofloor_net`: the
learned route; `--route none`: the panofloor preset as it is); KEY=VALUE overrides go to both
runs. It prints, and writes to `OUT/eval.md`:

    | panoramas | Room F1 | Corner F1 | Angle F1 | Door F1 | Window F1 | wall error (m) | runtime (s) |

then how many annotated rooms hold a camera of each run (so the room F1 at most reached by a
route that outlines the room around each camera: ZInD photographs closets from their doorways),
and, when the folder holds several homes, each home's room / corner / angle / openings F1 and
wall error with all panoramas.

F1 as the panofloor flow reports them (RoomFormer/HEAT evaluator on the 256 px density grid,
docs/metrics.md); door and window F1 match one kind at a time; the wall error is the mean
distance between predicted and true room outlines, both ways (flows/panofloor/evaluation.py);
the runtime is the run's own wall time (metrics.json `wall_s`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

import numpy as np

from engine.errors import ConfigError, DoorwayError, InputError

COLUMNS = (("Room F1", "floorplan/room_f1"), ("Corner F1", "floorplan/corner_f1"),
           ("Angle F1", "floorplan/angle_f1"), ("Door F1", "floorplan/door_f1"),
           ("Window F1", "floorplan/window_f1"), ("wall error (m)", "floorplan/wall_error_m"))
RUNS = (("all", "all panoramas", []), ("one_per_room", "one per room", ["panofloor.input.per_room=1"]))
# keys the command sets itself: an override of one would run other rows than the table names
OWNED = ("flow", "scene_source", "scene_source.path", "panofloor.input.per_room", "hydra.run.dir")


def route_overrides(route: str) -> list[str]:
    if route in ("", "none"):
        return []
    from importlib.resources import files

    if not files("conf").joinpath("experiment", f"{route}.yaml").is_file():
        raise ConfigError(f"--route {route}: no preset conf/experiment/{route}.yaml; name a preset "
                          "there, or --route none")
    return [f"+experiment={route}"]


def floorplan_command(args: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="doorway eval floorplan",
                                     description="Floorplan F1 scores of a ZInD home folder")
    parser.add_argument("folder", help="ZInD home folder (zind_data.json + panos/)")
    parser.add_argument("--route", default="real", help="preset conf/experiment/NAME.yaml (none: no preset)")
    parser.add_argument("--out", default=None, help="output folder (default outputs/eval/<folder name>)")
    opts, rest = parser.parse_known_args(args)
    bad = [a for a in rest if "=" not in a]
    if bad:
        raise ConfigError(f"doorway eval floorplan: '{bad[0]}' is neither an option nor KEY=VALUE")
    owned = [a for a in rest if a.split("=", 1)[0].lstrip("+~") in OWNED]
    if owned:
        raise ConfigError(f"doorway eval floorplan: drop '{owned[0]}'; the command sets it (the "
                          "folder, both runs: all panoramas and one per room, and --out)")
    folder = os.path.abspath(opts.folder)
    if not os.path.isfile(os.path.join(folder, "zind_data.json")) and not zind(folder).parts():
        raise InputError(f"{opts.folder}: no zind_data.json; give a ZInD home folder "
                         "(e.g. zind/sample_tour/000) or a folder of them")
    out = os.path.abspath(opts.out or os.path.join("outputs", "eval", os.path.basename(folder)))
    base = ["flow=panofloor", *route_overrides(opts.route), "scene_source=zind",
            f"scene_source.path={folder}", "panofloor.homes.seeds=[]", "panofloor.homes.set=null",
            "panofloor.tour.enabled=false"]
    rows = []
    for sub, label, extra in RUNS:
        run_dir = os.path.join(out, sub)
        result = run_once([*base, *rest, *extra, f"hydra.run.dir={run_dir}"], run_dir)
        rows.append((label, result))
    table = render(rows, opts.route, folder, selections(folder))
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "eval.md"), "w") as f:
        f.write(table + "\n")
    print(table)
    return 0


def run_once(overrides: list[str], run_dir: str) -> dict:
    """`doorway run OVERRIDES`; the run's metrics.json."""
    from engine.cli import cmd_run

    code = cmd_run([*overrides, "quiet=true"])
    path = os.path.join(run_dir, "metrics.json")
    if not os.path.isfile(path):
        raise DoorwayError(f"doorway eval: the run into {run_dir} wrote no metrics.json (exit {code})")
    with open(path) as f:
        result = json.load(f)
    if result.get("status") not in ("ok", "partial"):
        raise DoorwayError(f"doorway eval: the run into {run_dir} {result.get('status')}: "
                           f"{result.get('error', '')}")
    return result


def zind(folder: str, **settings):
    """The `zind` scene source on `folder`, images not read."""
    from engine.registry import registry

    cls = registry().get("scene_source", "zind").load_class()
    return cls(cls.Config(path=folder, load_images=False, **settings))


@dataclasses.dataclass
class Selection:
    """What one run's panoramas can reach: their count, and how many of the annotated rooms
    hold one of their cameras (a route that outlines the room around each camera finds at most
    those)."""

    panoramas: int = 0
    rooms_held: int = 0
    rooms: int = 0

    def add(self, scene) -> None:
        from shapely.geometry import Point, Polygon

        cams = [Point(np.asarray(p.pose, float)[:2, 3]) for p in scene.panoramas]
        polys = [Polygon(np.asarray(r.polygon, float)) for r in scene.floorplan.rooms]
        self.panoramas += len(cams)
        self.rooms += len(polys)
        self.rooms_held += sum(any(poly.contains(c) for c in cams) for poly in polys)

    def room_f1_bound(self) -> float:
        """Room F1 with every held room found exactly and nothing else predicted."""
        return 2 * self.rooms_held / (self.rooms + self.rooms_held) if self.rooms else float("nan")


def selections(folder: str) -> list[Selection]:
    """The runs' panorama selections (all panoramas, one per room) over the ZInD homes in
    `folder` (each floor, each tour), as their scene step makes them; a home that cannot be
    loaded counts none (the runs list it as failed)."""
    from flows.panofloor.inputs import per_room

    out = [Selection(), Selection()]
    for _, overrides in zind(folder).parts() or [("", {})]:
        settings = {k: v for k, v in overrides.items() if k != "path"}
        try:
            scene = zind(overrides.get("path", folder), **settings).load()
        except InputError:
            continue
        out[0].add(scene)
        out[1].add(per_room(scene, 1))
    return out


def render(rows: list[tuple[str, dict]], route: str, folder: str,
           counts: list[Selection] | None = None) -> str:
    head = ["panoramas", *(c for c, _ in COLUMNS), "runtime (s)"]
    lines = [f"ZInD floorplan: {folder} (route: {route or 'none'})", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, (label, result) in enumerate(rows):
        m = result.get("metrics", {})
        cells = [label + (f" ({counts[k].panoramas})" if counts else "")]
        for _, key in COLUMNS:
            cells.append(f"{m[key]:.3f}" if key in m else "—")
        cells.append(f"{result.get('wall_s', float('nan')):.0f}")
        lines.append("| " + " | ".join(cells) + " |")
        failed = [f"{k}: {v}" for k, v in result.get("unavailable", {}).items() if k.startswith("home/")]
        lines += [f"  failed: {f}" for f in failed]
    if counts and counts[0].rooms:
        lines += ["", "Annotated rooms holding a camera (the room F1 a route that outlines the room "
                  "around each camera reaches at most): " + ", ".join(
                      f"{label} {c.rooms_held} of {c.rooms} ({c.room_f1_bound():.3f})"
                      for (label, _), c in zip(rows, counts, strict=True))]
    if rows:
        lines += per_home(rows[0][1].get("metrics", {}))
    return "\n".join(lines)


PER_HOME = (("Room F1", "room_f1"), ("Corner F1", "corner_f1"), ("Angle F1", "angle_f1"),
            ("Openings F1", "opening_f1"), ("wall error (m)", "wall_error_m"))


def per_home(metrics: dict) -> list[str]:
    """A table of each home's scores (the flow's `home/<name>/...`) when the run held several
    (the floors of a tour, the tours of a folder); [] for one home."""
    names = sorted({k.split("/")[1] for k in metrics if k.startswith("home/") and k.endswith("/room_f1")})
    if len(names) < 2:
        return []
    lines = ["", "All panoramas, per home:", "",
             "| home | " + " | ".join(c for c, _ in PER_HOME) + " |", "|" + "---|" * (len(PER_HOME) + 1)]
    for name in names:
        cells = [f"{metrics[f'home/{name}/{key}']:.3f}" if f"home/{name}/{key}" in metrics else "—"
                 for _, key in PER_HOME]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def main(args: list[str]) -> int:
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    if args[0] == "anchors":
        from flows.eval_anchors import anchors_command

        return anchors_command(args[1:])
    if args[0] != "floorplan":
        raise ConfigError(f"doorway eval {args[0]}: unknown evaluation; use `doorway eval floorplan "
                          "DIR` or `doorway eval anchors scene_source=NAME scene_source.path=DIR`")
    return floorplan_command(args[1:])
