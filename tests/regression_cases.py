"""Today's meshes of a few real and demo cases, reduced to figures that must not change.

:func:`case_figures` meshes each case and returns, per case, the counts, the
volume per zone, the face-set sizes, the OpenFOAM and Fluent maxima and a
digest of the node coordinates and wedges (rounded to 1e-9 mm). The figures
of the code as it was before the one-stack core are stored in
``tests/data/stack_regression.json`` (``python tests/regression_cases.py``
writes them) and ``test_stack_regression.py`` compares the current code to
them.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

TESTS = Path(__file__).resolve().parent
STORED = TESTS / "data" / "stack_regression.json"


def _digest(mesh) -> str:
    h = hashlib.sha256()
    h.update(np.round(np.asarray(mesh.points), 9).tobytes())
    h.update(np.asarray(mesh.wedges, dtype=np.int64).tobytes())
    h.update(np.asarray(mesh.cell_zone, dtype=np.int32).tobytes())
    return h.hexdigest()[:16]


def _figures(mesh, report: dict) -> dict:
    volumes = mesh.cell_volumes()
    zone = np.asarray(mesh.cell_zone)
    out = {
        "nodes": int(mesh.n_points),
        "wedges": int(mesh.n_cells),
        "zone_volume_mm3": [float(volumes[zone == z].sum()) for z in range(len(mesh.zone_names))],
        "zone_names": list(mesh.zone_names),
        "face_sets": {name: int(len(rows)) for name, rows in sorted(mesh.face_sets.items())},
        "digest": _digest(mesh),
        "openfoam_max_skewness": float(report["openfoam_checks"]["max_skewness"]),
        "areas_mm2": {k: float(v) for k, v in sorted(report["areas_mm2"].items())},
    }
    return out


def case_figures(data: Path) -> dict:
    """Mesh every case; ``{case name: figures}``."""
    from mesher.demo import demo_cup, demo_face
    from mesher.pipeline import MeshSettings, mesh_two_surfaces
    from mesher.settings import CfdSettings
    from mesher.stack import mesh_cfd
    from mesher.surface_io import read_surface

    head = read_surface(data / "headforms" / "niosh_medium_20k.stl")
    mask = read_surface(data / "respirators" / "invert_m_on_niosh_medium.stl")
    out = {}
    for grid in (2.0, 1.0):
        result = mesh_two_surfaces(head, mask, MeshSettings(grid_mm=grid))
        out[f"niosh_pair_{grid:g}mm"] = _figures(result.mesh, result.report)
    result = mesh_cfd(head, mask, CfdSettings(grid_mm=8.0, refine_mm=4.0))
    out["cfd_8_4mm"] = _figures(result.mesh, result.report)
    from mesher.settings import paper_settings

    result = mesh_cfd(head, mask, paper_settings())
    out["cfd_paper"] = _figures(result.mesh, result.report)
    face, cup = demo_face(), demo_cup()
    result = mesh_two_surfaces(face, cup, MeshSettings(grid_mm=2.0))
    out["demo_2mm"] = _figures(result.mesh, result.report)
    from mesher.tissue import mesh_tissue, tissue_settings
    from test_tissue import niosh_face, niosh_landmarks

    face = niosh_face()
    result = mesh_tissue(face, niosh_landmarks(face), tissue_settings())
    out["tissue_niosh_face"] = _figures(result.mesh, result.report.get("mesh", result.report))
    return out


if __name__ == "__main__":
    sys.path.insert(0, str(TESTS))
    from conftest import shared_data_path

    figures = case_figures(shared_data_path())
    STORED.parent.mkdir(exist_ok=True)
    STORED.write_text(json.dumps(figures, indent=1, sort_keys=True) + "\n")
    print(f"wrote {STORED}")
