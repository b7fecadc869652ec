"""`doorway bench colmap`: the `colmap` pose plugin against plain pycolmap on the same images.

Both run the same pipeline with the same options (the plugin's defaults): SIFT extraction at the
known PINHOLE intrinsics (one shared camera), sequential matching, incremental mapping with the
intrinsics fixed. Plain pycolmap reads the image files where they are; the plugin gets the same
pixels as in-memory frames (what a flow hands it) and writes them to its own folder first, then
aligns the model to the two keyframes. Runs alternate (plain, plugin, plugin, plain, ...) so both
see the same load; the row is the median of the per-pair ratios.

Images: `--images DIR` (PNG/JPEG files, sorted by name, and DIR/K.txt: the 3x3 intrinsics of
those files), or by default 10 frames rendered from a synthetic room (320x240, sliding sideways).
`--colmap-defaults` adds plain pycolmap at COLMAP's own SIFT defaults (a higher peak threshold
than the plugin's): the plugin's threshold finds more features, and costs their time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np

from engine.artifacts import Frame, FrameSequence, PinholeCamera
from engine.errors import InputError
from flows.bench import BenchResult

TARGET_RATIO = 1.1
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg")


def _estimator():
    from engine.registry import registry

    return registry().build("pose_estimator", "colmap", {})


def plain_pycolmap(folder: str, names: list[str], K: np.ndarray, config) -> int:
    """COLMAP through pycolmap directly, with the options the plugin's `config` sets; returns how
    many images the largest model registered."""
    import pycolmap

    with tempfile.TemporaryDirectory(prefix="doorway_bench_colmap_") as tmp:
        db = os.path.join(tmp, "database.db")
        reader = pycolmap.ImageReaderOptions()
        reader.camera_model = "PINHOLE"
        reader.camera_params = ",".join(str(v) for v in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
        extraction = pycolmap.FeatureExtractionOptions()
        extraction.num_threads = int(config.num_threads)
        extraction.sift.max_num_features = int(config.max_features)
        extraction.sift.peak_threshold = float(config.peak_threshold)
        pycolmap.extract_features(db, folder, image_names=names,
                                  camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                                  extraction_options=extraction, device=pycolmap.Device.cpu)
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = int(config.overlap)
        pycolmap.match_sequential(db, pairing_options=pairing, device=pycolmap.Device.cpu)
        opts = pycolmap.IncrementalPipelineOptions()
        opts.num_threads = int(config.num_threads)
        opts.random_seed = int(config.seed)
        opts.min_model_size = 2
        opts.min_num_matches = int(config.min_num_matches)
        opts.mapper.init_min_num_inliers = int(config.init_min_num_inliers)
        opts.mapper.init_min_tri_angle = float(config.init_min_tri_angle)
        opts.mapper.abs_pose_min_num_inliers = int(config.abs_pose_min_num_inliers)
        opts.mapper.abs_pose_refine_focal_length = False
        opts.mapper.abs_pose_refine_extra_params = False
        opts.ba_refine_focal_length = False
        opts.ba_refine_principal_point = False
        opts.ba_refine_extra_params = False
        out = os.path.join(tmp, "sparse")
        os.makedirs(out)
        models = pycolmap.incremental_mapping(db, folder, out, options=opts)
        return max((m.num_reg_images() for m in models.values()), default=0)


def _folder_images(folder: str) -> tuple[list[str], np.ndarray, list[np.ndarray]]:
    import cv2

    if not os.path.isdir(folder):
        raise InputError(f"bench colmap: --images {folder!r} is not a folder")
    names = sorted(n for n in os.listdir(folder) if n.lower().endswith(IMAGE_EXTENSIONS))
    k_path = os.path.join(folder, "K.txt")
    if len(names) < 2 or not os.path.exists(k_path):
        raise InputError(f"bench colmap: {folder!r} needs at least two images and K.txt (their 3x3 "
                         f"intrinsics); found {len(names)} images"
                         + ("" if os.path.exists(k_path) else " and no K.txt"))
    K = np.loadtxt(k_path)
    if K.shape != (3, 3):
        raise InputError(f"bench colmap: {k_path} holds a {K.shape} array; write the 3x3 K")
    images = []
    for name in names:
        bgr = cv2.imread(os.path.join(folder, name), cv2.IMREAD_COLOR)
        if bgr is None:
            raise InputError(f"bench colmap: cannot read {os.path.join(folder, name)}")
        images.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return names, K, images


def _synthetic_images(tmp: str) -> tuple[list[str], np.ndarray, list[np.ndarray]]:
    """10 frames at 320x240 sliding 9 cm sideways per frame while looking at one point of the
    far wall of a cluttered synthetic room, written to `tmp` as PNG."""
    import cv2

    from engine.geometry import look_at
    from engine.registry import registry

    scene = registry().build("scene_source", "synthetic",
                             {"seed": 1, "style": "apartment", "clutter": 6, "posters": 3,
                              "sequences": {"count": 0}, "panoramas": {"per_room": 0}}).load().scene
    renderer = registry().build("renderer", "raycast", {})
    v = np.asarray(scene.mesh.vertices)
    lo, hi = v.min(0), v.max(0)
    centre = 0.5 * (lo + hi)
    w, h = 320, 240
    f = 0.5 * w / np.tan(np.radians(35.0))
    K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    names, images = [], []
    for i in range(10):
        eye = np.array([lo[0] + 0.8, centre[1] - 0.4 + 0.09 * i, 1.5])
        frame = renderer.render(scene, PinholeCamera(K, w, h),
                                look_at(eye, np.array([hi[0] - 0.3, centre[1], 1.0])))
        rgb = (np.clip(frame.image, 0, 1) * 255 + 0.5).astype(np.uint8)
        names.append(f"{i:05d}.png")
        cv2.imwrite(os.path.join(tmp, names[-1]), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        images.append(rgb)
    return names, K, images


def run(args: list[str], quick: bool = False) -> BenchResult:
    parser = argparse.ArgumentParser(prog="doorway bench colmap")
    parser.add_argument("--images", help="folder of images + K.txt (default: a synthetic room)")
    parser.add_argument("--repeats", type=int, default=0, help="runs of each (default 3, --quick 1)")
    parser.add_argument("--colmap-defaults", action="store_true",
                        help="also time plain pycolmap at COLMAP's default SIFT settings")
    opts = parser.parse_args(args)
    repeats = opts.repeats or (1 if quick else 3)
    import pycolmap

    pycolmap.logging.minloglevel = 2  # COLMAP logs every image and pair at INFO: keep warnings
    estimator = _estimator()
    with tempfile.TemporaryDirectory(prefix="doorway_bench_colmap_images_") as tmp:
        if opts.images:
            folder = opts.images
            names, K, images = _folder_images(folder)
            what = f"{len(names)} images of {os.path.normpath(folder)}"
        else:
            folder = tmp
            names, K, images = _synthetic_images(tmp)
            what = f"{len(names)} synthetic frames"
        h, w = images[0].shape[:2]
        camera = PinholeCamera(K, w, h)
        frames = [Frame(image=im.astype(np.float32) / 255.0, camera=camera,
                        pose=np.full((4, 4), np.nan), name=n) for n, im in zip(names, images, strict=True)]
        sequence = FrameSequence(frames, poses_known=False)
        # the keyframes only fix the alignment (not timed apart from it): unit baseline along x
        start = Frame(image=frames[0].image, camera=camera, pose=np.eye(4))
        end_pose = np.eye(4)
        end_pose[0, 3] = 1.0
        end = Frame(image=frames[-1].image, camera=camera, pose=end_pose)

        times: dict[str, list] = {"plain": [], "plugin": [], "defaults": []}
        registered: dict[str, int] = {}

        def timed(which: str, fn) -> None:
            c0, t0 = time.process_time(), time.perf_counter()
            registered[which] = fn()
            times[which].append((time.perf_counter() - t0, time.process_time() - c0))

        def plain() -> int:
            return plain_pycolmap(folder, names, K, estimator.config)

        def plugin() -> int:
            return int(sum(estimator.estimate(sequence, start, end).registered))

        for i in range(repeats):  # COLMAP's own threads make single runs vary by 10-20 %
            for which, fn in ((("plain", plain), ("plugin", plugin)) if i % 2 == 0
                              else (("plugin", plugin), ("plain", plain))):
                timed(which, fn)
        sift = pycolmap.SiftExtractionOptions()
        if opts.colmap_defaults:
            import dataclasses

            defaults = dataclasses.replace(estimator.config, peak_threshold=sift.peak_threshold,
                                           max_features=sift.max_num_features)
            for _ in range(repeats):
                timed("defaults", lambda: plain_pycolmap(folder, names, K, defaults))
    result = BenchResult("colmap")
    wall = {k: statistics.median(w for w, _ in v) for k, v in times.items() if v}
    cpu = {k: statistics.median(c for _, c in v) for k, v in times.items() if v}
    ratios = [b[0] / a[0] for a, b in zip(times["plain"], times["plugin"], strict=True)]
    note = f"{what}, {w}x{h}, known intrinsics, plugin defaults"
    result.add("plain pycolmap (extract, match sequential, map)", wall["plain"], "s",
               note=f"{note}; {registered['plain']} registered; CPU {cpu['plain']:.1f} s")
    result.add("`colmap` pose plugin, same images and options", wall["plugin"], "s",
               note=f"{registered['plugin']} registered; CPU {cpu['plugin']:.1f} s")
    ratio = statistics.median(ratios)
    result.add("`colmap` plugin / plain pycolmap", ratio, "x", f"<= {TARGET_RATIO:g}",
               ratio <= TARGET_RATIO,
               note=f"median of {repeats} alternating pairs, range {min(ratios):.2f}-{max(ratios):.2f}; "
                    f"CPU time ratio {cpu['plugin'] / cpu['plain']:.2f}")
    if "defaults" in wall:
        result.add("plain pycolmap at COLMAP's default SIFT settings", wall["defaults"], "s",
                   note=f"peak threshold {sift.peak_threshold:.4f}, {sift.max_num_features} features; "
                        f"{registered['defaults']} registered; "
                        f"CPU {cpu['defaults']:.1f} s; the plugin takes "
                        f"{wall['plugin'] / wall['defaults']:.2f}x this (CPU "
                        f"{cpu['plugin'] / cpu['defaults']:.2f}x)")
    return result
