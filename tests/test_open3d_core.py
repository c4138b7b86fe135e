"""Open3D's compiled module alone casts rays; a later ``import open3d`` still gives the whole package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHECK = """
import sys
import numpy as np
from mesher.open3d_core import open3d_core
o3d = open3d_core()
scene = o3d.t.geometry.RaycastingScene()
scene.add_triangles(o3d.core.Tensor(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)),
                    o3d.core.Tensor(np.array([[0, 1, 2]], np.uint32)))
rays = o3d.core.Tensor(np.array([[0.2, 0.2, -1, 0, 0, 1], [0.9, 0.9, -1, 0, 0, 1]], np.float32))
assert np.allclose(scene.cast_rays(rays)["t_hit"].numpy(), [1.0, np.inf])
assert scene.count_intersections(rays).numpy().tolist() == [1, 0]
assert "open3d" not in sys.modules and "dash" not in sys.modules
import open3d
assert open3d.t.geometry.RaycastingScene is type(scene) and open3d.visualization is not None
assert open3d_core() is open3d
"""


def test_the_compiled_module_casts_and_leaves_open3d_importable():
    # A fresh interpreter: this one may have imported Open3D already.
    done = subprocess.run([sys.executable, "-c", CHECK], cwd=ROOT, capture_output=True, text=True,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
