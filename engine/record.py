"""MCAP recording with foxglove-sdk's well-known schemas, so Foxglove opens a run directly.

One `foxglove.Context` per file (the default context would send to every open writer). Images go
out as CompressedImage (JPEG), depth as RawImage 32FC1, cameras as CameraCalibration plus
FrameTransform, poses as PosesInFrame, point clouds as PointCloud, floorplans/boxes/paths as
SceneUpdate, metrics and gate decisions as JSON messages with a schema. The writer is flushed after
every step, so a run killed midway leaves a file whose completed chunks read back.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any

import numpy as np

from engine import geometry

WORLD = "world"


class Recorder:
    def __init__(self, path: str, *, images: bool = True, downscale: int = 1, jpeg_quality: int = 90,
                 chunk_size: int = 1 << 20):
        import foxglove
        from foxglove.mcap import MCAPWriteOptions

        self.path = path
        self.images = images
        self.downscale = max(1, int(downscale))
        self.jpeg_quality = jpeg_quality
        self._ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(path, allow_overwrite=True, context=self._ctx,
                                          writer_options=MCAPWriteOptions(chunk_size=chunk_size))
        self._channels: dict[tuple[str, str], Any] = {}
        self._lock = threading.Lock()
        self.closed = False

    # plumbing ------------------------------------------------------------------------------
    def _channel(self, topic: str, kind: str):
        with self._lock:
            ch = self._channels.get((topic, kind))
            if ch is None:
                import foxglove.channels as fc

                if kind == "json":
                    import foxglove

                    # a named schema, so Foxglove and `doorway inspect` show what the messages are
                    schema = foxglove.Schema(name="doorway.Record", encoding="jsonschema",
                                             data=b'{"type": "object"}')
                    ch = foxglove.Channel(topic, schema=schema, message_encoding="json",
                                          context=self._ctx)
                else:
                    ch = getattr(fc, f"{kind}Channel")(topic, context=self._ctx)
                self._channels[(topic, kind)] = ch
            return ch

    @staticmethod
    def _stamp(t: float | None = None):
        from foxglove.messages import Timestamp

        t = time.time() if t is None else t
        return Timestamp(int(t), int((t % 1) * 1e9))

    def flush(self) -> None:
        if not self.closed:
            self._writer.flush()

    def close(self) -> None:
        if not self.closed:
            self._writer.close()
            self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def metadata(self, name: str, values: dict[str, Any]) -> None:
        self._writer.write_metadata(name, {str(k): v if isinstance(v, str) else json.dumps(v)
                                           for k, v in values.items()})

    # messages ------------------------------------------------------------------------------
    def log_json(self, topic: str, value: dict[str, Any]) -> None:
        self._channel(topic, "json").log(json.dumps(value, default=_jsonable).encode())

    def log_metrics(self, topic: str, metrics) -> None:
        self.log_json(topic, {"values": metrics.values, "unavailable": metrics.unavailable})

    def log_image(self, topic: str, image: np.ndarray, frame_id: str = "camera") -> None:
        if not self.images:
            return
        import cv2

        img = _to_uint8(image[:: self.downscale, :: self.downscale])
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        from foxglove.messages import CompressedImage

        self._channel(topic, "CompressedImage").log(CompressedImage(
            timestamp=self._stamp(), frame_id=frame_id, data=buf.tobytes(), format="jpeg"))

    def log_depth(self, topic: str, depth: np.ndarray, frame_id: str = "camera") -> None:
        if not self.images:
            return
        from foxglove.messages import RawImage

        d = np.ascontiguousarray(depth[:: self.downscale, :: self.downscale], dtype=np.float32)
        self._channel(topic, "RawImage").log(RawImage(
            timestamp=self._stamp(), frame_id=frame_id, width=d.shape[1], height=d.shape[0],
            encoding="32FC1", step=d.shape[1] * 4, data=d.tobytes()))

    def log_camera(self, topic: str, K: np.ndarray, width: int, height: int,
                   T_world_cam: np.ndarray, frame_id: str) -> None:
        from foxglove.messages import CameraCalibration

        s = self.downscale
        Ks = K.copy()
        Ks[:2] /= s
        P = np.hstack([Ks, np.zeros((3, 1))])
        self._channel(topic, "CameraCalibration").log(CameraCalibration(
            timestamp=self._stamp(), frame_id=frame_id, width=width // s, height=height // s,
            distortion_model="plumb_bob", D=[0.0] * 5, K=Ks.reshape(-1).tolist(),
            R=np.eye(3).reshape(-1).tolist(), P=P.reshape(-1).tolist()))
        self.log_transform(T_world_cam, frame_id)

    def log_transform(self, T_parent_child: np.ndarray, child: str, parent: str = WORLD) -> None:
        from foxglove.messages import FrameTransform

        self._channel("/tf", "FrameTransform").log(FrameTransform(
            timestamp=self._stamp(), parent_frame_id=parent, child_frame_id=child,
            translation=_vec(T_parent_child[:3, 3]), rotation=_quat(T_parent_child[:3, :3])))

    def log_poses(self, topic: str, poses: list[np.ndarray]) -> None:
        from foxglove.messages import Pose, PosesInFrame

        self._channel(topic, "PosesInFrame").log(PosesInFrame(
            timestamp=self._stamp(), frame_id=WORLD,
            poses=[Pose(position=_vec(T[:3, 3]), orientation=_quat(T[:3, :3])) for T in poses]))

    def log_points(self, topic: str, points: np.ndarray, colors: np.ndarray | None = None) -> None:
        from foxglove.messages import PackedElementField, PackedElementFieldNumericType, PointCloud

        pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        f32 = PackedElementFieldNumericType.Float32
        fields = [PackedElementField(name=n, offset=4 * i, type=f32) for i, n in enumerate("xyz")]
        if colors is not None:
            rgba = np.hstack([np.asarray(colors, np.float32).reshape(-1, 3),
                              np.ones((len(pts), 1), np.float32)])
            fields += [PackedElementField(name=n, offset=12 + 4 * i, type=f32)
                       for i, n in enumerate(("red", "green", "blue", "alpha"))]
            data = np.hstack([pts, rgba])
        else:
            data = pts
        self._channel(topic, "PointCloud").log(PointCloud(
            timestamp=self._stamp(), frame_id=WORLD, pose=_identity_pose(),
            point_stride=4 * data.shape[1], fields=fields, data=np.ascontiguousarray(data).tobytes()))

    def log_scene(self, topic: str, entities: list[dict[str, Any]]) -> None:
        """Entities as dicts: {"id", "lines": [(Kx3 points, (r,g,b,a), closed)],
        "cubes": [(centre, size, (r,g,b,a))], "texts": [(position, text)]}."""
        from foxglove.messages import (
            Color, CubePrimitive, LinePrimitive, LinePrimitiveLineType, Point3, Pose, SceneEntity,
            SceneUpdate, TextPrimitive, Vector3,
        )

        out = []
        for ent in entities:
            lines = [LinePrimitive(
                type=LinePrimitiveLineType.LineLoop if closed else LinePrimitiveLineType.LineStrip,
                pose=_identity_pose(), thickness=2.0, scale_invariant=True,
                points=[Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]) if len(p) > 2 else 0.0)
                        for p in pts], color=Color(r=c[0], g=c[1], b=c[2], a=c[3]))
                for pts, c, closed in ent.get("lines", [])]
            cubes = [CubePrimitive(pose=Pose(position=_vec(centre), orientation=_quat(np.eye(3))),
                                   size=Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2])),
                                   color=Color(r=c[0], g=c[1], b=c[2], a=c[3]))
                     for centre, size, c in ent.get("cubes", [])]
            texts = [TextPrimitive(pose=Pose(position=_vec(pos), orientation=_quat(np.eye(3))),
                                   billboard=True, font_size=12.0, scale_invariant=True,
                                   color=Color(r=1, g=1, b=1, a=1), text=str(text))
                     for pos, text in ent.get("texts", [])]
            out.append(SceneEntity(timestamp=self._stamp(), frame_id=WORLD, id=str(ent["id"]),
                                   lines=lines, cubes=cubes, texts=texts))
        self._channel(topic, "SceneUpdate").log(SceneUpdate(entities=out))

    # artifacts -----------------------------------------------------------------------------
    def log_frame(self, topic: str, frame, name: str | None = None) -> None:
        frame_id = (name or frame.name or topic.strip("/").replace("/", "_")) or "camera"
        self.log_camera(f"{topic}/camera", frame.camera.K, frame.camera.width, frame.camera.height,
                        frame.pose, frame_id)
        self.log_image(f"{topic}/image", frame.image, frame_id)
        if frame.depth is not None:
            self.log_depth(f"{topic}/depth", frame.depth, frame_id)

    def log_floorplan(self, topic: str, floorplan, z: float = 0.0) -> None:
        ents = []
        for room in floorplan.rooms:
            pts = np.column_stack([room.polygon, np.full(len(room.polygon), z)])
            ents.append({"id": f"room{room.room_id}", "lines": [(pts, (0.2, 0.8, 1.0, 1.0), True)],
                         "texts": [(np.append(room.polygon.mean(0), z), room.label)]})
        for i, op in enumerate(floorplan.openings):
            pts = np.column_stack([op.segment, np.full(2, z)])
            color = (1.0, 0.6, 0.1, 1.0) if op.kind == "door" else (0.4, 1.0, 0.4, 1.0)
            ents.append({"id": f"{op.kind}{i}", "lines": [(pts, color, False)]})
        self.log_scene(topic, ents)


def _to_uint8(image: np.ndarray) -> np.ndarray:
    if image.dtype == np.uint8:
        return image
    import cv2

    # convertScaleAbs rounds and saturates in one pass (|x| is harmless: images are >= 0)
    return cv2.convertScaleAbs(np.ascontiguousarray(image), alpha=255.0)


def _vec(v):
    from foxglove.messages import Vector3

    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat(R):
    from foxglove.messages import Quaternion

    x, y, z, w = geometry.matrix_to_quat_xyzw(R)
    return Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))


def _identity_pose():
    from foxglove.messages import Pose

    return Pose(position=_vec(np.zeros(3)), orientation=_quat(np.eye(3)))


def _jsonable(value: Any):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


# -- reading back -------------------------------------------------------------------------------


def summarize(path: str) -> dict[str, Any]:
    """Topics with counts and schemas, time span, metadata and the last metrics of a run file.
    Reads the records in file order, so a file whose writer was killed (no summary section, no
    footer) still gives everything up to its last flushed chunk."""
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    topics: dict[str, dict[str, Any]] = {}
    metadata: dict[str, dict[str, str]] = {}
    metrics: dict[str, Any] = {}
    start = end = None
    complete, reason = False, ""
    with open(path, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            from engine.errors import InputError

            raise InputError(f"{path}: not an MCAP file (no MCAP magic at its start)")
        f.seek(0)
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
                elif isinstance(record, Message):
                    topic, schema = channels.get(record.channel_id, (f"#{record.channel_id}", ""))
                    entry = topics.setdefault(topic, {"count": 0, "schema": schema})
                    entry["count"] += 1
                    start = record.log_time if start is None else min(start, record.log_time)
                    end = record.log_time if end is None else max(end, record.log_time)
                    if topic.endswith("/metrics"):
                        metrics[topic] = json.loads(record.data)
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    complete = True
        except Exception as err:  # noqa: BLE001 - a truncated tail: keep what was read
            reason = f"{type(err).__name__}: {err}".rstrip(": ")
    out = {"path": path, "topics": topics, "metadata": metadata, "metrics": metrics,
           "start_ns": start, "end_ns": end, "complete": complete}
    if not complete:
        out["note"] = f"file ends early (the run was interrupted?) {reason}".strip()
    return out
