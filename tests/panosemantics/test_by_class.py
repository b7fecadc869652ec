"""The `by_class` labeller: doors from one labeller, windows from another."""

import numpy as np

from engine.artifacts import SEM, Panorama
from engine.geometry import yaw_pose
from engine.registry import registry
from plugins.panosemantics.by_class import combined


def test_doors_come_from_the_first_labels_and_windows_from_the_second():
    a = np.full((2, 4), SEM["none"], np.uint8)
    b = a.copy()
    a[0, :2] = SEM["door"]
    a[1, 3] = SEM["window"]  # the door labeller's window: dropped
    b[0, 1:3] = SEM["window"]  # overlapping a door: the door wins
    b[1, 0] = SEM["door"]  # the window labeller's door: dropped
    out = combined(a, b)
    assert out.tolist() == [[SEM["door"], SEM["door"], SEM["window"], SEM["none"]],
                            [SEM["none"]] * 4]
    assert combined(None, b).tolist() == [[SEM["none"], SEM["window"], SEM["window"], SEM["none"]],
                                          [SEM["none"]] * 4]
    assert combined(None, None) is None


def test_it_places_doors_as_its_door_labeller_does_and_builds_what_it_names():
    pano = Panorama(image=np.full((32, 64, 3), 0.5, np.float32),
                    pose=yaw_pose(np.array([0.0, 0.0, 1.5]), 0.0), name="p")
    photo = registry().build("pano_semantics", "by_class", {"doors": "layout", "windows": "none"})
    assert photo.places_doors_for(pano) is True  # `layout` places its doors
    both = registry().build("pano_semantics", "by_class", {"doors": "oracle", "windows": "none"})
    assert both.places_doors_for(pano) is False  # `oracle` labels only confirm the segmenter's
    assert type(both.labeller("doors")).__name__ == "OracleSemantics"
    assert both.labels(Panorama(image=pano.image, pose=pano.pose, semantic=np.full((32, 64), SEM["door"], np.uint8),
                                name="q")).max() == SEM["door"]
