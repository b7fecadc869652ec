"""Writes the tour folder: tour.json and the media it names (copied from the paths in `media`).

`media` maps keys to files already written by the flow: "node/<id>/stereo", "node/<id>/mono"
(JPEG) and "arc/<source>_<target>/video" (MP4); "arc/<s>_<t>/duration_s" may carry the video's
duration as a string. A node or arc whose media is missing is still listed (its file name is
empty), so the graph alone can be explored by teleporting.
"""

from __future__ import annotations

import json
import os
import shutil

import numpy as np

from engine.artifacts import FileSet, NavGraph
from engine.errors import InputError
from engine.stages import Exporter
from plugins.export import TourExportConfig


def _points(a) -> list:
    return np.round(np.asarray(a, float), 4).tolist()


class TourExporter(Exporter):
    """See plugins.export.TourExportConfig."""

    Config = TourExportConfig

    def export(self, graph: NavGraph, media: dict[str, str], out_dir: str) -> FileSet:
        c = self.config
        root = os.path.join(out_dir, c.folder)
        os.makedirs(os.path.join(root, "panos"), exist_ok=True)
        os.makedirs(os.path.join(root, "videos"), exist_ok=True)
        files: list[str] = []

        def place(key: str, rel: str) -> str:
            src = media.get(key)
            if not src:
                return ""
            if not os.path.exists(src):
                raise InputError(f"exporter/tour: media '{key}' points at a missing file {src}")
            dst = os.path.join(root, rel)
            if os.path.abspath(src) != os.path.abspath(dst):
                shutil.copyfile(src, dst)
            files.append(os.path.join(c.folder, rel))
            return rel

        fp = graph.floorplan
        floorplan = {"rooms": [], "openings": []}
        if fp is not None:
            floorplan = {
                "rooms": [{"id": int(r.room_id), "label": str(r.label), "polygon": _points(r.polygon)}
                          for r in fp.rooms],
                "openings": [{"kind": o.kind, "segment": _points(o.segment),
                              "rooms": [int(x) for x in o.rooms],
                              "height_range": [float(x) for x in o.height_range]}
                             for o in fp.openings],
                "clutter": [_points(p) for p in fp.clutter],
            }
        nodes = []
        for n in graph.nodes:
            nodes.append({"id": int(n.node_id), "room": int(n.room_id), "position": _points(n.position),
                          "stereo": place(f"node/{n.node_id}/stereo", f"panos/node_{n.node_id}_stereo.jpg"),
                          "mono": place(f"node/{n.node_id}/mono", f"panos/node_{n.node_id}.jpg"),
                          "panorama": n.panorama, "yaw": 0.0})
        arcs = []
        for arc in graph.arcs:
            key = f"arc/{arc.source}_{arc.target}"
            arcs.append({"source": int(arc.source), "target": int(arc.target), "door": int(arc.door),
                         "video": place(f"{key}/video", f"videos/arc_{arc.source}_{arc.target}.mp4"),
                         "path": _points(arc.path) if arc.path is not None else [],
                         "duration_s": float(media.get(f"{key}/duration_s", 0.0) or 0.0)})
        ids = [n["id"] for n in nodes]
        start = c.start if c.start in ids else (ids[0] if ids else -1)
        doc = {"version": 1, "units": "metres", "frame": "world, z up",
               "panorama_convention": "equirect W=2H; column u -> longitude (u+0.5)/W*2pi - pi, "
                                      "row v -> latitude pi/2 - (v+0.5)/H*pi; direction (cos lat cos "
                                      "lon, cos lat sin lon, sin lat) in world axes (all media yaw 0)",
               "stereo_layout": "top-bottom, left eye on top",
               "floorplan": floorplan, "nodes": nodes, "arcs": arcs, "start": int(start),
               "unreachable": [str(u) for u in graph.unreachable]}
        with open(os.path.join(root, "tour.json"), "w") as f:
            json.dump(doc, f, indent=1)
        files.insert(0, os.path.join(c.folder, "tour.json"))
        return FileSet(files, root=out_dir)
