"""Gmsh MSH 4.1 ASCII, written directly with numpy.

meshio's 4.1 writer needs the Gmsh model (``gmsh:dim_tags``) that a pentamesh
mesh does not have, so this module builds the model from the mesh itself:

- one discrete **volume** entity per zone (entity tag = zone index + 1), in
  the physical volume named after the zone;
- one discrete **surface** entity per face set (entity tag = set index + 1),
  in the physical surface named after the set, bounding the zones whose cells
  own (or, for interfaces, share) its faces.

Physical tags are those of the Gmsh 2.2 export (:func:`gmsh_physical_tags`):
zones 1 .. n_zones, then the face sets in order, so both files carry the same
groups. Zones and face sets with no cells or faces are left out.

Nodes
-----
In MSH 4.1 every node belongs to exactly one entity block. As Gmsh does when
it meshes a model, a node lies on the lowest-dimensional entity it touches: a
node of a face set goes to the first set (in ``mesh.face_sets`` order) that
holds it, any other node to the lowest zone whose wedges use it; nodes no wedge
uses go to the first volume. Node tags are ``index + 1`` and element tags of
wedges ``cell + 1`` (faces follow from ``n_cells + 1``), so Gmsh's tags give
pentamesh's numbering back. (meshio stores points in file order, i.e. grouped
by entity; its element connectivity refers to that order.)

OpenFOAM v1912's ``gmshToFoam`` misreads MSH 4.1 (pentamesh's and Gmsh's own
files alike: the geometry comes out scrambled and checkMesh fails), so OpenFOAM
users of that version need ``gmsh22``.

Numbers go out through one ``%`` over a repeated row format, which runs in C;
coordinates use ``%.17g`` so every float64 reads back exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ExportError
from ..volume import WEDGE_FACES, VolumeMesh
from . import register_format

#: Gmsh element type numbers.
PRISM, TRIANGLE, QUAD = 6, 2, 3


def gmsh_physical_tags(mesh: VolumeMesh) -> tuple[list[int], list[int]]:
    """Physical tags of zones (dim 3) and face sets (dim 2), in mesh order.

    Returns
    -------
    zone_tags : list of int
        ``1 .. n_zones``.
    set_tags : list of int
        ``n_zones + 1 ..`` in the order of ``mesh.face_sets``.
    """
    n_zones = len(mesh.zone_names)
    return list(range(1, n_zones + 1)), list(range(n_zones + 1, n_zones + 1 + len(mesh.face_sets)))


def _rows(fmt: str, array: np.ndarray) -> str:
    """``fmt`` (one row, ending in a newline) applied to every row of a 2-D array."""
    if len(array) == 0:
        return ""
    return (fmt * len(array)) % tuple(array.ravel().tolist())


def _int_rows(array: np.ndarray) -> str:
    return _rows(" ".join(["%d"] * array.shape[1]) + "\n", array)


def _bbox(points: np.ndarray) -> str:
    return " ".join("%.17g" % v for v in (*points.min(axis=0), *points.max(axis=0)))


def _node_mask(n_points: int, nodes: np.ndarray) -> np.ndarray:
    """(n_points,) bool: True for the nodes in ``nodes`` (any shape)."""
    mask = np.zeros(n_points, dtype=bool)
    mask[nodes.ravel()] = True
    return mask


def _face_keys(nodes: np.ndarray) -> np.ndarray:
    nodes = np.ascontiguousarray(np.sort(nodes, axis=1))
    return nodes.view([("", nodes.dtype)] * nodes.shape[1]).ravel()


def _zones_sharing(mesh: VolumeMesh, faces: list[np.ndarray], exclude: np.ndarray) -> set[int]:
    """Zones of cells other than ``exclude`` that have one of ``faces`` (interfaces).

    Only cells using a node of the faces are examined, so this stays cheap.
    """
    used = np.zeros(mesh.n_points, dtype=bool)
    for f in faces:
        used[f.ravel()] = True
    candidates = np.flatnonzero(used[mesh.wedges].any(axis=1))
    candidates = candidates[~np.isin(candidates, exclude)]
    zones = set()
    for f, locals_ in zip(faces, ((0, 1), (2, 3, 4))):
        if len(f) == 0 or len(candidates) == 0:
            continue
        wanted = np.sort(_face_keys(f))
        for local in locals_:
            keys = _face_keys(mesh.wedges[candidates][:, list(WEDGE_FACES[local])])
            pos = np.minimum(np.searchsorted(wanted, keys), len(wanted) - 1)
            hit = wanted[pos] == keys
            zones.update(np.unique(mesh.cell_zone[candidates[hit]]).tolist())
    return zones


def write_gmsh41(mesh: VolumeMesh, path: Path) -> None:
    """Write a wedge mesh as Gmsh MSH 4.1 ASCII with physical groups and entities.

    Parameters
    ----------
    mesh : VolumeMesh
        Checked by :func:`mesher.export.check_exportable` before this is called.
    path : Path
        File to write.
    """
    zones = [z for z in range(len(mesh.zone_names)) if (mesh.cell_zone == z).any()]
    cells_of = {z: np.flatnonzero(mesh.cell_zone == z) for z in zones}
    sets = []  # (set index, name, triangles, quads, owner cells)
    for j, name in enumerate(mesh.face_sets):
        tris, quads = mesh.face_nodes(name)
        if len(tris) + len(quads):
            sets.append((j, name, tris, quads, np.asarray(mesh.face_sets[name])[:, 0]))
    nodes = _NodeEntities.of(mesh, zones, cells_of, sets)
    out = ["$MeshFormat\n4.1 0 8\n$EndMeshFormat\n"]
    out += _physical_names_section(mesh, zones, sets)
    out += _entities_section(mesh, zones, sets, nodes)
    out += _nodes_section(mesh.points, nodes)
    out += _elements_section(mesh, zones, cells_of, sets)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.writelines(out)


@dataclass(frozen=True)
class _NodeEntities:
    """The entity each node belongs to (module docstring, Nodes).

    Attributes
    ----------
    zone_nodes : dict of int to (n,) bool
        Nodes used by the wedges of each zone.
    set_nodes : dict of int to (n,) bool
        Nodes of the faces of each face set (by set index).
    entity_dim : (n,) int64
        3 for a volume, 2 for a surface.
    entity_tag : (n,) int64
        Zone index + 1 or set index + 1.
    node_order : (n,) int64
        Nodes by block: volume blocks first, then surfaces; ascending node
        tags within a block.
    """

    zone_nodes: dict
    set_nodes: dict
    entity_dim: np.ndarray
    entity_tag: np.ndarray
    node_order: np.ndarray

    @classmethod
    def of(cls, mesh: VolumeMesh, zones: list, cells_of: dict, sets: list) -> "_NodeEntities":
        """Classify the nodes of ``mesh``: entities are assigned from the last
        to the first, so the first one that holds a node keeps it."""
        n_points = mesh.n_points
        zone_nodes = {z: _node_mask(n_points, mesh.wedges[cells_of[z]]) for z in zones}
        set_nodes = {j: _node_mask(n_points, np.concatenate([t.ravel(), q.ravel()])) for j, _, t, q, _ in sets}
        entity_dim = np.full(n_points, 3, dtype=np.int64)
        entity_tag = np.full(n_points, zones[0] + 1, dtype=np.int64)
        for z in reversed(zones):
            entity_tag[zone_nodes[z]] = z + 1
        for j in reversed(list(set_nodes)):
            entity_dim[set_nodes[j]] = 2
            entity_tag[set_nodes[j]] = j + 1
        node_order = np.argsort((3 - entity_dim) * (n_points + len(mesh.face_sets) + len(mesh.zone_names) + 1)
                                + entity_tag, kind="stable")
        return cls(zone_nodes, set_nodes, entity_dim, entity_tag, node_order)


def _physical_names_section(mesh: VolumeMesh, zones: list, sets: list) -> list[str]:
    """``$PhysicalNames``: the zones (dim 3) and face sets (dim 2) that have cells or faces.

    Raises
    ------
    ExportError
        A name that Gmsh cannot hold (empty, a double quote or a line break).
    """
    zone_tags, set_tags = gmsh_physical_tags(mesh)
    names = [(3, zone_tags[z], mesh.zone_names[z]) for z in zones]
    names += [(2, set_tags[j], name) for j, name, *_ in sets]
    for _, _, name in names:
        # $PhysicalNames has no escapes: a quote or line break would end the name.
        if not name or any(c in name for c in '"\r\n'):
            raise ExportError(f"zone or face set name {name!r} cannot be written to Gmsh; "
                              "expected a non-empty name without double quotes or line breaks")
    out = [f"$PhysicalNames\n{len(names)}\n"]
    out.extend(f'{dim} {tag} "{name}"\n' for dim, tag, name in names)
    out.append("$EndPhysicalNames\n")
    return out


def _entities_section(mesh: VolumeMesh, zones: list, sets: list, nodes: _NodeEntities) -> list[str]:
    """``$Entities``: a surface per face set, a volume per zone bounded by the sets on it."""
    zone_tags, set_tags = gmsh_physical_tags(mesh)
    points = mesh.points
    bounded_by = {z: [] for z in zones}
    for j, name, tris, quads, owners in sets:
        touching = set(np.unique(mesh.cell_zone[owners]).tolist())
        if mesh.face_set_kinds.get(name) == "interface" or name.startswith("interface"):
            touching |= _zones_sharing(mesh, [tris, quads], owners)
        for z in sorted(touching & set(zones)):
            bounded_by[z].append(j + 1)
    out = [f"$Entities\n0 0 {len(sets)} {len(zones)}\n"]
    for j, *_ in sets:
        out.append(f"{j + 1} {_bbox(points[nodes.set_nodes[j]])} 1 {set_tags[j]} 0\n")
    for z in zones:
        bounds = bounded_by[z]
        out.append(f"{z + 1} {_bbox(points[nodes.zone_nodes[z]])} 1 {zone_tags[z]} "
                   f"{len(bounds)}{''.join(f' {b}' for b in bounds)}\n")
    out.append("$EndEntities\n")
    return out


def _nodes_section(points: np.ndarray, nodes: _NodeEntities) -> list[str]:
    """``$Nodes``: one block per consecutive run of one (dim, tag) in the node order."""
    n_points = len(points)
    node_order = nodes.node_order
    keys = nodes.entity_dim[node_order] * (1 << 32) + nodes.entity_tag[node_order]
    starts = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]])
    ends = np.r_[starts[1:], n_points]
    out = [f"$Nodes\n{len(starts)} {n_points} 1 {n_points}\n"]
    for s, e in zip(starts, ends):
        block = node_order[s:e]
        out.append(f"{nodes.entity_dim[block[0]]} {nodes.entity_tag[block[0]]} 0 {e - s}\n")
        out.append(_rows("%d\n", (block + 1)[:, None]))
        out.append(_rows("%.17g %.17g %.17g\n", points[block]))
    out.append("$EndNodes\n")
    return out


def _elements_section(mesh: VolumeMesh, zones: list, cells_of: dict, sets: list) -> list[str]:
    """``$Elements``: the wedges of each zone (tags ``cell + 1``), then the faces of each set."""
    blocks = []  # (dim, entity tag, type, element tags, node indices)
    for z in zones:
        cells = cells_of[z]
        blocks.append((3, z + 1, PRISM, cells + 1, mesh.wedges[cells]))
    next_tag = mesh.n_cells + 1
    for j, _, tris, quads, _ in sets:
        for kind, nodes in ((TRIANGLE, tris), (QUAD, quads)):
            if len(nodes):
                blocks.append((2, j + 1, kind, np.arange(next_tag, next_tag + len(nodes)), nodes))
                next_tag += len(nodes)
    n_elements = next_tag - 1
    out = [f"$Elements\n{len(blocks)} {n_elements} 1 {n_elements}\n"]
    for dim, tag, kind, element_tags, nodes in blocks:
        out.append(f"{dim} {tag} {kind} {len(nodes)}\n")
        out.append(_int_rows(np.column_stack([element_tags, nodes + 1])))
    out.append("$EndElements\n")
    return out


register_format(
    "gmsh", (".msh",), write_gmsh41,
    "Gmsh 4.1 ASCII with physical groups and entities (for OpenFOAM v1912 gmshToFoam use gmsh22)",
)
