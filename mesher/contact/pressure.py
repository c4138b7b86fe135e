"""The contact pressure on the skin, from the tissue's nodal forces: totals, area, and the comparison with the reaction.

With face-to-face contact, CalculiX integrates the contact pressure at points
of the slave faces it does not write out; the nodal ``CPRESS`` it writes to
the ``.frd`` file is the penalty law at each node's own penetration, which
does not integrate to the contact force (measured here: 3 to 8 times the
respirator's reaction, and 14 to 500 times where the contact band is narrower
than the skin's elements). What does is the force each skin node takes: the
tissue's internal force at the converged displacements
(:func:`mesher.contact.calculix.force_deck_text`), which balances the contact
force at every skin node. From it, with ``n`` the skin's outward unit normal
at the node and ``A`` the node's share of the skin area (a third of each of
its triangles, on the deformed skin):

* the **pressure** at a node is ``max(0, -F . n) / A`` (MPa): the normal force
  per area it carries;
* the **contact force** of the map is ``-sum(p A n)``: what the pressure
  integrates to (frictionless contact, so this is the whole force the
  respirator exerts, and it balances the respirator's reaction);
* the **contact area** is the area of the nodes with ``p`` above
  :data:`CONTACT_PRESSURE_MPA`, and the **mean pressure** is ``sum(p A)`` over it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Nodal pressures at or below this (MPa, 1 Pa) are no contact: what a skin node
#: off the seal carries is the solver's residual, below 1e-4 Pa here.
CONTACT_PRESSURE_MPA = 1e-6


@dataclass(frozen=True)
class PressureTotals:
    """What the pressure on the skin adds up to (mm, N, MPa).

    Attributes
    ----------
    force_n : (3,) float64
        The contact force the pressure map exerts on the skin, ``-sum(p A n)`` (N).
    pressure_integral_n : float
        ``sum(p A)``: the pressure integrated over the skin (N), whatever its direction.
    area_mm2 : float
        Area in contact.
    peak_mpa, mean_mpa : float
        Largest nodal pressure, and the integral over the contact area.
    n_contact_nodes : int
    tangential_fraction : float
        The part of the nodal forces along the skin, against their normal part
        (``sum |F_t| / sum |F . n|``): the map leaves it out (frictionless contact).
    """

    force_n: np.ndarray
    pressure_integral_n: float
    area_mm2: float
    peak_mpa: float
    mean_mpa: float
    n_contact_nodes: int
    tangential_fraction: float = 0.0


def skin_node_areas_and_normals(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each node's share of a triangle surface's area and its area-weighted unit normal.

    Parameters
    ----------
    points : (n, 3) float64
        Node positions (mm).
    triangles : (m, 3) int64
        Normals pointing out of the tissue.

    Returns
    -------
    area : (n,) float64
        A third of the area of each triangle at the node (mm^2; 0 off the surface).
    normal : (n, 3) float64
        Unit normals (0 off the surface).
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    area_vector = 0.5 * np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    area = np.bincount(t.ravel(), weights=np.repeat(np.linalg.norm(area_vector, axis=1) / 3.0, 3), minlength=len(p))
    normal = np.column_stack([np.bincount(t.ravel(), weights=np.repeat(area_vector[:, k], 3), minlength=len(p))
                              for k in range(3)])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    return area, np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)


def pressure_from_forces(points: np.ndarray, triangles: np.ndarray, forces: np.ndarray) -> tuple[np.ndarray, PressureTotals]:
    """The nodal contact pressure of forces on a triangle surface, and its totals.

    Parameters
    ----------
    points : (n, 3) float64
        Deformed node positions (mm).
    triangles : (m, 3) int64
        The skin, each triangle's normal pointing out of the tissue (towards the respirator).
    forces : (n, 3) float64
        The force the respirator exerts on each node (N): the tissue's internal
        force there; 0 off the skin.

    Returns
    -------
    pressure : (n,) float64
        MPa, 0 where open.
    totals : PressureTotals
    """
    area, normal = skin_node_areas_and_normals(points, triangles)
    forces = np.asarray(forces, dtype=np.float64).reshape(-1, 3)
    pressing = -np.einsum("ij,ij->i", forces, normal)
    tangential = np.linalg.norm(forces + pressing[:, None] * normal, axis=1)
    pressure = np.divide(np.clip(pressing, 0.0, None), area, out=np.zeros(len(area)), where=area > 0)
    touching = pressure > CONTACT_PRESSURE_MPA
    pressure = np.where(touching, pressure, 0.0)
    load = pressure * area
    contact_area = float(area[touching].sum())
    integral = float(load.sum())
    normal_sum = float(np.abs(pressing[area > 0]).sum())
    totals = PressureTotals(-(load[:, None] * normal).sum(axis=0), integral, contact_area,
                            float(pressure.max(initial=0.0)), integral / contact_area if contact_area > 0 else 0.0,
                            int(touching.sum()), float(tangential[area > 0].sum() / normal_sum) if normal_sum > 0 else 0.0)
    return pressure, totals
