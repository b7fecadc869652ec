"""Helpers shared by the scene-kit tests."""

import numpy as np

from engine.registry import registry


def synthetic(**values):
    cls = registry().get("scene_source", "synthetic").load_class()
    return cls(cls.Config(**values))


def mesh_raycaster(mesh):
    import open3d as o3d

    t = o3d.t.geometry.TriangleMesh()
    t.vertex.positions = o3d.core.Tensor(np.asarray(mesh.vertices, np.float32))
    t.triangle.indices = o3d.core.Tensor(np.asarray(mesh.faces, np.int32))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(t)
    return scene


def distance_to_mesh(raycaster, points):
    import open3d as o3d

    return raycaster.compute_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()
