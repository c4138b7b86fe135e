"""The VTU wedge convention (see :mod:`mesher.export.meshio_formats`): the default
``.vtu`` is right in VTK 9.3 (every ParaView through 6.1), in meshio and on the
way to CalculiX, ``vtu-linear`` in VTK 9.7, each clipping and slicing with its
cell data; ``vtu-lagrange`` has the right volume in both VTK, and the VTK
defect that keeps it from being the default (cell data on clipped pieces) is
pinned.

VTK 9.7 reads in this process; VTK 9.3 (the old linear-wedge order, as in
ParaView up to 6.1) runs in the judge environment ``.judges/vtk93``.
"""

from __future__ import annotations

import io
import warnings
from contextlib import redirect_stderr, redirect_stdout

import meshio
import numpy as np
import pytest

from judges import (run_calculix, static_step, vtk93_cell_sizes, vtk93_clip_volume, vtk93_cut_cell_data,
                    vtk93_field_data, vtk_cell_types, vtk_clip_volume, vtk_cut_cell_data, vtk_field_data,
                    vtk_read_volumes)
from test_export_fluent import two_zone_mesh

from mesher.cli import main
from mesher.commands.convert import read_volume_mesh
from mesher.export import FORMATS, write_mesh
from mesher.export.meshio_formats import OLD_VTK_WEDGE_ORDER, WEDGE_CONVENTION_FIELD
from mesher.volume import wedge_volumes

FACE = "headforms/niosh_medium_20k_face.stl"
MASK = "respirators/invert_m_on_niosh_medium.stl"

#: The convention array each VTU format must carry: VTK cell type, then the file order.
CONVENTIONS = {
    "vtu": [13, *OLD_VTK_WEDGE_ORDER],
    "vtu-linear": [13, 0, 1, 2, 3, 4, 5],
    "vtu-lagrange": [73, 0, 1, 2, 3, 4, 5],
}


@pytest.fixture(scope="module")
def niosh_mesh(shared_data):
    """The NIOSH face and the Invert mask meshed at 3 mm: about 7,000 wedges."""
    from mesher.pipeline import MeshSettings, mesh_two_surfaces
    from mesher.surface_io import read_surfaces

    face, mask = read_surfaces([shared_data / FACE, shared_data / MASK])
    return mesh_two_surfaces(face, mask, MeshSettings(grid_mm=3.0)).mesh


@pytest.fixture(params=["two_zones", "niosh"])
def mesh(request):
    """A small synthetic two-zone block, and a real mesh."""
    return two_zone_mesh() if request.param == "two_zones" else request.getfixturevalue("niosh_mesh")


def read_quietly(path):
    with warnings.catch_warnings(), redirect_stdout(io.StringIO()), redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        return meshio.read(path)


def centre_plane(mesh):
    """A plane through the middle of the mesh's bounding box, tilted against the axes."""
    points = np.asarray(mesh.points)
    return 0.5 * (points.min(axis=0) + points.max(axis=0)), np.array([1.0, 0.3, 0.2])


# --------------------------------------------------------------------------- VTK

@pytest.mark.judge
def test_default_vtu_is_the_one_every_paraview_release_reads():
    assert FORMATS["vtu"].default and "VTK <= 9.6" in FORMATS["vtu"].description
    assert "VTK >= 9.7" in FORMATS["vtu-linear"].description


@pytest.mark.judge
def test_lagrange_vtu_is_positive_in_vtk97_and_vtk93(tmp_path, mesh):
    path = tmp_path / "mesh.vtu"
    assert write_mesh(mesh, path, fmt="vtu-lagrange").name == "vtu-lagrange"
    assert (vtk_cell_types(path) == 73).all()
    expected = mesh.cell_volumes()
    for version, volumes in (("9.7", vtk_read_volumes(path)), ("9.3", vtk93_cell_sizes(path))):
        assert len(volumes) == mesh.n_cells, version
        assert (volumes > 0).all(), f"VTK {version}: {int((volumes <= 0).sum())} of {mesh.n_cells} cells inside out"
        # The side faces of pentamesh's wedges are planar, so VTK's split of
        # the cell gives the same volume as pentamesh's own.
        np.testing.assert_allclose(volumes, expected, rtol=1e-9, err_msg=f"VTK {version}")


@pytest.mark.judge
def test_lagrange_vtu_clips_to_a_positive_half_in_both_vtk(tmp_path, mesh):
    """Both clip filters of both VTK versions keep the same, right-side-out half."""
    path = tmp_path / "mesh.vtu"
    write_mesh(mesh, path, fmt="vtu-lagrange")
    origin, normal = centre_plane(mesh)
    halves = {
        (version, table): clip(path, origin, normal, table_based=table)
        for version, clip in (("9.7", vtk_clip_volume), ("9.3", vtk93_clip_volume))
        for table in (False, True)
    }
    # Reference: the linear wedge in the order each VTK wants.
    write_mesh(mesh, tmp_path / "linear.vtu", fmt="vtu-linear")
    write_mesh(mesh, tmp_path / "legacy.vtu")
    reference = vtk_clip_volume(tmp_path / "linear.vtu", origin, normal)
    assert vtk93_clip_volume(tmp_path / "legacy.vtu", origin, normal, table_based=True) == pytest.approx(reference)
    total = mesh.cell_volumes().sum()
    assert 0.2 * total < reference < 0.8 * total
    for key, volume in halves.items():
        assert volume == pytest.approx(reference, rel=1e-9), (key, volume, reference)


@pytest.mark.judge
@pytest.mark.xfail(strict=True, reason="VTK 9.3 to 9.7.2 read a Lagrange cell's cell data out of bounds when "
                   "clipping or slicing it (documented in mesher.export.meshio_formats); if this passes, "
                   "VTK has fixed it: update that docstring")
def test_vtk_clips_lagrange_wedges_with_their_cell_data(tmp_path, niosh_mesh):
    path = tmp_path / "mesh.vtu"
    write_mesh(niosh_mesh, path, fmt="vtu-lagrange")
    origin, normal = centre_plane(niosh_mesh)
    own = niosh_mesh.quality.as_dict()["skewness"]
    for slice_ in (False, True):
        assert np.isin(vtk_cut_cell_data(path, origin, normal, "skewness", slice_=slice_), own).mean() > 0.99


@pytest.mark.judge
@pytest.mark.parametrize("fmt, right, wrong", [
    ("vtu-linear", "9.7", "9.3"),
    ("vtu", "9.3", "9.7"),
])
def test_linear_variants_are_right_in_the_vtk_they_are_for(tmp_path, niosh_mesh, fmt, right, wrong):
    """Positive in their VTK, mirrored in the other, tagged, and (the documented way to clip
    or slice coloured by quality) every clipped or sliced piece keeps its cell's value."""
    mesh = niosh_mesh
    path = tmp_path / f"{fmt}.vtu"
    assert write_mesh(mesh, path, fmt=fmt).name == fmt
    assert (vtk_cell_types(path) == 13).all()
    judges = {"9.7": (vtk_read_volumes, vtk_field_data, vtk_cut_cell_data),
              "9.3": (vtk93_cell_sizes, vtk93_field_data, vtk93_cut_cell_data)}
    cell_sizes, field_data, cut = judges[right]
    np.testing.assert_allclose(cell_sizes(path), mesh.cell_volumes(), rtol=1e-9)
    np.testing.assert_allclose(judges[wrong][0](path), -mesh.cell_volumes(), rtol=1e-9)
    np.testing.assert_array_equal(field_data(path)[WEDGE_CONVENTION_FIELD], CONVENTIONS[fmt])
    assert f"VTK {'>=' if right == '9.7' else '<='} 9." in FORMATS[fmt].description
    origin, normal = centre_plane(mesh)
    own = mesh.quality.as_dict()["skewness"]
    for slice_ in (False, True):
        values = cut(path, origin, normal, "skewness", slice_=slice_)
        assert len(values) > 100
        assert np.isin(values, own).all(), (right, "slice" if slice_ else "clip")


@pytest.mark.judge
@pytest.mark.parametrize("fmt", sorted(CONVENTIONS))
def test_every_vtu_names_its_wedge_convention(tmp_path, fmt):
    path = tmp_path / "mesh.vtu"
    write_mesh(two_zone_mesh(), path, fmt=fmt)
    for version, fields in (("9.7", vtk_field_data(path)), ("9.3", vtk93_field_data(path))):
        np.testing.assert_array_equal(fields[WEDGE_CONVENTION_FIELD], CONVENTIONS[fmt], err_msg=version)
    np.testing.assert_array_equal(read_quietly(path).field_data[WEDGE_CONVENTION_FIELD], CONVENTIONS[fmt])
    head = path.read_bytes()[:400].decode("utf-8", "replace")
    assert ("VTK_LAGRANGE_WEDGE (73)" if fmt == "vtu-lagrange" else "VTK_WEDGE (13)") in head


# --------------------------------------------------------------------------- meshio and pentamesh's reader

@pytest.mark.parametrize("fmt, block", [("vtu", "wedge"), ("vtu-lagrange", "VTK_LAGRANGE_WEDGE")])
def test_vtu_through_meshio_is_positive_with_its_cell_data(tmp_path, mesh, fmt, block):
    path = tmp_path / "mesh.vtu"
    write_mesh(mesh, path, fmt=fmt)
    back = read_quietly(path)
    assert [b.type for b in back.cells] == [block]
    wedges = back.cells[0].data
    volumes = wedge_volumes(back.points, wedges)  # Gmsh order: det[x1 - x0, x2 - x0, x3 - x0] > 0
    assert (volumes > 0).all(), f"meshio reads {int((volumes <= 0).sum())} of {len(volumes)} wedges inside out"
    np.testing.assert_array_equal(wedges, mesh.wedges)
    data = {name: values[0] for name, values in back.cell_data.items()}
    np.testing.assert_array_equal(data["zone"], mesh.cell_zone)
    np.testing.assert_array_equal(data["layer"], mesh.cell_layer)
    np.testing.assert_array_equal(data["column"], mesh.cell_column)
    for name, values in mesh.quality.as_dict().items():
        np.testing.assert_array_equal(data[name], values, err_msg=name)


@pytest.mark.parametrize("fmt", ["vtu", "vtu-lagrange"])
def test_quality_command_and_reader_take_the_vtu_as_it_is(tmp_path, capsys, mesh, fmt):
    path = tmp_path / "mesh.vtu"
    write_mesh(mesh, path, fmt=fmt)
    back, reordered = read_volume_mesh(path)
    assert not reordered, "the reader had to guess the wedge order"
    np.testing.assert_array_equal(back.wedges, mesh.wedges)
    np.testing.assert_array_equal(back.cell_layer, mesh.cell_layer)
    np.testing.assert_array_equal(back.cell_column, mesh.cell_column)
    np.testing.assert_array_equal(back.cell_zone, mesh.cell_zone)
    capsys.readouterr()
    assert main(["quality", str(path)]) == 0
    out = capsys.readouterr().out
    assert "inside out" not in out and "reordered" not in out
    assert f"{mesh.n_cells:,}" in out or str(mesh.n_cells) in out


def test_reader_refuses_higher_order_lagrange_wedges(tmp_path, capsys):
    """A 21-node Lagrange wedge is not a 6-node wedge: refused, not misread."""
    points = np.random.default_rng(0).random((21, 3))
    path = tmp_path / "quadratic.vtu"
    meshio.write(path, meshio.Mesh(points, [("VTK_LAGRANGE_WEDGE", np.arange(21)[None, :])]))
    assert main(["convert", str(path), str(tmp_path / "out.inp")]) == 2
    err = capsys.readouterr().err
    assert "quadratic.vtu" in err and "VTK_LAGRANGE_WEDGE" in err and "expected 6-node wedges" in err


def test_meshio_cannot_write_the_lagrange_wedge_name(tmp_path):
    """What the module docstring tells meshio users: rename the block before writing Abaqus."""
    path = tmp_path / "mesh.vtu"
    write_mesh(two_zone_mesh(), path, fmt="vtu-lagrange")
    back = read_quietly(path)
    assert back.cells[0].type == "VTK_LAGRANGE_WEDGE"
    with pytest.raises(KeyError, match="VTK_LAGRANGE_WEDGE"):
        meshio.write(tmp_path / "mesh.inp", back, file_format="abaqus")


# --------------------------------------------------------------------------- CalculiX

@pytest.mark.judge
def test_meshio_route_to_calculix_has_no_inverted_wedge(tmp_path, niosh_mesh):
    """meshio user: read the default VTU, write Abaqus, run ccx."""
    mesh = niosh_mesh
    write_mesh(mesh, tmp_path / "mesh.vtu")
    back = read_quietly(tmp_path / "mesh.vtu")
    assert [b.type for b in back.cells] == ["wedge"]
    back.cell_data = {}
    back.cell_sets = {"EALL": [np.arange(sum(len(b.data) for b in back.cells))]}
    back.point_sets = {"NALL": np.arange(len(back.points)), "A": mesh.node_set("surface1")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # CalculiX reads at most 20 characters a number; meshio's default ".16e" gives 23.
        meshio.write(tmp_path / "mesh.inp", back, file_format="abaqus", float_fmt=".12e")
    top = int(mesh.node_set("surface2")[0]) + 1
    result = run_calculix(tmp_path / "mesh.inp", tmp_path / "ccx", static_step(fixed_nset="A", cload=(top, 3, 0.01)))
    assert "nonpositive jacobian" not in result.text.lower(), result.text[-2000:]
    assert result.ok, result.text[-3000:]
    assert np.abs(result.displacements).max() > 0


@pytest.mark.judge
def test_pentamesh_convert_of_the_default_vtu_runs_in_calculix(tmp_path, capsys, niosh_mesh):
    write_mesh(niosh_mesh, tmp_path / "mesh.vtu")
    capsys.readouterr()
    assert main(["convert", str(tmp_path / "mesh.vtu"), str(tmp_path / "mesh.inp")]) == 0
    assert "reordered" not in capsys.readouterr().out
    # A VTU has no face sets, so the held nodes (surface 1) are named here.
    held = niosh_mesh.node_set("surface1") + 1
    deck = tmp_path / "held.inp"
    deck.write_text((tmp_path / "mesh.inp").read_text().rstrip("\n") + "\n*NSET, NSET=HELD\n"
                    + "\n".join(",".join(map(str, row)) for row in np.array_split(held, -(-len(held) // 8))) + "\n")
    top = int(niosh_mesh.node_set("surface2")[0]) + 1
    result = run_calculix(deck, tmp_path / "ccx", static_step(fixed_nset="HELD", cload=(top, 3, 0.01)))
    assert "nonpositive jacobian" not in result.text.lower(), result.text[-2000:]
    assert result.ok, result.text[-3000:]
    assert np.abs(result.displacements).max() > 0
