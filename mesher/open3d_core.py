"""Open3D loaded only as far as ray casting needs: its compiled module, not its visualisation.

The sealed deadspace (:mod:`mesher.sealed`) casts segments and parity rays
against the respirator with Open3D's ``RaycastingScene``. ``import open3d``
takes 0.6 s on the 2-core VM, a quarter of the whole command at 2 mm, and
over a third of it is the package's visualisation (dash and plotly), which
ray casting does not use. :func:`open3d_core` loads only the compiled module
(``open3d.pybind``, with ``core.Tensor`` and ``t.geometry.RaycastingScene``):
the same code, the same answers.

(A child process that loaded Open3D while the parent built the stack, the
casts sent to it through a pipe, was tried too: with another job on the
second core it made the whole command at 2 mm 7 % faster, for 12 % more CPU
and a second process holding Open3D; not worth a process per run here.)
"""

from __future__ import annotations

import os
import sys

__all__ = ["open3d_core"]

_compiled = None


def open3d_core():
    """Open3D's compiled module (or the package, where it is imported already).

    A later ``import open3d`` runs the package as usual, on the same
    compiled module. Should loading it alone fail (another layout of the
    package), Open3D is imported whole.
    """
    global _compiled
    if "open3d" in sys.modules:
        return sys.modules["open3d"]
    if _compiled is None:
        try:
            _compiled = _load_compiled()
        except Exception:  # noqa: BLE001  (any failure: the ordinary import)
            for name in [name for name in sys.modules if name == "open3d" or name.startswith("open3d.")]:
                del sys.modules[name]
            import open3d

            return open3d
    return _compiled


def _load_compiled():
    """``open3d.pybind`` imported under a stand-in for the package, which is taken away again."""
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
