"""Nastran input deck (issue 12, item 6), judged by pyNastran's BDF reader.

pyNastran must take the file as it is: executive and case control, one PSOLID
per zone naming it, the placeholder MAT1, CPENTA with their zone's PID, the
face sets as named SET1 node sets, coordinates as :func:`nastran_points`.
"""

from __future__ import annotations

import functools
import re

import numpy as np
import pytest
from judges import JudgeUnavailable
from synthetic import block_wedge_mesh
from test_export_fluent import two_zone_mesh

from mesher.errors import ExportError
from mesher.export import write_mesh
from mesher.export import nastran
from mesher.export.nastran import nastran_points
from mesher.volume import wedge_volumes

#: Far from the origin with long negative coordinates (a 16-character field's trap).
FAR = dict(origin=(-123.456789012345, -0.000123456789, -98765.4321))

#: CPENTA whose pyNastran Volume() is computed (it costs ~0.4 ms each).
VOLUME_SAMPLE = 400


@functools.lru_cache(maxsize=1)
def small_cfd_mesh():
    """The three-zone CFD stack on the shared NIOSH head and mask, coarse (25,346 wedges)."""
    from conftest import shared_data_path

    from mesher.settings import CfdSettings
    from mesher.stack import mesh_cfd
    from mesher.surface_io import read_surface

    data = shared_data_path()
    head = read_surface(data / "headforms" / "niosh_medium_20k.stl")
    mask = read_surface(data / "respirators" / "invert_m_on_niosh_medium.stl")
    return mesh_cfd(head, mask, CfdSettings(grid_mm=16.0, refine_mm=8.0)).mesh


def read_bdf(path, **kwargs):
    """pyNastran's BDF reader on ``path`` (a judge: fails, never skips, without pyNastran)."""
    try:
        from pyNastran.bdf.bdf import read_bdf as pynastran_read_bdf
    except ImportError as exc:
        raise JudgeUnavailable(f"pyNastran is not installed ({exc}); pip install pyNastran") from None
    return pynastran_read_bdf(str(path), debug=None, **kwargs)


def two_zone_mesh_far():
    """two_zone_mesh moved far from the origin with long negative coordinates."""
    import dataclasses

    mesh = two_zone_mesh()
    return dataclasses.replace(mesh, points=np.asarray(mesh.points) * 1.1111111111111 + np.asarray(FAR["origin"]))


#: The meshes every deck test runs on: synthetic (two zones) and real (three zones).
MESHES = {"two_zone_far": two_zone_mesh_far, "cfd_three_zones": small_cfd_mesh}


@pytest.fixture(scope="module", params=sorted(MESHES))
def deck(request, tmp_path_factory):
    """(mesh, pyNastran model) of each mesh of :data:`MESHES`, written and read once."""
    mesh = MESHES[request.param]()
    out = tmp_path_factory.mktemp(request.param) / "mesh.nas"
    write_mesh(mesh, out)
    return mesh, read_bdf(out)


@pytest.mark.judge
def test_pynastran_reads_the_deck_as_is(deck):
    mesh, model = deck

    assert model.sol == 101
    assert len(model.nodes) == mesh.n_points and len(model.elements) == mesh.n_cells
    assert {e.type for e in model.elements.values()} == {"CPENTA"}
    points = np.array([model.nodes[i + 1].xyz for i in range(mesh.n_points)])
    np.testing.assert_array_equal(points, nastran_points(mesh.points))
    np.testing.assert_allclose(points, mesh.points, rtol=5e-10, atol=1e-99)

    elements = [model.elements[i + 1] for i in range(mesh.n_cells)]
    wedges = np.array([e.node_ids for e in elements]) - 1
    np.testing.assert_array_equal(wedges, mesh.wedges)
    np.testing.assert_array_equal([e.pid for e in elements], np.asarray(mesh.cell_zone) + 1)

    # One PSOLID per zone, PID = zone + 1, its comment naming the zone; one placeholder MAT1.
    assert sorted(model.properties) == list(range(1, len(mesh.zone_names) + 1))
    for zone, name in enumerate(mesh.zone_names):
        prop = model.properties[zone + 1]
        assert prop.type == "PSOLID" and prop.mid == 1
        assert f'"{name}"' in prop.comment
    assert list(model.materials) == [1] and model.materials[1].type == "MAT1"
    assert "placeholder material" in model.materials[1].comment

    # Positive wedges: signed volumes (Gmsh / Nastran order) of the nodes pyNastran read,
    # and pyNastran's own (unsigned) CPENTA volume on a sample.
    assert (wedge_volumes(points, wedges) > 0).all()
    sample = np.unique(np.linspace(0, mesh.n_cells - 1, VOLUME_SAMPLE).astype(int))
    volumes = np.array([elements[i].Volume() for i in sample])
    assert (volumes > 0).all()
    # pyNastran's formula (mean face area times the centroid distance) is exact
    # for vertical wedges with parallel flat ends, and never below the volume here.
    assert (volumes >= wedge_volumes(points, wedges[sample]) * (1 - 1e-9)).all()


@pytest.mark.judge
def test_pynastran_volume_is_exact_for_flat_layers(tmp_path):
    mesh = two_zone_mesh()
    write_mesh(mesh, tmp_path / "m.bdf")
    model = read_bdf(tmp_path / "m.bdf")
    volumes = np.array([model.elements[i + 1].Volume() for i in range(mesh.n_cells)])
    np.testing.assert_allclose(volumes, mesh.cell_volumes(), rtol=1e-9)


@pytest.mark.judge
def test_face_sets_are_named_set1_node_sets(deck):
    mesh, model = deck
    found = {}
    for sid, card in model.sets.items():
        name = re.search(r'face set "([^"]+)"', card.comment).group(1)
        found[name] = (sid, np.array(card.ids))
    assert sorted(found) == sorted(mesh.face_sets)
    for index, name in enumerate(mesh.face_sets):
        sid, ids = found[name]
        assert sid == index + 1
        np.testing.assert_array_equal(np.sort(ids), mesh.node_set(name) + 1)


@pytest.mark.judge
def test_bulk_section_works_as_an_include_file(tmp_path):
    """The module docstring's recipe: the lines between BEGIN BULK and ENDDATA, INCLUDEd by a master deck."""
    mesh = two_zone_mesh()
    write_mesh(mesh, tmp_path / "mesh.nas")
    lines = (tmp_path / "mesh.nas").read_text().splitlines(keepends=True)
    begin = next(i for i, line in enumerate(lines) if line.startswith("BEGIN BULK"))
    end = next(i for i, line in enumerate(lines) if line.startswith("ENDDATA"))
    (tmp_path / "mesh_bulk.bdf").write_text("".join(lines[begin + 1:end]))
    master = tmp_path / "master.bdf"
    master.write_text("SOL 101\nCEND\nTITLE = master\nBEGIN BULK\nINCLUDE 'mesh_bulk.bdf'\nENDDATA\n")
    model = read_bdf(master)
    assert len(model.nodes) == mesh.n_points and len(model.elements) == mesh.n_cells
    assert sorted(model.properties) == [1, 2] and list(model.materials) == [1]
    assert len(model.sets) == len(mesh.face_sets)
    # ... and as a bulk-data-only ("punch") file.
    punch = read_bdf(tmp_path / "mesh_bulk.bdf", punch=True)
    assert len(punch.elements) == mesh.n_cells


def test_nastran_points_round_to_ten_digits_and_fit_the_field():
    values = np.array([[-98765.43210987654, -1.23456789012345e-5, 1e-120],
                       [9.87654321098e98, 0.0, -0.0]])
    rounded = nastran_points(values)
    np.testing.assert_array_equal(rounded, [[-98765.43211, -1.234567890e-5, 0.0], [9.876543211e98, 0.0, 0.0]])
    with pytest.raises(ExportError, match="does not fit a 16-character GRID. field"):
        nastran_points(np.array([[0.0, 0.0, -1e99]]))


def test_ids_beyond_the_small_field_are_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(nastran, "MAX_SMALL_FIELD_ID", 10)
    with pytest.raises(ExportError, match=r"the mesh has \d+ nodes; CPENTA and SET1 small fields hold ids up to 10"):
        write_mesh(block_wedge_mesh(2, 2, 2), tmp_path / "m.nas")
    assert list(tmp_path.iterdir()) == []
