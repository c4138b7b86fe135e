"""Open3D's ray casting in a child process answers as it does in-process (mesher.ray_scene)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from mesher.ray_scene import LocalScene, RemoteScene, ray_scene
from synthetic import cup_surface

ROOT = Path(__file__).resolve().parents[1]


def cup_and_rays():
    cup = cup_surface()
    points, triangles = cup.points.astype(np.float32), cup.triangles.astype(np.uint32)
    rng = np.random.default_rng(3)
    origins = rng.uniform([-25, -25, -5], [25, 25, 15], size=(2000, 3))
    directions = rng.normal(size=(2000, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    return points, triangles, np.hstack([origins, directions]).astype(np.float32)


def test_remote_scene_answers_as_the_local_one():
    points, triangles, rays = cup_and_rays()
    local, remote = LocalScene(points, triangles), RemoteScene(points, triangles)
    try:
        for _ in range(2):  # the second request reuses the child's scene
            np.testing.assert_array_equal(remote.cast_rays(rays, 2), local.cast_rays(rays, 2))
            np.testing.assert_array_equal(remote.count_intersections(rays, 1), local.count_intersections(rays, 1))
        assert remote._process is not None, "the child stopped answering"
    finally:
        remote.close()
    assert remote._process is None
    # Closed, it answers in-process.
    np.testing.assert_array_equal(remote.cast_rays(rays, 2), local.cast_rays(rays, 2))


def test_remote_scene_answers_in_process_when_its_child_dies():
    points, triangles, rays = cup_and_rays()
    remote = RemoteScene(points, triangles)
    remote._process.kill()
    remote._process.wait()
    expected = LocalScene(points, triangles).count_intersections(rays, 2)
    np.testing.assert_array_equal(remote.count_intersections(rays, 2), expected)
    assert remote._process is None


def test_one_thread_keeps_the_scene_in_process():
    from mesher.threads import set_threads

    points, triangles, _ = cup_and_rays()
    set_threads(1)
    try:
        assert isinstance(ray_scene(points, triangles), LocalScene)
    finally:
        set_threads(None)


def test_casting_in_process_leaves_open3d_importable_as_usual():
    """Only the compiled module is loaded; a later ``import open3d`` still gives the whole package."""
    code = ("import sys, numpy as np\n"
            "from mesher.ray_scene import LocalScene\n"
            "scene = LocalScene(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32), np.array([[0, 1, 2]], np.uint32))\n"
            "assert abs(scene.cast_rays(np.array([[0.2, 0.2, -1, 0, 0, 1]], np.float32), 1)[0] - 1.0) < 1e-6\n"
            "assert 'open3d' not in sys.modules and 'open3d.visualization' not in sys.modules\n"
            "import open3d\n"
            "assert open3d.t.geometry.RaycastingScene is type(scene._scene)\n"
            "assert open3d.visualization is not None\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
