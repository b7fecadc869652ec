"""A small tour in the export format the viewer loads (tour/tour.json + panoramas + videos).

Two rooms joined by a door, one capture node per room, one arc each way, and a third room reached
only through a window (listed as unreachable). Each panorama paints four longitude sectors in
known colours (world +x, +y, -x, -y) so a test can check the viewer's equirect convention by
looking in a direction and reading the screen."""

from __future__ import annotations

import json
from pathlib import Path

import av
import cv2
import numpy as np

from engine.geometry import equirect_rays

PANO_W, PANO_H = 512, 256
VIDEO_W, VIDEO_H, VIDEO_FPS, VIDEO_FRAMES = 256, 128, 20, 10  # 0.5 s
EYE_HEIGHT = 1.5
# RGB colours of the sectors centred on world +x, +y, -x, -y, per node.
SECTOR_RGB = {
    0: [(220, 40, 40), (40, 200, 40), (40, 60, 220), (230, 210, 40)],
    1: [(40, 210, 210), (210, 40, 210), (240, 140, 30), (150, 150, 150)],
}
ROOMS = [
    {"id": 0, "label": "living room", "polygon": [[0, 0], [4, 0], [4, 3], [0, 3]]},
    {"id": 1, "label": "kitchen", "polygon": [[4, 0], [8, 0], [8, 3], [4, 3]]},
    {"id": 2, "label": "closet", "polygon": [[0, 3], [2, 3], [2, 4.5], [0, 4.5]]},
]
OPENINGS = [
    {"kind": "door", "segment": [[4, 1.2], [4, 2.0]], "rooms": [0, 1]},
    {"kind": "window", "segment": [[0.5, 3], [1.5, 3]], "rooms": [0, 2]},
]
NODES = [{"id": 0, "room": 0, "position": [2.0, 1.0, EYE_HEIGHT]},
         {"id": 1, "room": 1, "position": [6.0, 2.0, EYE_HEIGHT]}]


def sector_of(lon: np.ndarray) -> np.ndarray:
    """0..3 for the quarter of longitudes centred on +x, +y, -x, -y."""
    return np.mod(np.rint(lon / (np.pi / 2)).astype(int), 4)


def panorama_rgb(node_id: int, eye: str | None = None) -> np.ndarray:
    """uint8 RGB equirect (PANO_H x PANO_W): coloured sectors, grid lines, a label, a white zenith cap
    and, for one eye of a stereo pair, a nadir cap telling which (left black, right white)."""
    eye_shift = {None: 0.0, "left": 0.01, "right": -0.01}[eye]
    d = equirect_rays(PANO_W, PANO_H)
    lon = np.arctan2(d[..., 1], d[..., 0]) + eye_shift
    lat = np.arcsin(np.clip(d[..., 2], -1, 1))
    img = np.asarray(SECTOR_RGB[node_id], np.uint8)[sector_of(lon)]
    # 15 degree grid, darker below the horizon: visible markings for a person checking screenshots.
    grid = ((np.abs(np.mod(np.degrees(lon) + 7.5, 15) - 7.5) < 0.6)
            | (np.abs(np.mod(np.degrees(lat) + 7.5, 15) - 7.5) < 0.6))
    img[grid] = (img[grid] * 0.4).astype(np.uint8)
    img[lat < np.radians(-60)] = (img[lat < np.radians(-60)] * 0.5).astype(np.uint8)
    img[lat > np.radians(80)] = 255
    if eye is not None:
        img[lat < np.radians(-80)] = 0 if eye == "left" else 255
    # Longitude grows leftwards as seen from inside the sphere, so the label is drawn mirrored to read
    # correctly in the viewer (the image itself is not mirrored: +y is to the left of +x, z up).
    label = np.zeros((40, 140, 3), np.uint8)
    cv2.putText(label, f"NODE {node_id}", (4, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (255, 255, 255), 2, cv2.LINE_AA)
    label = label[:, ::-1]
    patch = img[PANO_H // 2 - 60:PANO_H // 2 - 20, PANO_W // 2 - 70:PANO_W // 2 + 70]
    np.maximum(patch, label, out=patch)
    return img


def write_jpeg(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])


def write_video(path: Path, source: int, target: int) -> None:
    """A 0.5 s equirect H.264 clip fading from the source's panorama to the target's."""
    path.parent.mkdir(parents=True, exist_ok=True)
    a = cv2.resize(panorama_rgb(source), (VIDEO_W, VIDEO_H), interpolation=cv2.INTER_AREA).astype(np.float32)
    b = cv2.resize(panorama_rgb(target), (VIDEO_W, VIDEO_H), interpolation=cv2.INTER_AREA).astype(np.float32)
    with av.open(str(path), "w", options={"movflags": "faststart"}) as container:
        stream = container.add_stream("libx264", rate=VIDEO_FPS)
        stream.width, stream.height, stream.pix_fmt = VIDEO_W, VIDEO_H, "yuv420p"
        for i in range(VIDEO_FRAMES):
            t = i / (VIDEO_FRAMES - 1)
            frame = np.clip((1 - t) * a + t * b, 0, 255).astype(np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def door_midpoint(door: int) -> list[float]:
    (ax, ay), (bx, by) = OPENINGS[door]["segment"]
    return [(ax + bx) / 2, (ay + by) / 2]


def write_fixture_tour(run_dir: Path) -> Path:
    """Write run_dir/export/tour/... and return the tour folder."""
    tour = Path(run_dir) / "export" / "tour"
    nodes = []
    for node in NODES:
        nid = node["id"]
        write_jpeg(tour / f"panos/node_{nid}.jpg", panorama_rgb(nid))
        stereo = np.concatenate([panorama_rgb(nid, "left"), panorama_rgb(nid, "right")], axis=0)  # left on top
        write_jpeg(tour / f"panos/node_{nid}_stereo.jpg", stereo)
        nodes.append({**node, "stereo": f"panos/node_{nid}_stereo.jpg", "mono": f"panos/node_{nid}.jpg"})
    arcs = []
    for s, t in [(0, 1), (1, 0)]:
        a, b, mid = NODES[s]["position"], NODES[t]["position"], door_midpoint(0)
        path = [a, [mid[0], mid[1], EYE_HEIGHT], b]
        write_video(tour / f"videos/arc_{s}_{t}.mp4", s, t)
        arcs.append({"source": s, "target": t, "door": 0, "video": f"videos/arc_{s}_{t}.mp4",
                     "path": path, "duration_s": VIDEO_FRAMES / VIDEO_FPS})
    doc = {"version": 1, "floorplan": {"rooms": ROOMS, "openings": OPENINGS}, "nodes": nodes,
           "arcs": arcs, "start": 0, "unreachable": ["room 2 (closet): no door connects it"]}
    (tour / "tour.json").write_text(json.dumps(doc, indent=1))
    return tour
