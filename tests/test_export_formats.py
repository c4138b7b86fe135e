"""FEBio, VTU, Nastran / Exodus / MED exports, refusal of inverted meshes, and
``pentamesh convert``; each read back by a reader pentamesh did not write."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from judges import checkmesh, vtk_read_volumes
from synthetic import block_wedge_mesh, inverted
from test_export_fluent import two_zone_mesh

from mesher.cli import main
from mesher.errors import ExportError
from mesher.export import FORMATS, _load_all, write_mesh

_load_all()

#: A mesh far from the origin with long negative coordinates (Nastran's trap).
FAR = dict(origin=(-123.456789012345, -0.000123456789, -98765.4321))


def face_key_set(nodes_list):
    return {tuple(sorted(f)) for nodes in nodes_list for f in np.asarray(nodes).tolist()}


# --------------------------------------------------------------------------- FEBio

FEBIO4_MESH_CHILDREN = {"Nodes", "Elements", "NodeSet", "Surface", "Edge", "ElementSet", "SurfacePair", "DiscreteSet"}
FEBIO4_SECTIONS = {"Module", "Globals", "Control", "Material", "Mesh", "MeshDomains", "MeshData", "Include",
                   "Initial", "Boundary", "Loads", "Contact", "Discrete", "Constraints", "Code", "LoadData",
                   "Rigid", "Step", "MeshAdaptor", "Output"}


def test_febio_reads_back_with_counts_ids_and_outward_facets(tmp_path):
    mesh = two_zone_mesh()
    out = tmp_path / "m.feb"
    write_mesh(mesh, out)
    root = ET.parse(out).getroot()
    assert root.tag == "febio_spec" and root.get("version") == "4.0"
    sections = [child.tag for child in root]
    assert sections[0] == "Module" and set(sections) <= FEBIO4_SECTIONS
    assert sections.index("Material") < sections.index("Mesh") < sections.index("MeshDomains")
    mesh_node = root.find("Mesh")
    assert {c.tag for c in mesh_node} <= FEBIO4_MESH_CHILDREN

    nodes = mesh_node.find("Nodes").findall("node")
    assert [int(n.get("id")) for n in nodes] == list(range(1, mesh.n_points + 1))
    points = np.array([[float(v) for v in n.text.split(",")] for n in nodes])
    np.testing.assert_array_equal(points, mesh.points)

    blocks = mesh_node.findall("Elements")
    assert [b.get("name") for b in blocks] == ["inner", "outer"]
    assert all(b.get("type") == "penta6" for b in blocks)
    elems = [e for b in blocks for e in b.findall("elem")]
    elem_zone = np.concatenate([np.full(len(b.findall("elem")), z) for z, b in enumerate(blocks)])
    assert sorted(int(e.get("id")) for e in elems) == list(range(1, mesh.n_cells + 1))
    connectivity = np.array([[int(v) for v in e.text.split(",")] for e in elems]) - 1
    assert {tuple(r) for r in connectivity.tolist()} == {tuple(r) for r in mesh.wedges.tolist()}
    # FEBio's penta6 Jacobian sign is Gmsh's: det[x1 - x0, x2 - x0, x3 - x0] > 0 for every element.
    p = points[connectivity]
    assert (np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])) > 0).all()

    # Element sets: each Elements block is one (FEBio makes it); no repeated names.
    element_sets = [s.get("name") for s in mesh_node.findall("ElementSet")]
    assert not set(element_sets) & {"inner", "outer"}

    centroids = p.mean(axis=1)
    key_to_cell = {}
    for cell, wedge in enumerate(connectivity.tolist()):
        for face in ([0, 2, 1], [3, 4, 5], [0, 1, 4, 3], [1, 2, 5, 4], [2, 0, 3, 5]):
            key_to_cell.setdefault(tuple(sorted(wedge[i] for i in face)), []).append(cell)
    for name in mesh.face_sets:
        node_set = mesh_node.find(f"NodeSet[@name='{name}']")
        ids = np.array([int(v) for v in node_set.text.replace("\n", "").split(",")])
        np.testing.assert_array_equal(ids, mesh.node_set(name) + 1)
        surface = mesh_node.find(f"Surface[@name='{name}']")
        facets = [[int(v) - 1 for v in f.text.split(",")] for f in surface]
        assert [f.tag for f in surface] == ["tri3" if len(f) == 3 else "quad4" for f in facets]
        assert face_key_set([facets]) == face_key_set(mesh.face_nodes(name))
        for facet in facets:
            cells = key_to_cell[tuple(sorted(facet))]
            if len(cells) == 2:  # an interface: outward from the lower zone
                cells = [c for c in cells if elem_zone[c] == 0]
            q = points[facet]
            normal = np.cross(q[1] - q[0], q[2] - q[0])
            assert normal @ (q.mean(axis=0) - centroids[cells[0]]) > 0, (name, facet)

    materials = {m.get("name") for m in root.find("Material")}
    domains = root.find("MeshDomains").findall("SolidDomain")
    assert [d.get("name") for d in domains] == ["inner", "outer"]
    assert all(d.get("mat") in materials for d in domains)


# --------------------------------------------------------------------------- VTU

def test_vtu_linear_positive_in_vtk97_and_the_default_is_the_mirror(tmp_path):
    mesh = two_zone_mesh()
    write_mesh(mesh, tmp_path / "new.vtu", fmt="vtu-linear")
    write_mesh(mesh, tmp_path / "old.vtu")
    volumes = vtk_read_volumes(tmp_path / "new.vtu")
    np.testing.assert_allclose(volumes, mesh.cell_volumes(), rtol=1e-12)
    # The legacy file holds the other convention: VTK 9.7 sees exactly the
    # negated volumes, which VTK <= 9.6 sees as positive (measured, module docs).
    np.testing.assert_allclose(vtk_read_volumes(tmp_path / "old.vtu"), -volumes, rtol=1e-12)
    data = meshio.read(tmp_path / "new.vtu").cell_data
    for name in ("zone", "layer", "column", "skewness", "aspect_ratio", "squish", "orthogonal_quality",
                 "scaled_jacobian", "edge_ratio", "volume"):
        assert name in data, name
    np.testing.assert_array_equal(data["zone"][0], mesh.cell_zone)
    np.testing.assert_allclose(data["volume"][0], mesh.cell_volumes(), rtol=1e-9)


# --------------------------------------------------------------------------- meshio formats

@pytest.mark.parametrize("suffix", [".nas", ".exo", ".med"])
def test_meshio_formats_round_trip(tmp_path, suffix):
    mesh = block_wedge_mesh(3, 2, 2, size=(3.3333333333, 2.0, 1.7777777), **FAR)
    out = tmp_path / f"m{suffix}"
    write_mesh(mesh, out)
    back = meshio.read(out)
    wedges = np.concatenate([c.data for c in back.cells if c.type == "wedge"])
    np.testing.assert_array_equal(wedges, mesh.wedges)
    if suffix == ".nas":
        # 16-character fields: 10 significant digits, relative error <= 5e-10.
        np.testing.assert_allclose(back.points, mesh.points, rtol=5e-10, atol=0)
        assert not np.array_equal(back.points, mesh.points)  # the test data needs the rounding
    else:
        np.testing.assert_array_equal(back.points, mesh.points)
    if suffix == ".exo":
        for name in mesh.face_sets:
            np.testing.assert_array_equal(np.sort(back.point_sets[name]), mesh.node_set(name))


# --------------------------------------------------------------------------- refusal

@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_inverted_wedge_refused_by_every_format(tmp_path, fmt):
    mesh = inverted(block_wedge_mesh(2, 2, 2), cells=(3,))
    target = tmp_path / f"out{FORMATS[fmt].extensions[0]}"
    with pytest.raises(ExportError, match="non-positive volume"):
        write_mesh(mesh, target, fmt=fmt)
    assert list(tmp_path.iterdir()) == []
    # With force the file is written. (Not for Fluent: turning a wedge inside out
    # swaps its local faces, so the face sets no longer name boundary faces, and
    # the Fluent writer refuses that on its own.)
    if fmt != "fluent":
        write_mesh(mesh, target, fmt=fmt, force=True)
        assert target.is_file() and list(tmp_path.iterdir()) == [target]


# --------------------------------------------------------------------------- convert

def test_convert_gmsh22_to_fluent_keeps_zones_and_sets(tmp_path, capsys):
    mesh = two_zone_mesh()
    source = tmp_path / "in.msh"
    write_mesh(mesh, source, fmt="gmsh22")
    target = tmp_path / "out.msh"
    assert main(["convert", str(source), str(target), "--format", "fluent"]) == 0
    assert "zones inner, outer" in capsys.readouterr().out
    result = checkmesh(target, "fluent3DMeshToFoam", tmp_path / "case")
    assert result.ok, result.text
    assert result.patches == {"surface1": 12, "surface2": 12, "lateral": 40}
    assert result.cell_zones == ["inner", "outer"]

    from mesher.commands.convert import read_volume_mesh

    back, reordered = read_volume_mesh(source)
    assert not reordered and back.zone_names == ("inner", "outer")
    assert back.face_set_kinds == {"surface1": "wall", "surface2": "wall", "lateral": "patch",
                                   "interface": "interface"}
    for name in mesh.face_sets:
        assert face_key_set(back.face_nodes(name)) == face_key_set(mesh.face_nodes(name))
    # Interfaces are taken from the lower zone's side, as pentamesh gives them.
    assert (back.cell_zone[back.face_sets["interface"][:, 0]] == 0).all()


def test_convert_reorders_a_file_in_the_other_wedge_convention(tmp_path, capsys):
    mesh = block_wedge_mesh(2, 2, 2)
    write_mesh(mesh, tmp_path / "in.vtu", fmt="vtu-linear")  # VTK 9.7 order; meshio reads it as the old one
    assert main(["convert", str(tmp_path / "in.vtu"), str(tmp_path / "out.inp")]) == 0
    assert "reordered" in capsys.readouterr().out
    back = meshio.read(tmp_path / "out.inp")
    np.testing.assert_array_equal(back.cells[0].data, mesh.wedges)


def test_convert_refuses_tetrahedra(tmp_path, capsys):
    tet = meshio.Mesh(np.eye(4, 3), [("tetra", np.array([[0, 1, 2, 3]]))])
    meshio.write(tmp_path / "tet.vtu", tet)
    assert main(["convert", str(tmp_path / "tet.vtu"), str(tmp_path / "out.msh")]) == 2
    assert "expected 6-node wedges only" in capsys.readouterr().err
    assert not (tmp_path / "out.msh").exists()
