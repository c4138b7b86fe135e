"""Open3D's ray casting of one triangle surface, its import overlapped with the caller's work.

The sealed deadspace (:mod:`mesher.sealed`) casts segments and parity rays
against the respirator with Open3D's ``RaycastingScene``. Importing Open3D
takes 0.6 to 0.7 s, a third of the whole command at 2 mm, and nothing else
of the command needs it. :func:`ray_scene` therefore starts, as soon as the
surface is known, a child Python process that imports Open3D and builds the
scene while the parent goes on building the stack; the casts are sent to it
through a pipe (``pickle``) when they are needed. The scene, its float32
arrays and its answers are those of an in-process scene: the mesh does not
change.

The scene is in-process instead when Open3D is imported already (the GUI),
when the run may use one thread only (``--threads 1``: no second core for
the child), or when the child fails (then the casts are redone here).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import weakref

import numpy as np

from .threads import thread_limit

__all__ = ["LocalScene", "RemoteScene", "open3d_core", "ray_scene"]


class LocalScene:
    """An Open3D ``RaycastingScene`` of one triangle surface in this process, built on first use.

    Parameters
    ----------
    points : (n, 3) float32
    triangles : (m, 3) uint32
    """

    def __init__(self, points: np.ndarray, triangles: np.ndarray):
        self.points, self.triangles = points, triangles
        self._scene = None

    def cast_rays(self, rays: np.ndarray, nthreads: int) -> np.ndarray:
        """(k,) float32: distance to the first hit of each ray (k, 6) float32 (inf: none)."""
        return self._get().cast_rays(open3d_core().core.Tensor(rays), nthreads=nthreads)["t_hit"].numpy()

    def count_intersections(self, rays: np.ndarray, nthreads: int) -> np.ndarray:
        """(k,) int: how many times each ray (k, 6) float32 crosses the surface."""
        return self._get().count_intersections(open3d_core().core.Tensor(rays), nthreads=nthreads).numpy()

    def close(self) -> None:
        """Nothing to stop."""

    def _get(self):
        if self._scene is None:
            self._scene = _build_scene(self.points, self.triangles)
        return self._scene


class RemoteScene:
    """The same scene in a child process (see the module docstring); the child starts at once.

    Parameters
    ----------
    points : (n, 3) float32
    triangles : (m, 3) uint32
    """

    def __init__(self, points: np.ndarray, triangles: np.ndarray):
        self._local = LocalScene(points, triangles)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        self._process = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, env=env)
        self._stop = weakref.finalize(self, _stop, self._process)
        # Sent with the first cast: until its import is done the child reads nothing, and a write
        # larger than the pipe's buffer would wait for it.
        self._surface = ("surface", points, triangles)

    def cast_rays(self, rays: np.ndarray, nthreads: int) -> np.ndarray:
        """As :meth:`LocalScene.cast_rays`."""
        return self._ask("cast_rays", rays, nthreads)

    def count_intersections(self, rays: np.ndarray, nthreads: int) -> np.ndarray:
        """As :meth:`LocalScene.count_intersections`."""
        return self._ask("count_intersections", rays, nthreads)

    def close(self) -> None:
        """Stop the child (the scene is in-process from then on)."""
        self._fail()

    def _ask(self, name: str, rays: np.ndarray, nthreads: int) -> np.ndarray:
        if self._process is not None:
            try:
                if self._surface is not None:
                    self._send(self._surface)
                    self._surface = None
                self._send((name, rays, nthreads))
                answer = pickle.load(self._process.stdout)
                if isinstance(answer, np.ndarray) and len(answer) == len(rays):
                    return answer
            except (OSError, EOFError, pickle.UnpicklingError):
                pass
            self._fail()
        return getattr(self._local, name)(rays, nthreads)

    def _send(self, message: tuple) -> None:
        pickle.dump(message, self._process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        self._process.stdin.flush()

    def _fail(self) -> None:
        """Stop the child; the local scene answers from now on."""
        self._stop()
        self._process = None


def ray_scene(points: np.ndarray, triangles: np.ndarray):
    """A ray-casting scene of one surface: in a child process when that saves the wait for Open3D's import.

    Parameters
    ----------
    points : (n, 3) float64
        Vertices (mm), rounded to float32 as Open3D stores them.
    triangles : (m, 3) int

    Returns
    -------
    RemoteScene or LocalScene
        Call ``close()`` when done (the child is stopped when the scene is
        garbage collected too).
    """
    points = np.asarray(points, dtype=np.float32)
    triangles = np.asarray(triangles, dtype=np.uint32)
    if "open3d" in sys.modules or thread_limit() == 1:
        return LocalScene(points, triangles)
    try:
        return RemoteScene(points, triangles)
    except OSError:
        return LocalScene(points, triangles)


def open3d_core():
    """Open3D's compiled module, with ``core.Tensor`` and ``t.geometry.RaycastingScene``.

    Where Open3D is not imported yet, only its compiled module
    (``open3d.pybind``) is loaded: the package's ``__init__`` also imports its
    visualisation (dash and plotly), a third of its 0.6 s import that ray
    casting does not need. A later ``import open3d`` runs the package as
    usual, on the same compiled module. Should that fail (another layout of
    the package), Open3D is imported whole.
    """
    if "open3d" in sys.modules:
        return sys.modules["open3d"]
    try:
        return _compiled_open3d()
    except Exception:  # noqa: BLE001  (any failure: the ordinary import below)
        for name in [name for name in sys.modules if name == "open3d" or name.startswith("open3d.")]:
            del sys.modules[name]
        import open3d

        return open3d


def _compiled_open3d():
    """``open3d.pybind`` loaded under a stand-in for the package, which is taken away again."""
    import importlib
    import importlib.util
    import types

    spec = importlib.util.find_spec("open3d")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("open3d is not installed as a package")
    stand_in = types.ModuleType("open3d")
    stand_in.__path__ = list(spec.submodule_search_locations)
    os.environ["TCM_ENABLE"] = "1"  # as the package's __init__ sets it before loading the compiled module
    sys.modules["open3d"] = stand_in
    try:
        compiled = importlib.import_module("open3d.pybind")
    finally:
        del sys.modules["open3d"]
    compiled.core.Tensor, compiled.t.geometry.RaycastingScene  # noqa: B018  (fail here, not at the first cast)
    return compiled


def _build_scene(points: np.ndarray, triangles: np.ndarray):
    o3d = open3d_core()
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(points), o3d.core.Tensor(triangles))
    return scene


def _stop(process: subprocess.Popen) -> None:
    """Close the child's input (it exits) and reap it; kill it if it does not exit."""
    try:
        process.stdin.close()
        process.wait(timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        process.kill()
        process.wait()
    finally:
        process.stdout.close()


def _serve(requests, answers) -> None:
    """The child: import Open3D, build the scene, then answer casts until the input closes."""
    open3d_core()  # the import is what the parent does not wait for

    scene = None
    while True:
        try:
            name, *args = pickle.load(requests)
        except EOFError:
            return
        if name == "surface":
            scene = LocalScene(*args)
            scene._get()
            continue
        pickle.dump(getattr(scene, name)(*args), answers, protocol=pickle.HIGHEST_PROTOCOL)
        answers.flush()


if __name__ == "__main__":
    # Answers go to the original standard output; anything printed (by Open3D) to the error stream.
    answers = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    _serve(sys.stdin.buffer, answers)
