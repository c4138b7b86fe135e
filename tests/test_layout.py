"""The column layout: fast vertical paths, and general fallbacks for a direction field (issue 13, item 2)."""

import numpy as np
import pytest

from mesher.export import check_exportable
from mesher.layout import ColumnLayout
from mesher.topology import face_topology
from mesher.volume import VolumeMesh, wedge_volumes
from test_column_checks import _columns


def _layout(seed=1, n_layers=6, direction=None):
    xy, tri, levels = _columns(seed, n_layers=n_layers)
    return ColumnLayout(np.arange(len(xy)), xy, tri, levels, direction)


def _tilted(layout, strength=0.15, seed=4):
    """A smooth direction field leaning up to ``strength`` (|d_xy| / d_z) away from +z."""
    x, y = layout.xy[:, 0], layout.xy[:, 1]
    lean = strength * np.column_stack([np.sin(x / 9.0), np.cos(y / 7.0)])
    return np.column_stack([lean, np.ones(len(x))])


def test_explicit_vertical_direction_takes_the_general_path_to_the_same_results():
    fast = _layout()
    general = ColumnLayout(fast.nodes, fast.xy, fast.triangles, fast.levels, np.tile([0.0, 0.0, 1.0], (len(fast.xy), 1)))
    assert fast.vertical and not general.vertical
    np.testing.assert_allclose(general.points(), fast.points(), atol=1e-12)
    np.testing.assert_allclose(general.wedge_volumes(), fast.wedge_volumes(), rtol=1e-12)
    a, b = fast.foam_worst(), general.foam_worst()
    np.testing.assert_allclose(b.skewness, a.skewness, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b.non_orthogonality_deg, a.non_orthogonality_deg, rtol=1e-9, atol=1e-9)
    cells = np.array([0, 7, 40, 123])
    for got, want in zip(general.cells(cells), fast.cells(cells)):
        np.testing.assert_allclose(got, want, atol=1e-12)
    # The regular-cell screen holds for vertical sides only: a tilted layout judges every cell.
    assert fast.regular().any() and not general.regular().any()


@pytest.mark.parametrize("seed,n_layers", [(1, 6), (3, 2)])
def test_tilted_columns_give_a_valid_mesh_judged_by_the_general_checks(seed, n_layers):
    vertical = _layout(seed, n_layers)
    layout = ColumnLayout(vertical.nodes, vertical.xy, vertical.triangles, vertical.levels, _tilted(vertical))
    extruded = layout.extrude()
    points = extruded.points
    # Nodes lie on their columns: base point plus level times the unit direction.
    d = layout.direction
    column = np.repeat(np.arange(len(d)), n_layers + 1)
    base = np.column_stack([layout.xy, np.zeros(len(d))])[column]
    np.testing.assert_allclose(points, base + layout.levels.ravel()[:, None] * d[column], atol=1e-12)
    assert not np.allclose(points[:, :2], base[:, :2])  # really tilted
    volumes = layout.wedge_volumes()
    np.testing.assert_allclose(volumes, wedge_volumes(points, extruded.wedges), rtol=1e-12)
    assert volumes.min() > 0
    # The structured topology is the general one.
    general = face_topology(extruded.wedges)
    structured = layout.face_topology(extruded.wedges)
    assert structured.n_faces == general.n_faces and structured.n_boundary == general.n_boundary
    # OpenFOAM's figures per base triangle equal the face checks on the tilted wedges.
    from mesher.foam_checks import foam_face_checks

    faces = foam_face_checks(points, extruded.wedges, structured)
    skew = np.zeros(len(layout.triangles))
    for side in (faces.owner, faces.neighbour):
        inside = side >= 0
        np.maximum.at(skew, extruded.cell_column[side[inside]], faces.skewness[inside])
    np.testing.assert_allclose(layout.foam_worst().skewness, skew, rtol=1e-9, atol=1e-12)
    mesh = VolumeMesh(points, extruded.wedges, np.zeros(len(volumes), np.int32), extruded.cell_layer,
                      extruded.cell_column)
    check_exportable(mesh)


def test_direction_field_is_validated():
    layout = _layout()
    with pytest.raises(ValueError, match="d_z > 0"):
        ColumnLayout(layout.nodes, layout.xy, layout.triangles, layout.levels, np.tile([1.0, 0.0, 0.0], (len(layout.xy), 1)))
    with pytest.raises(ValueError, match="expected"):
        ColumnLayout(layout.nodes, layout.xy[:-1], layout.triangles, layout.levels)


def test_volume_mesh_keeps_what_its_builder_knew_only_for_the_same_wedges():
    """The structured topology and exact volumes ride along a copy with other face sets,
    and are dropped by a copy with other wedges (so an inverted wedge is never hidden)."""
    import dataclasses

    from mesher.errors import ExportError
    from mesher.pipeline import MeshSettings, mesh_two_surfaces
    from synthetic import inverted, plane_surface

    mesh = mesh_two_surfaces(plane_surface(0.0), plane_surface(5.0), MeshSettings(grid_mm=10.0)).mesh
    assert mesh.known_topology is not None and mesh.known_volumes is not None
    fewer_sets = dataclasses.replace(mesh, face_sets={})
    assert fewer_sets.topology is mesh.topology and fewer_sets.cell_volumes() is mesh.cell_volumes()
    bad = inverted(mesh)
    assert bad.known_topology is None and bad.known_volumes is None
    with pytest.raises(ExportError, match="non-positive volume"):
        check_exportable(bad)
    with pytest.raises(ValueError, match="expected"):
        VolumeMesh(mesh.points, mesh.wedges[:-1], mesh.cell_zone[:-1], mesh.cell_layer[:-1], mesh.cell_column[:-1],
                   known_topology=mesh.topology)
