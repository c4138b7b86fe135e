"""Fluent .msh writer: judged by OpenFOAM's fluent3DMeshToFoam + checkMesh, and by
reading the file back here (counts, hex ids, zone types, face orientation)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from judges import checkmesh
from synthetic import block_wedge_mesh, height_field_surface

from mesher.errors import ExportError
from mesher.export import write_mesh
from mesher.topology import face_topology


def two_zone_mesh(nx=3, ny=2, nz=4) -> "VolumeMesh":  # noqa: F821
    """block_wedge_mesh split at mid height into zones "inner" / "outer" with an "interface" set."""
    mesh = block_wedge_mesh(nx, ny, nz, size=(3.0, 2.0, 2.0))
    half = nz // 2
    zone = (mesh.cell_layer >= half).astype(np.int32)
    below = np.flatnonzero(mesh.cell_layer == half - 1)
    sets = dict(mesh.face_sets)
    sets["interface"] = np.column_stack([below, np.ones(len(below), np.int64)])
    kinds = dict(mesh.face_set_kinds, interface="interface")
    return dataclasses.replace(mesh, cell_zone=zone, zone_names=("inner", "outer"), face_sets=sets,
                               face_set_kinds=kinds)


def shuffled(mesh, seed=0):
    """The same mesh with its cells in random order (zones interleaved, owners unsorted)."""
    perm = np.random.default_rng(seed).permutation(mesh.n_cells)
    new_of_old = np.empty_like(perm)
    new_of_old[perm] = np.arange(len(perm))
    sets = {name: np.column_stack([new_of_old[rows[:, 0]], rows[:, 1]]) for name, rows in mesh.face_sets.items()}
    return dataclasses.replace(
        mesh, wedges=mesh.wedges[perm], cell_zone=mesh.cell_zone[perm], cell_layer=mesh.cell_layer[perm],
        cell_column=mesh.cell_column[perm], face_sets=sets,
    )


def parse_fluent(path):
    """A small independent reader: nodes, faces (nodes, c0, c1, zone), cell sections, zone table."""
    text = path.read_text()
    nodes = re.search(r"\(10 \(1 1 ([0-9a-f]+) 1 3\)\(\n(.*?)\)\)", text, re.S)
    n_nodes = int(nodes.group(1), 16)
    points = np.array(nodes.group(2).split(), dtype=float).reshape(-1, 3)
    assert len(points) == n_nodes
    faces = []
    for zone, first, last, bc, body in re.findall(
            r"\(13 \(([0-9a-f]+) ([0-9a-f]+) ([0-9a-f]+) ([0-9a-f]+) 0\)\(\n(.*?)\)\)", text, re.S):
        lines = body.strip().splitlines()
        assert len(lines) == int(last, 16) - int(first, 16) + 1
        for line in lines:
            values = [int(v, 16) for v in line.split()]
            assert values[0] == len(values) - 3
            faces.append((values[1:-2], values[-2], values[-1], int(zone, 16), int(bc, 16)))
    cells = [tuple(int(v, 16) for v in m) for m in re.findall(r"\(12 \(([0-9a-f]+) ([0-9a-f]+) ([0-9a-f]+) 1 6\)\)", text)]
    zones = {int(i): (t, n) for i, t, n in re.findall(r"\(45 \((\d+) (\S+) (\S+)\)\(\)\)", text)}
    header = re.search(r"\(13 \(0 1 ([0-9a-f]+) 0\)\)", text)
    return points, faces, cells, zones, int(header.group(1), 16)


def test_single_zone_passes_checkmesh_with_named_patches(tmp_path):
    mesh = block_wedge_mesh(3, 2, 4, size=(3.0, 2.0, 2.0))
    out = tmp_path / "mesh.msh"
    assert write_mesh(mesh, out, fmt="fluent").name == "fluent"
    result = checkmesh(out, "fluent3DMeshToFoam", tmp_path / "case")
    assert result.ok, result.text
    assert result.patches == {"surface1": 12, "surface2": 12, "lateral": 40}
    assert result.cell_zones == ["volume"]
    assert result.n_cells == mesh.n_cells


def test_two_zones_with_interface_shuffled_cells(tmp_path):
    mesh = shuffled(two_zone_mesh())
    out = tmp_path / "two.msh"
    write_mesh(mesh, out, fmt="fluent")
    result = checkmesh(out, "fluent3DMeshToFoam", tmp_path / "case")
    assert result.ok, result.text
    assert result.patches == {"surface1": 12, "surface2": 12, "lateral": 40}
    assert result.cell_zones == ["inner", "outer"]
    face_zones = (tmp_path / "case" / "constant" / "polyMesh" / "faceZones").read_text()
    assert re.search(r"^interface\s*$", face_zones, re.M), face_zones
    # The interface is a face zone of 12 faces, not a patch.
    block = face_zones[face_zones.index("interface"):]
    assert re.search(r"faceLabels\s+List<label>\s+12", block), block[:300]


def test_curved_pipeline_mesh_passes_checkmesh(tmp_path):
    from mesher.levels import UniformCount
    from mesher.pipeline import MeshSettings, mesh_two_surfaces

    s1 = height_field_surface(lambda x, y: 2 * np.sin(x / 20), size=60, n=20)
    s2 = height_field_surface(lambda x, y: 15 + 3 * np.cos(y / 15), size=50, n=20)
    mesh = mesh_two_surfaces(s1, s2, MeshSettings(grid_mm=3.0, layers=UniformCount(4))).mesh
    out = tmp_path / "pipe.msh"
    write_mesh(mesh, out, fmt="fluent")
    result = checkmesh(out, "fluent3DMeshToFoam", tmp_path / "case")
    assert result.ok, result.text
    expected = {name: len(rows) for name, rows in mesh.face_sets.items()}
    assert result.patches == expected
    assert result.n_cells == mesh.n_cells


def test_file_contents_read_back(tmp_path):
    mesh = shuffled(two_zone_mesh(), seed=3)
    out = tmp_path / "two.msh"
    write_mesh(mesh, out, fmt="fluent")
    points, faces, cells, zones, n_faces_header = parse_fluent(out)
    topo = face_topology(mesh.wedges)
    np.testing.assert_allclose(points, mesh.points, atol=1e-9)
    assert len(faces) == n_faces_header == topo.n_faces
    assert cells == [(2, 1, 24), (3, 25, 48)]
    by_name = {name: (zone_id, kind) for zone_id, (kind, name) in zones.items()}
    assert by_name["inner"][1] == by_name["outer"][1] == "fluid"
    assert by_name["surface1"][1] == by_name["surface2"][1] == "wall"
    assert by_name["lateral"][1] == "pressure-outlet"
    assert by_name["interface"][1] == "interior"
    assert by_name["interior-inner"][1] == by_name["interior-outer"][1] == "interior"
    bc_of_type = {"interior": 2, "wall": 3, "pressure-outlet": 5}
    counts = {}
    for _, _, _, zone, bc in faces:
        kind, name = zones[zone]
        assert bc == bc_of_type[kind]
        counts[name] = counts.get(name, 0) + 1
    assert counts["interface"] == 12 and counts["lateral"] == 40 and counts["surface1"] == 12

    # Orientation, from geometry alone: the right-hand normal of the node list
    # points from cell c1 toward cell c0; boundary faces (c1 = 0) point into c0.
    order = np.argsort(mesh.cell_zone, kind="stable")  # the writer numbers cells zone by zone
    centroids = mesh.points[mesh.wedges[order]].mean(axis=1)
    for nodes, c0, c1, _, _ in faces:
        p = points[np.asarray(nodes) - 1]
        normal = np.cross(p[1] - p[0], p[2] - p[0]) if len(p) == 3 else np.cross(p[2] - p[0], p[3] - p[1])
        centre = p.mean(axis=0)
        assert c0 > 0
        assert normal @ (centroids[c0 - 1] - centre) > 0
        if c1:
            assert normal @ (centroids[c1 - 1] - centre) < 0


def test_set_mixing_boundary_and_interior_faces_is_refused(tmp_path):
    mesh = two_zone_mesh()
    sets = dict(mesh.face_sets)
    sets["surface2"] = np.concatenate([sets["surface2"], sets["interface"]])
    del sets["interface"]
    bad = dataclasses.replace(mesh, face_sets=sets)
    with pytest.raises(ExportError, match="mixes"):
        write_mesh(bad, tmp_path / "bad.msh", fmt="fluent")
    assert list(tmp_path.iterdir()) == []


def test_faces_in_two_sets_are_refused(tmp_path):
    mesh = block_wedge_mesh(2, 2, 2)
    sets = dict(mesh.face_sets, again=mesh.face_sets["surface1"][:2])
    with pytest.raises(ExportError, match="share 2 faces"):
        write_mesh(dataclasses.replace(mesh, face_sets=sets), tmp_path / "bad.msh", fmt="fluent")


def test_hex_and_decimal_formatters_round_trip():
    from mesher.export.ascii_tables import decimal_lines, hex_lines

    rng = np.random.default_rng(7)
    ids = rng.integers(0, 2**24, size=(1000, 5))
    lines = bytes(hex_lines(ids, 6, prefix=b"4 ")).decode().splitlines()
    back = np.array([[int(v, 16) for v in line.split()] for line in lines])
    assert (back[:, 0] == 4).all() and np.array_equal(back[:, 1:], ids)
    values = np.concatenate([rng.uniform(-1000, 1000, (500, 3)), [[-0.0, -1e-12, 999.9999999996]]])
    text = bytes(decimal_lines(values)).decode()
    np.testing.assert_allclose(np.array(text.split(), float).reshape(-1, 3), values, atol=5e-10, rtol=0)


@pytest.mark.parametrize("magnitude", [0.5, 9.5, 99.0, 5000.0, 3e7])
def test_decimal_formatter_aligns_every_width(magnitude):
    """Any number of integer digits: columns line up, signs and rounding are exact."""
    from mesher.export.ascii_tables import decimal_lines

    rng = np.random.default_rng(3)
    values = rng.uniform(-magnitude, magnitude, (400, 3))
    values[0] = [-magnitude, magnitude, -1e-10]
    lines = bytes(decimal_lines(values)).decode().splitlines()
    assert len({len(line) for line in lines}) == 1
    np.testing.assert_array_equal(np.array([line.split() for line in lines], float), np.round(values, 9))


@pytest.mark.parametrize("width", [2, 4, 6, 8, 10])
def test_hex_formatter_writes_what_python_formats(width):
    """Byte for byte against Python's own formatting, every width (two-digit and four-digit words)."""
    from mesher.export.ascii_tables import hex_lines

    rng = np.random.default_rng(width)
    top = 16 ** width
    ids = rng.integers(0, top, size=(300, 5))
    ids[0], ids[1] = 0, top - 1
    for prefix in (b"", b"4 "):
        expected = "".join(prefix.decode() + " ".join(f"{v:0{width}x}" for v in row) + "\n" for row in ids)
        assert bytes(hex_lines(ids, width, prefix=prefix)).decode() == expected


@pytest.mark.parametrize("magnitude", [0.5, 99.0, 999.0, 5000.0, 123456.0, 3e7, 9.9e8])
def test_decimal_formatter_writes_what_python_formats(magnitude):
    """Byte for byte against Python's formatting of the same rounded integers: blanks, signs, points.

    Each number is ``rint(|x| 1e9)`` split into whole and fraction, signed
    unless it rounds to zero, right-aligned in the width of the largest; the
    values include minus signs before a three-digit leading group of digits
    (``-123.4`` among numbers of six integer digits), and numbers below 1e-9.
    """
    from mesher.export.ascii_tables import decimal_lines

    rng = np.random.default_rng(int(magnitude))
    values = rng.uniform(-magnitude, magnitude, (300, 3))
    values[:20] *= 10.0 ** -rng.integers(0, 12, size=(20, 3))
    values[20] = [-magnitude, magnitude, -4e-10]
    values[21] = [-0.0, -123.4, -12.3]
    values[22] = [-123456.7, -999.9999999996, 1.5]
    values = values[np.abs(values).max(axis=1) <= magnitude]
    scaled = np.rint(np.abs(values) * 1e9).astype(np.int64)
    texts = [[("-" if x < 0 and q > 0 else "") + f"{q // 10 ** 9}.{q % 10 ** 9:09d}" for x, q in zip(row, qs)]
             for row, qs in zip(values, scaled)]
    int_digits = max(len(t.lstrip("-").split(".")[0]) for row in texts for t in row)
    field = 1 + 3 * -(-int_digits // 3) + 1 + 9
    expected = "".join(" ".join(f"{t:>{field}}" for t in row) + "\n" for row in texts)
    assert bytes(decimal_lines(values)).decode() == expected


def test_write_in_order_lets_pieces_start_work_early():
    """A function of ``submit`` gets the pool: work it starts first is waited for in order."""
    import io

    from mesher.export.ascii_tables import write_in_order

    def pieces(submit):
        later = submit(lambda: b"found early")
        yield b"a"
        yield from (lambda i=i: b"%d" % i for i in range(5))
        yield later.result()

    out = io.BytesIO()
    write_in_order(out, pieces, ahead=1)
    assert out.getvalue() == b"a01234found early"


def test_write_in_order_keeps_the_order_and_raises():
    import io

    from mesher.export.ascii_tables import write_in_order

    out = io.BytesIO()
    write_in_order(out, [b"a", lambda: b"b", b"c"] + [lambda i=i: b"%d" % i for i in range(20)], ahead=2)
    assert out.getvalue() == b"abc" + b"".join(b"%d" % i for i in range(20))

    def fail():
        raise ExportError("chunk failed")

    with pytest.raises(ExportError, match="chunk failed"):
        write_in_order(io.BytesIO(), [b"a", fail, b"c"])


def test_interface_given_from_the_upper_side_of_a_known_topology(tmp_path):
    """A face set taken from the neighbour's side is found in a builder's (unsorted) topology."""
    from mesher.fluent_reader import read_fluent
    from mesher.pipeline import MeshSettings, mesh_two_surfaces
    from synthetic import plane_surface

    mesh = mesh_two_surfaces(plane_surface(0.0), plane_surface(4.0), MeshSettings(grid_mm=10.0)).mesh
    assert mesh.known_topology is not None
    upper = np.flatnonzero(mesh.cell_layer == 2)
    sets = dict(mesh.face_sets, interface=np.column_stack([upper, np.zeros(len(upper), np.int64)]))
    split = dataclasses.replace(mesh, cell_zone=(mesh.cell_layer >= 2).astype(np.int32), zone_names=("lower", "upper"),
                                face_sets=sets, face_set_kinds=dict(mesh.face_set_kinds, interface="interface"))
    write_mesh(split, tmp_path / "split.msh", fmt="fluent")
    back = read_fluent(tmp_path / "split.msh")
    assert len(back.face_sets["interface"]) == len(upper)
