"""The contact run's files: the pressure on the skin (VTU, PNG) and the summary (JSON), each written atomically."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..atomic import atomic_output


def write_pressure_vtu(path, points: np.ndarray, triangles: np.ndarray, pressure_kpa: np.ndarray,
                       displacement_mm: np.ndarray, extra: dict | None = None) -> None:
    """The skin surface (undeformed, mm) with point data ``pressure_kPa`` and ``displacement_mm`` (n, 3),
    and any ``extra`` point data (name -> (n,) or (n, 3) array)."""
    import meshio

    data = {"pressure_kPa": np.asarray(pressure_kpa, dtype=np.float64),
            "displacement_mm": np.asarray(displacement_mm, dtype=np.float64)}
    data.update({name: np.asarray(value, dtype=np.float64) for name, value in (extra or {}).items()})
    mesh = meshio.Mesh(np.asarray(points, dtype=np.float64), [("triangle", np.asarray(triangles, dtype=np.int64))],
                       point_data=data)
    with atomic_output(path) as tmp:
        meshio.write(tmp, mesh, file_format="vtu")


def write_pressure_png(path, points: np.ndarray, triangles: np.ndarray, pressure_kpa: np.ndarray,
                       seal_points: np.ndarray, seal_triangles: np.ndarray, title: str) -> None:
    """A front view (along -z) of the skin coloured by contact pressure (kPa), the seal's outline over it.

    Parameters
    ----------
    points : (n, 3) float64
        Skin nodes (mm); only x and y are drawn.
    triangles : (m, 3) int64
    pressure_kpa : (n,) float64
    seal_points, seal_triangles : arrays
        The respirator's seal surface, drawn as thin grey edges.
    title : str
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    p = np.asarray(points, dtype=np.float64)
    fig, ax = plt.subplots(figsize=(6.4, 7.2), dpi=110)
    skin = Triangulation(p[:, 0], p[:, 1], np.asarray(triangles))
    top = max(float(np.max(pressure_kpa, initial=0.0)), 1e-12)
    shaded = ax.tripcolor(skin, np.asarray(pressure_kpa, dtype=np.float64), shading="gouraud", cmap="inferno_r",
                          vmin=0.0, vmax=top)
    ax.triplot(skin, color="0.6", linewidth=0.2, alpha=0.5)
    if len(seal_triangles):
        ax.triplot(Triangulation(seal_points[:, 0], seal_points[:, 1], seal_triangles), color="tab:blue",
                   linewidth=0.15, alpha=0.5)
    fig.colorbar(shaded, ax=ax, shrink=0.8, label="contact pressure (kPa)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def write_summary(path, summary: dict) -> None:
    """The summary as indented JSON."""
    with atomic_output(path) as tmp:
        Path(tmp).write_text(json.dumps(summary, indent=2, default=float) + "\n")
