"""The panofloor flow's choice of stages by what the scene source provides (pano_depth /
pano_semantics `by_source`), visible in the composed config, logged and overridable; the
`layouts` segmenter on constructed room outlines; the classical segmenter handing outlines to it."""

import logging

import numpy as np
import pytest
from shapely.geometry import Polygon

from engine.artifacts import DensityMap, Panorama
from engine.errors import InputError
from engine.geometry import yaw_pose
from engine.registry import registry
from plugins.loaders.testing.fixtures import zind_fixture
from plugins.panodepth.by_source import BySourceDepth


def compose(overrides, choices=False):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        cfg = hydra_compose(config_name="config", overrides=["flow=panofloor", *overrides],
                            return_hydra_config=choices)
    return cfg


def test_a_photo_source_composes_to_the_real_photo_route_and_a_choice_overrides_it(tmp_path):
    path = zind_fixture(str(tmp_path))["path"]
    cfg = compose(["scene_source=zind", f"scene_source.path={path}"])
    assert cfg.pano_depth._target_ == "plugins.panodepth.by_source.BySourceDepth"
    assert (cfg.pano_depth.with_depth, cfg.pano_depth.photos) == ("oracle", "layout")
    assert (cfg.pano_semantics.generated, cfg.pano_semantics.with_depth, cfg.pano_semantics.photos) == \
        ("net", "none", "net")
    assert cfg.segmenter.outlines is True
    net = compose(["scene_source=zind", f"scene_source.path={path}", "pano_depth=net"])
    assert net.pano_depth._target_ == "plugins.panodepth.net.NetPanoramaDepth"
    other = compose(["scene_source=zind", f"scene_source.path={path}", "pano_depth.photos=net"])
    assert other.pano_depth.photos == "net"


def _panorama(with_depth: bool) -> Panorama:
    rng = np.random.default_rng(0)
    image = rng.uniform(0.2, 0.8, (64, 128, 3)).astype(np.float32)
    depth = np.full((64, 128), 2.0, np.float32) if with_depth else None
    return Panorama(image=image, pose=yaw_pose(np.array([0.0, 0.0, 1.5]), 0.0), depth=depth,
                    name="p")


def test_by_source_picks_by_the_ground_truth_range_and_logs_it(caplog):
    plugin = BySourceDepth(photos_settings={"width": 128, "columns": 64})
    assert plugin.choose([_panorama(True)])[0] == "oracle"
    assert plugin.choose([_panorama(True), _panorama(False)])[0] == "layout"
    with caplog.at_level(logging.INFO, logger="plugins.panodepth.by_source"):
        out = plugin.estimate_home([_panorama(False)])
    assert "photographs without ground-truth range -> layout" in caplog.text
    assert out[0][2] is not None  # the layout's outline comes along
    with caplog.at_level(logging.INFO, logger="plugins.panodepth.by_source"):
        out = plugin.estimate_home([_panorama(True)])
    assert "with ground-truth range -> oracle" in caplog.text and out[0][2] is None
    named = BySourceDepth(photos="oracle")
    assert named.choose([_panorama(False)])[0] == "oracle"
    # both kinds naming one plugin keep their own settings
    two = BySourceDepth(photos="oracle", photos_settings={"noise": 0.0},
                        with_depth_settings={"noise": 0.05})
    assert two.choose([_panorama(False)])[1].config.noise == 0.0
    assert two.choose([_panorama(True)])[1].config.noise == 0.05


def test_by_source_labels_build_a_labeller_only_for_the_panoramas_that_need_it(monkeypatch):
    """Photographs and other sources' panoramas never build the `generated` labeller (`net`:
    torch); when it cannot be built, the error names the setting that chose it and the
    torch-free choice."""
    from engine.errors import ConfigError
    from plugins.panosemantics.by_source import BySourceSemantics

    build = registry().build

    def no_net(stage, name, settings=None):
        if name == "net":
            raise ConfigError("pano_semantics 'net' needs torch, which is not installed")
        return build(stage, name, settings)

    monkeypatch.setattr(registry(), "build", no_net)
    plugin = BySourceSemantics(photos="none")
    assert plugin.labels(_panorama(False)) is None  # `none` for the photograph: no torch needed
    assert plugin.labels(_panorama(True)) is None  # a range without the renderer's labels: `none`
    generated = _panorama(True)
    generated.semantic = np.zeros(generated.depth.shape, np.uint8)
    with pytest.raises(ConfigError, match=r"pano_semantics.generated=net; set pano_semantics.generated=none"):
        plugin.labels(generated)
    photos = BySourceSemantics()  # the default for photographs is `net`: the torch-free choice named
    with pytest.raises(ConfigError, match=r"pano_semantics.photos=net; set pano_semantics.photos=layout"):
        photos.labels(_panorama(False))


def test_by_source_labels_keep_each_kinds_own_settings():
    """Two kinds naming one plugin with other settings get one instance each."""
    from plugins.panosemantics.by_source import BySourceSemantics

    plugin = BySourceSemantics(photos="layout", with_depth="layout",
                               photos_settings={"min_window": 0.4},
                               with_depth_settings={"min_window": 1.5})
    photo, ranged = plugin.choose(_panorama(False)), plugin.choose(_panorama(True))
    assert (photo.config.min_window, ranged.config.min_window) == (0.4, 1.5)


def rect(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def test_layouts_fuse_views_of_one_room_keep_a_closet_and_cut_what_a_door_showed():
    # room A (4 x 3 m) seen from two cameras, one of whose outlines runs through a 0.8 m door
    # into room B as a wedge; room B (3 x 3 m) from one camera; a 1 x 1 m closet off room B
    a, b, closet = rect(0, 0, 4, 3), rect(4.1, 0, 7.1, 3), rect(7.2, 0, 8.2, 1)
    wedge = np.array([[4.0, 1.1], [6.5, 0.2], [6.5, 2.8], [4.0, 1.9]])
    a_with_wedge = np.array(Polygon(a).union(Polygon(wedge)).exterior.coords)[:-1]
    outlines = [a + [[0.02, -0.03]], a_with_wedge, b, closet + 0.01]
    cams = np.array([[1.0, 1.5], [3.0, 1.5], [5.5, 1.5], [7.7, 0.5]])
    grid = DensityMap(np.zeros((256, 256), np.float32), [-1.0, -1.0], [0.05, 0.05])
    plan = registry().build("segmenter", "layouts").segment_outlines(grid, outlines, cams)
    found = [Polygon(r.polygon) for r in plan.rooms]
    assert len(found) == 3
    for truth in (a, b, closet):
        t = Polygon(truth)
        assert max(f.intersection(t).area / f.union(t).area for f in found) > 0.9
    for r in plan.rooms:  # the fused outlines are rectilinear
        e = np.diff(np.vstack([r.polygon, r.polygon[:1]]), axis=0)
        assert np.all(np.minimum(np.abs(e[:, 0]), np.abs(e[:, 1])) < 1e-6)


def test_the_classical_segmenter_takes_rooms_from_outlines_unless_told_not_to():
    grid = DensityMap(np.zeros((64, 64), np.float32), [-1.0, -1.0], [0.1, 0.1])
    outlines, cams = [rect(0, 0, 3, 2)], np.array([[1.0, 1.0]])
    plan = registry().build("segmenter", "classical").segment_outlines(grid, outlines, cams)
    assert len(plan.rooms) == 1 and abs(Polygon(plan.rooms[0].polygon).area - 6.0) < 0.2
    with pytest.raises(InputError, match="empty"):  # the map alone: this one holds nothing
        registry().build("segmenter", "classical", {"outlines": False}).segment_outlines(
            grid, outlines, cams)


def test_a_labeller_whose_door_labels_are_doors_has_the_flow_place_them(monkeypatch):
    import flows.panofloor.openings as openings
    import plugins.openings.labelled as labelled_placer
    from engine.artifacts import Floorplan, Room, SceneData
    from flows.panofloor.artifacts import HomeDepth, HomeFloorplan, HomeLabels

    photo = _panorama(False)
    scene = SceneData("home", panoramas=[photo])
    depth = HomeDepth("home", ranges=[np.full((64, 128), 2.0, np.float32)], poses=[photo.pose])

    class Ctx:
        index = 0

    labelled = openings.label_home(scene, registry().build(
        "pano_semantics", "by_source", {"photos_settings": {"device": "cpu"}}),
        [depth], Ctx())
    assert labelled.place_doors and labelled.labels[0].shape == (64, 128)
    as_it_says = openings.label_home(scene, registry().build(  # `net` itself only confirms doors
        "pano_semantics", "by_source", {"photos_settings": {"device": "cpu"}, "photos_doors": False}),
        [depth], Ctx())
    assert not as_it_says.place_doors
    none = openings.label_home(scene, registry().build("pano_semantics", "none"), [depth], Ctx())
    assert not none.place_doors
    calls = []
    monkeypatch.setattr(labelled_placer, "doors_from_panoramas",
                        lambda *a, **k: calls.append(1) or [])
    from engine.registry import instantiate

    placer = instantiate(compose([]).openings)  # the flow's placer, doors_from_labels off
    assert placer.config.doors_from_labels is False
    home = HomeFloorplan("home", Floorplan([Room(rect(-2, -2, 2, 2))]))
    openings.place_openings(home, [labelled], [depth], placer, Ctx())
    assert calls == [1]
    openings.place_openings(home, [HomeLabels("home", labels=labelled.labels)], [depth], placer,
                            Ctx())
    assert calls == [1]  # a labeller that only confirms doors: no doors from its labels


def test_without_torch_photographs_default_to_the_layout_labeller_with_a_warning(monkeypatch, caplog):
    """The default is decided when the config is composed, so the composed config (and the
    cache key) says which labeller ran; the run's log says why."""
    import importlib.util

    from plugins.panosemantics import BySourceSemanticsConfig, photos_labeller
    from plugins.panosemantics.by_source import BySourceSemantics

    assert photos_labeller() == "net" and BySourceSemanticsConfig().photos == "net"
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "torch" else real(name, *a))
    assert photos_labeller() == "layout" and BySourceSemanticsConfig().photos == "layout"
    plugin = BySourceSemantics(photos_settings={"evidence": {"width": 128, "columns": 64}})
    with caplog.at_level(logging.INFO, logger="plugins.panosemantics.by_source"):
        plugin.labels(_panorama(False))
    assert "photographs without ground-truth range -> layout" in caplog.text
    assert "torch is not installed, so photographs get `layout`" in caplog.text


def test_without_torch_generated_homes_default_to_no_labels_with_a_warning(monkeypatch, caplog):
    """A core install runs the synthetic homes with openings from the density map instead of
    failing at the labels step; the composed config says so."""
    import importlib.util

    from plugins.panosemantics import BySourceSemanticsConfig, generated_labeller
    from plugins.panosemantics.by_source import BySourceSemantics

    assert generated_labeller() == "net" and BySourceSemanticsConfig().generated == "net"
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "torch" else real(name, *a))
    assert generated_labeller() == "none" and BySourceSemanticsConfig().generated == "none"
    plugin = BySourceSemantics()
    pano = _panorama(True)
    pano.semantic = np.zeros(pano.depth.shape, np.uint8)
    with caplog.at_level(logging.INFO, logger="plugins.panosemantics.by_source"):
        labels = plugin.labels(pano)
    assert "generated panoramas (ground-truth range and labels) -> none" in caplog.text
    assert "torch is not installed, so generated homes get `none`" in caplog.text
    assert labels is None  # `none`: the openings come from the density map
