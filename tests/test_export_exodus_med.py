"""Exodus II and MED carry the zones and face sets (issue 12, item 7).

Exodus: named element blocks, named side sets (Exodus WEDGE side numbers),
node sets; read back with netCDF4 and with VTK's ``vtkIOSSReader`` (ParaView's
Exodus reader). MED: a cell group per zone and a face group per face set;
read back with h5py and with meshio.
"""

from __future__ import annotations

from collections import Counter

import meshio
import numpy as np
import pytest
from judges import JudgeUnavailable
from test_export_nastran import MESHES

from mesher.export import write_mesh

#: Exodus WEDGE sides, 1-based nodes, from SEACAS's exodus-element-types.md.
EXODUS_WEDGE_SIDES = {1: (1, 2, 5, 4), 2: (2, 3, 6, 5), 3: (1, 4, 6, 3), 4: (1, 3, 2), 5: (4, 5, 6)}

#: VTK cell types.
VTK_TRIANGLE, VTK_QUAD, VTK_WEDGE = 5, 9, 13


def cycles(faces) -> Counter:
    """Faces (lists of node ids) as a multiset of node cycles: rotated to the smallest
    node first, direction kept, so equal cycles mean the same face, same orientation."""
    out = Counter()
    for face in faces:
        face = list(face)
        start = face.index(min(face))
        out[tuple(face[start:] + face[:start])] += 1
    return out


def mesh_face_cycles(mesh, name) -> Counter:
    tris, quads = mesh.face_nodes(name)
    return cycles(tris.tolist() + quads.tolist())


def zone_counts(mesh) -> np.ndarray:
    return np.bincount(mesh.cell_zone, minlength=len(mesh.zone_names))


@pytest.fixture(scope="module", params=sorted(MESHES))
def mesh(request):
    return MESHES[request.param]()


# --------------------------------------------------------------------------- Exodus

def _names(variable) -> list[str]:
    import netCDF4

    variable.set_auto_mask(False)
    return [str(n) for n in netCDF4.chartostring(variable[:])]


def read_exodus(path) -> dict:
    """Blocks, side sets and node sets of an Exodus file, read with netCDF4 alone."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        n_blocks = len(nc.dimensions["num_el_blk"])
        n_sets = len(nc.dimensions["num_side_sets"]) if "num_side_sets" in nc.dimensions else 0
        n_node_sets = len(nc.dimensions["num_node_sets"]) if "num_node_sets" in nc.dimensions else 0
        return {
            "points": np.column_stack([nc[f"coord{a}"][:] for a in "xyz"]),
            "num_elem": len(nc.dimensions["num_elem"]),
            "block_names": _names(nc["eb_names"]),
            "block_ids": nc["eb_prop1"][:].tolist(),
            "blocks": [np.asarray(nc[f"connect{b}"][:]) - 1 for b in range(1, n_blocks + 1)],
            "elem_types": [nc[f"connect{b}"].elem_type for b in range(1, n_blocks + 1)],
            "side_set_names": _names(nc["ss_names"]) if n_sets else [],
            "side_set_ids": nc["ss_prop1"][:].tolist() if n_sets else [],
            "side_sets": [(np.asarray(nc[f"elem_ss{s}"][:]), np.asarray(nc[f"side_ss{s}"][:]))
                          for s in range(1, n_sets + 1)],
            "node_set_names": _names(nc["ns_names"]) if n_node_sets else [],
            "node_sets": [np.asarray(nc[f"node_ns{s}"][:]) - 1 for s in range(1, n_node_sets + 1)],
        }


def test_exodus_blocks_side_sets_and_node_sets_read_with_netcdf4(tmp_path, mesh):
    write_mesh(mesh, tmp_path / "m.exo")
    exo = read_exodus(tmp_path / "m.exo")
    np.testing.assert_array_equal(exo["points"], mesh.points)

    zones = [z for z, count in enumerate(zone_counts(mesh)) if count]
    assert exo["block_names"] == [mesh.zone_names[z] for z in zones]
    assert exo["block_ids"] == [z + 1 for z in zones]
    assert exo["elem_types"] == ["WEDGE"] * len(zones)
    assert [len(b) for b in exo["blocks"]] == zone_counts(mesh)[zones].tolist()
    # Elements are numbered over the blocks in order: zone by zone, mesh order within.
    connect = np.concatenate(exo["blocks"])
    assert exo["num_elem"] == mesh.n_cells
    np.testing.assert_array_equal(connect, mesh.wedges[np.argsort(mesh.cell_zone, kind="stable")])

    assert exo["side_set_names"] == list(mesh.face_sets)
    assert exo["side_set_ids"] == list(range(1, len(mesh.face_sets) + 1))
    for name, (elements, sides) in zip(exo["side_set_names"], exo["side_sets"]):
        assert len(elements) == len(mesh.face_sets[name])
        assert set(sides.tolist()) <= set(EXODUS_WEDGE_SIDES)
        faces = [connect[e - 1][[n - 1 for n in EXODUS_WEDGE_SIDES[s]]] for e, s in zip(elements, sides)]
        assert cycles(faces) == mesh_face_cycles(mesh, name), name

    assert exo["node_set_names"] == list(mesh.face_sets)
    for name, nodes in zip(exo["node_set_names"], exo["node_sets"]):
        np.testing.assert_array_equal(np.sort(nodes), mesh.node_set(name))


def read_ioss(path) -> dict:
    """What ParaView's Exodus reader (VTK's vtkIOSSReader) makes of a file.

    Returns
    -------
    dict
        ``{"element_blocks": {name: grid}, "side_sets": {name: grid}}``, each
        grid a vtkUnstructuredGrid.
    """
    try:
        from vtkmodules.vtkIOIOSS import vtkIOSSReader
    except ImportError as exc:
        raise JudgeUnavailable(f"VTK with vtkIOSSReader is not installed ({exc})") from None
    reader = vtkIOSSReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    selection = reader.GetSideSetSelection()
    for i in range(selection.GetNumberOfArrays()):
        selection.EnableArray(selection.GetArrayName(i))
    reader.Update()
    output = reader.GetOutputDataObject(0)
    assembly = output.GetDataAssembly()
    found = {}
    for kind in ("element_blocks", "side_sets"):
        node = assembly.GetFirstNodeByPath(f"/IOSS/{kind}")
        entries = {}
        for child in assembly.GetChildNodes(node, False) if node >= 0 else ():
            (index,) = assembly.GetDataSetIndices(child, False)
            entries[assembly.GetAttributeOrDefault(child, "label", "")] = (
                output.GetPartitionedDataSet(index).GetPartition(0))
        found[kind] = entries
    return found


def vtk_volumes(grid) -> np.ndarray:
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkFiltersVerdict import vtkCellSizeFilter

    sizes = vtkCellSizeFilter()
    sizes.SetInputData(grid)
    sizes.Update()
    return vtk_to_numpy(sizes.GetOutput().GetCellData().GetArray("Volume"))


def vtk_faces(grid) -> list[list[int]]:
    """Each cell of a side-set grid as 0-based global node numbers (the ``ids`` point array)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    ids = vtk_to_numpy(grid.GetPointData().GetArray("ids")) - 1
    faces = []
    for c in range(grid.GetNumberOfCells()):
        cell = grid.GetCell(c)
        faces.append([int(ids[cell.GetPointId(k)]) for k in range(cell.GetNumberOfPoints())])
    return faces


@pytest.mark.judge
def test_exodus_in_vtk_ioss_reader(tmp_path, mesh):
    write_mesh(mesh, tmp_path / "m.exo")
    found = read_ioss(tmp_path / "m.exo")
    counts = zone_counts(mesh)
    blocks = found["element_blocks"]
    assert list(blocks) == [name for name, count in zip(mesh.zone_names, counts) if count]
    volumes = mesh.cell_volumes()
    for zone, name in enumerate(mesh.zone_names):
        grid = blocks[name]
        assert grid.GetNumberOfCells() == counts[zone]
        assert {grid.GetCellType(c) for c in range(grid.GetNumberOfCells())} == {VTK_WEDGE}
        block_volumes = vtk_volumes(grid)
        assert (block_volumes > 0).all(), name
        np.testing.assert_allclose(block_volumes.sum(), volumes[mesh.cell_zone == zone].sum(), rtol=1e-9)

    sides = found["side_sets"]
    assert list(sides) == list(mesh.face_sets)
    for name, grid in sides.items():
        tris, quads = mesh.face_nodes(name)
        types = Counter(grid.GetCellType(c) for c in range(grid.GetNumberOfCells()))
        assert types == Counter({VTK_TRIANGLE: len(tris), VTK_QUAD: len(quads)}) - Counter(), name
        # The side numbering is right when IOSS rebuilds each face, same nodes, same orientation.
        assert cycles(vtk_faces(grid)) == mesh_face_cycles(mesh, name), name


def test_exodus_keeps_zone_ids_when_a_zone_is_empty(tmp_path):
    import dataclasses

    mesh = MESHES["two_zone_far"]()
    mesh = dataclasses.replace(mesh, cell_zone=np.asarray(mesh.cell_zone) * 2, zone_names=("a", "unused", "c"),
                               face_sets={**mesh.face_sets, "nothing": np.zeros((0, 2), np.int64)})
    write_mesh(mesh, tmp_path / "m.e")
    exo = read_exodus(tmp_path / "m.e")
    assert exo["block_names"] == ["a", "c"] and exo["block_ids"] == [1, 3]
    assert "nothing" not in exo["side_set_names"] and "nothing" not in exo["node_set_names"]
    assert len(exo["side_set_names"]) == len(mesh.face_sets) - 1


# --------------------------------------------------------------------------- MED

def read_med(path) -> tuple[dict, dict]:
    """Cell sections ``{MED type: (nodes (n, c) 0-based, families (n,))}`` and
    ``{family number: [group names]}`` of a MED file, read with h5py alone."""
    import h5py

    with h5py.File(path, "r") as f:
        (mesh_name,) = f["ENS_MAA"].keys()
        (step,) = f["ENS_MAA"][mesh_name].keys()
        sections = {}
        for med_type, section in f["ENS_MAA"][mesh_name][step]["MAI"].items():
            count = section["NOD"].attrs["NBR"]
            nodes = section["NOD"][()].reshape(count, -1, order="F") - 1
            sections[med_type] = (nodes, section["FAM"][()])
        groups = {}
        for family in f["FAS"][mesh_name]["ELEME"].values():
            names = family["GRO"]["NOM"][()]
            groups[int(family.attrs["NUM"])] = [bytes(row).rstrip(b"\0").decode() for row in names.astype(np.uint8)]
        assert "FAMILLE_ZERO" in f["FAS"][mesh_name]
    return sections, groups


def cells_of_group(sections: dict, groups: dict, group: str) -> dict:
    """``{MED type: nodes of the cells whose family holds group}``."""
    numbers = [number for number, names in groups.items() if group in names]
    return {med_type: nodes[np.isin(families, numbers)] for med_type, (nodes, families) in sections.items()}


def test_med_groups_read_with_h5py(tmp_path, mesh):
    write_mesh(mesh, tmp_path / "m.med")
    sections, groups = read_med(tmp_path / "m.med")
    assert set(sections) == {"PE6", "TR3", "QU4"}
    np.testing.assert_array_equal(sections["PE6"][0], mesh.wedges)
    assert all(number < 0 for number in groups)  # element families are negative in MED
    for zone, name in enumerate(mesh.zone_names):
        cells = cells_of_group(sections, groups, name)
        np.testing.assert_array_equal(cells["PE6"], mesh.wedges[mesh.cell_zone == zone])
        assert len(cells["TR3"]) == len(cells["QU4"]) == 0
    for name in mesh.face_sets:
        cells = cells_of_group(sections, groups, name)
        assert len(cells["PE6"]) == 0
        assert len(cells["TR3"]) + len(cells["QU4"]) == len(mesh.face_sets[name]), name
        assert cycles(cells["TR3"].tolist() + cells["QU4"].tolist()) == mesh_face_cycles(mesh, name), name


def test_med_groups_read_with_meshio(tmp_path, mesh):
    write_mesh(mesh, tmp_path / "m.med")
    back = meshio.read(tmp_path / "m.med")
    sizes = Counter()
    for block, families in zip(back.cells, back.cell_data["cell_tags"]):
        for number, count in Counter(families.tolist()).items():
            for group in back.cell_tags[number]:
                sizes[(block.type, group)] += count
    expected = Counter({("wedge", name): int(count) for name, count in zip(mesh.zone_names, zone_counts(mesh))})
    for name in mesh.face_sets:
        tris, quads = mesh.face_nodes(name)
        expected += Counter({("triangle", name): len(tris), ("quad", name): len(quads)})
    assert sizes == expected


def test_med_face_in_two_sets_is_one_cell_in_both_groups(tmp_path):
    import dataclasses

    mesh = MESHES["two_zone_far"]()
    sets = {**mesh.face_sets, "bottom_too": mesh.face_sets["surface1"][::2], "nothing": np.zeros((0, 2), np.int64)}
    mesh = dataclasses.replace(mesh, face_sets=sets)
    write_mesh(mesh, tmp_path / "m.med")
    sections, groups = read_med(tmp_path / "m.med")
    distinct = sum(len(mesh.face_sets[name]) for name in mesh.face_sets if name not in ("bottom_too", "nothing"))
    assert len(sections["TR3"][0]) + len(sections["QU4"][0]) == distinct
    assert ["surface1", "bottom_too"] in groups.values() and ["surface1"] in groups.values()
    assert not any("nothing" in names for names in groups.values())
    for name in ("surface1", "bottom_too"):
        cells = cells_of_group(sections, groups, name)
        assert cycles(cells["TR3"].tolist()) == mesh_face_cycles(mesh, name)


def test_the_same_mesh_gives_the_same_exodus_bytes(tmp_path):
    """No unwritten padding carries stale memory into the file (a session rebuilds it byte for byte)."""
    from synthetic import block_wedge_mesh

    mesh = block_wedge_mesh(3, 3, 3)
    files = set()
    for i in range(12):
        write_mesh(mesh, tmp_path / f"m{i}.exo", "exodus")
        files.add((tmp_path / f"m{i}.exo").read_bytes())
    assert len(files) == 1
