"""Salome MED ``.med`` (HDF5, MED 3.0 layout through meshio's writer): zones and face sets as groups.

- **nodes**: coordinates (mm), exact.
- **cells**: all wedges in one ``PE6`` section, in the mesh's order (Gmsh's
  wedge order, which is MED's), each zone a cell group of that name.
- **faces**: every face of every face set once, as ``TR3`` and ``QU4`` cells
  (nodes outward from the cell that owns them in the first set that holds
  them), each non-empty face set a group of that name, so Salome, Code_Aster
  (``GROUP_MA``) and meshio see the boundaries by name.

MED gives each cell one family and each family a list of groups; element
families are negative. Zone ``z`` is family ``-(z + 1)``; faces take one family
per distinct combination of face sets they belong to, numbered on from
``-(n_zones + 1)``. Family names are meshio's ``FAM_<number>_<groups>``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..errors import ExportError
from ..indexing import unique_rows
from ..volume import VolumeMesh
from . import register_format
from ._packages import require_package

#: MED's longest group name (MED_LNAME_SIZE) and family name (MED_NAME_SIZE).
MED_GROUP_NAME_LENGTH = 80
MED_FAMILY_NAME_LENGTH = 64


def _distinct_faces(per_set: list[np.ndarray], size: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct faces of one shape over several face sets, and which sets hold each.

    Parameters
    ----------
    per_set : list of (f_s, c) int64
        Node indices of each set's faces of one shape.
    size : int
        ``c``, nodes per face (3 or 4).

    Returns
    -------
    nodes : (u, c) int64
        Each distinct face once, as the first set that holds it gives it.
    member : (u, len(per_set)) bool
        ``member[f, s]``: face ``f`` is in set ``s``.
    """
    nodes = np.concatenate([np.zeros((0, size), np.int64), *per_set])
    owner = np.repeat(np.arange(len(per_set)), [len(f) for f in per_set])
    first, inverse = unique_rows(np.sort(nodes, axis=1))
    member = np.zeros((len(first), len(per_set)), dtype=bool)
    member[inverse, owner] = True
    return nodes[first], member


def med_groups(mesh: VolumeMesh) -> tuple[list, list, dict]:
    """Cell sections, their family numbers and the families' groups.

    Returns
    -------
    cells : list of (str, ndarray)
        meshio cell blocks: ``("wedge", (k, 6))`` then the non-empty of
        ``("triangle", (t, 3))`` and ``("quad", (q, 4))``.
    families : list of (n,) int32
        Family number of each cell of each block.
    groups : dict of int to list of str
        Group names of each family number.
    """
    n_zones = len(mesh.zone_names)
    cells = [("wedge", np.asarray(mesh.wedges))]
    families = [-(np.asarray(mesh.cell_zone, dtype=np.int32) + 1)]
    groups = {-(z + 1): [name] for z, name in enumerate(mesh.zone_names)}

    names = [name for name, rows in mesh.face_sets.items() if len(rows)]
    faces = [mesh.face_nodes(name) for name in names]
    shapes = [_distinct_faces([f[shape] for f in faces], size) for shape, size in ((0, 3), (1, 4))]
    members = np.concatenate([member for _, member in shapes])
    # Complemented rows sort the combinations in the order of the sets (first set first).
    first, combination = unique_rows((~members).astype(np.int64))
    for index, row in enumerate(members[first]):
        groups[-(n_zones + 1 + index)] = [name for name, held in zip(names, row) if held]
    face_family = (-(n_zones + 1 + combination)).astype(np.int32)
    start = 0
    for cell_type, (nodes, _) in zip(("triangle", "quad"), shapes):
        if len(nodes):
            cells.append((cell_type, nodes))
            families.append(face_family[start:start + len(nodes)])
        start += len(nodes)
    _check_names(groups)
    return cells, families, groups


def _check_names(groups: dict) -> None:
    """Refuse group or (meshio's) family names longer than MED allows."""
    for number, names in groups.items():
        for name in names:
            if len(name.encode("utf-8")) > MED_GROUP_NAME_LENGTH:
                raise ExportError(f"MED: group name {name!r} has {len(name)} characters; "
                                  f"expected at most {MED_GROUP_NAME_LENGTH}")
        family = f"FAM_{number}_" + "_".join(names)
        if len(family.encode("utf-8")) > MED_FAMILY_NAME_LENGTH:
            raise ExportError(f"MED: family name {family!r} of the groups {', '.join(names)} has {len(family)} "
                              f"characters; expected at most {MED_FAMILY_NAME_LENGTH} (shorten the names)")


def write_med(mesh: VolumeMesh, path: Path) -> None:
    """MED through meshio, built in memory and then written by Python.

    meshio leaves its HDF5 file open when a write fails (a full disk); the
    half-closed h5py object then crashes the interpreter at exit. Building the
    file in a BytesIO keeps HDF5 away from the disk, and the final write is an
    ordinary one whose errors are ordinary OSErrors.

    Parameters
    ----------
    mesh : VolumeMesh
    path : Path

    Raises
    ------
    ExportError
        h5py is not installed, or a name is too long for MED.
    """
    require_package("h5py", "MED")
    import meshio
    from meshio.med._med import write as med_write

    cells, families, groups = med_groups(mesh)
    out = meshio.Mesh(np.asarray(mesh.points), cells, cell_data={"cell_tags": families})
    out.cell_tags = groups
    buffer = io.BytesIO()
    med_write(buffer, out)
    with open(path, "wb") as target:
        target.write(buffer.getbuffer())


register_format("med", (".med",), write_med, "Salome MED (HDF5): zones as cell groups, face sets as face groups")
