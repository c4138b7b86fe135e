"""Fluent .msh reader: pentamesh's own Fluent files read back as the same mesh (nodes,
volumes, zones, face sets), OpenFOAM's foamMeshToFluent files too, and ``pentamesh
quality`` / ``convert`` take them (judged by OpenFOAM's checkMesh through Gmsh 2.2)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from judges import checkmesh
from synthetic import block_wedge_mesh, height_field_surface
from test_export_fluent import shuffled, two_zone_mesh

from mesher.cli import main
from mesher.commands.convert import read_volume_mesh
from mesher.errors import InputFileError
from mesher.export import write_mesh
from mesher.quality import METRICS

#: The writer's precision: nine decimals (mm).
COORDINATE_ATOL_MM = 5e-10


def face_keys(mesh, name):
    """Sorted node tuples of a face set, as a set."""
    return {tuple(sorted(row)) for part in mesh.face_nodes(name) for row in part.tolist()}


def assert_same_mesh(back, mesh):
    """``back`` (read from Fluent) is ``mesh``: the writer numbers cells zone by zone."""
    order = np.argsort(mesh.cell_zone, kind="stable")
    np.testing.assert_allclose(back.points, mesh.points, atol=COORDINATE_ATOL_MM, rtol=0)
    assert back.n_cells == mesh.n_cells
    np.testing.assert_array_equal(np.sort(back.wedges, axis=1), np.sort(mesh.wedges[order], axis=1))
    volumes = back.cell_volumes()
    assert volumes.min() > 0
    np.testing.assert_allclose(volumes, mesh.cell_volumes()[order], rtol=1e-7, atol=1e-9)
    assert back.zone_names == mesh.zone_names
    np.testing.assert_array_equal(back.cell_zone, mesh.cell_zone[order])
    assert set(back.face_sets) == set(mesh.face_sets)
    for name in mesh.face_sets:
        assert len(back.face_sets[name]) == len(mesh.face_sets[name]), name
        assert face_keys(back, name) == face_keys(mesh, name), name
        assert back.face_set_kinds[name] == mesh.face_set_kinds.get(name, "wall"), name


def write_fluent(mesh, path):
    write_mesh(mesh, path, fmt="fluent")
    return path


# --------------------------------------------------------------------------- round trips


def test_block_mesh_reads_back(tmp_path):
    mesh = block_wedge_mesh(3, 2, 4, size=(3.0, 2.0, 2.0))
    back, reordered = read_volume_mesh(write_fluent(mesh, tmp_path / "block.msh"))
    assert not reordered
    assert_same_mesh(back, mesh)
    assert back.cell_volumes().sum() == pytest.approx(12.0, rel=1e-12)


def test_two_zones_with_interface_shuffled_cells_read_back(tmp_path):
    mesh = shuffled(two_zone_mesh(), seed=5)
    back, _ = read_volume_mesh(write_fluent(mesh, tmp_path / "two.msh"))
    assert_same_mesh(back, mesh)
    assert back.face_set_kinds["interface"] == "interface"
    # Interfaces come back from the lower zone's side, as pentamesh gives them.
    assert (back.cell_zone[back.face_sets["interface"][:, 0]] == 0).all()
    for zone in range(2):
        assert back.cell_volumes()[back.cell_zone == zone].sum() == pytest.approx(6.0, rel=1e-12)


def test_seeded_faces_are_the_faces_of_the_wedges(tmp_path):
    """The topology taken from the file equals the one found from the rebuilt wedges."""
    from mesher.topology import face_topology
    from mesher.volume import WEDGE_FACES

    mesh = shuffled(two_zone_mesh(), seed=2)
    back, _ = read_volume_mesh(write_fluent(mesh, tmp_path / "two.msh"))
    seeded, found = back.topology, face_topology(back.wedges)
    assert seeded.n_faces == found.n_faces and seeded.n_boundary == found.n_boundary
    for nodes, owner, local in ((seeded.tri_nodes, seeded.tri_owner, seeded.tri_owner_face),
                                (seeded.quad_nodes, seeded.quad_owner, seeded.quad_owner_face)):
        expected = np.stack([back.wedges[owner[i]][list(WEDGE_FACES[local[i]])] for i in range(len(owner))])
        # Same face, same direction (outward from the owner): equal up to a cyclic shift.
        shifts = [np.roll(expected, s, axis=1) for s in range(nodes.shape[1])]
        assert np.any([(shift == nodes).all(axis=1) for shift in shifts], axis=0).all()


def test_curved_mesh_reads_back(tmp_path):
    from mesher.levels import UniformCount
    from mesher.pipeline import MeshSettings, mesh_two_surfaces

    s1 = height_field_surface(lambda x, y: 2 * np.sin(x / 20), size=60, n=20)
    s2 = height_field_surface(lambda x, y: 15 + 3 * np.cos(y / 15), size=50, n=20)
    mesh = mesh_two_surfaces(s1, s2, MeshSettings(grid_mm=3.0, layers=UniformCount(4))).mesh
    back, _ = read_volume_mesh(write_fluent(mesh, tmp_path / "curved.msh"))
    assert_same_mesh(back, mesh)


@pytest.fixture(scope="module")
def niosh_mesh(shared_data):
    """Problem 1 on the shared NIOSH headform and placed mask (13,000 wedges)."""
    from mesher.levels import UniformCount
    from mesher.pipeline import MeshSettings, mesh_two_surfaces
    from mesher.surface_io import read_surface

    head = read_surface(shared_data / "headforms" / "niosh_medium_20k.stl", "mm")
    mask = read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl", "mm")
    return mesh_two_surfaces(head, mask, MeshSettings(grid_mm=2.0, layers=UniformCount(4))).mesh


def test_real_headform_mesh_reads_back(niosh_mesh, tmp_path):
    back, _ = read_volume_mesh(write_fluent(niosh_mesh, tmp_path / "niosh.msh"))
    assert_same_mesh(back, niosh_mesh)
    assert back.cell_volumes().sum() == pytest.approx(niosh_mesh.cell_volumes().sum(), rel=1e-9)


def test_hand_written_file_in_fluents_own_style(tmp_path):
    """One wedge as another program might write it: no padding, a triangle zone and a
    quad zone (face types 3 and 4), boundary quads given from c1, names in 39
    sections, brackets inside a comment."""
    text = """(0 "Grid (from another tool)")
(2 3)
(10 (0 1 6 0 3))
(10 (1 1 6 1 3)
(
0 0 0
1 0 0
0 1 0
0 0 2
1 0 2
0 1 2
))
(12 (0 1 1 0))
(12 (2 1 1 1 6))
(13 (0 1 5 0))
(13 (3 1 2 3 3)
(
1 2 3 1 0
4 6 5 1 0
))
(13 (4 3 5 24 4)(
1 2 5 4 0 1
2 3 6 5 0 1
3 1 4 6 0 1
))
(39 (2 fluid air 1)())
(39 (3 wall caps 1)())
(39 (4 interface sides 1)())
"""
    # The right-hand normal points into c0: up through the bottom 1 2 3, down through
    # the top 4 6 5; the quads run outward, so the cell is their c1.
    path = tmp_path / "one.msh"
    path.write_text(text)
    mesh, _ = read_volume_mesh(path)
    assert mesh.zone_names == ("air",)
    assert mesh.cell_volumes()[0] == pytest.approx(1.0)
    assert mesh.face_set_kinds == {"caps": "wall", "sides": "patch"}
    assert {name: len(rows) for name, rows in mesh.face_sets.items()} == {"caps": 2, "sides": 3}
    assert sorted(mesh.face_sets["caps"][:, 1].tolist()) == [0, 1]
    assert sorted(mesh.face_sets["sides"][:, 1].tolist()) == [2, 3, 4]
    # Node k + 3 stands above node k.
    np.testing.assert_allclose(mesh.points[mesh.wedges[0, 3:]] - mesh.points[mesh.wedges[0, :3]],
                               [[0, 0, 2]] * 3)


def test_hex_numbers_match_python():
    """Number by number (any spacing) and column by column (padded lines) give Python's int(x, 16)."""
    from mesher.fluent_hex import FIXED_MIN_LINES, hex_lines, hex_tokens

    rng = np.random.default_rng(4)
    values = rng.integers(0, 2 ** 40, size=3000)
    values[:3] = [0, 15, 2 ** 32]
    gaps = rng.choice([" ", "  ", "\n", "\t", " \r\n"], size=len(values))
    text = "\n " + "".join(gap + (f"{v:x}" if i % 3 else f"{v:0>12X}") for i, (gap, v) in
                           enumerate(zip(gaps, values))) + " \n"
    parsed, starts, bad = hex_tokens(np.frombuffer(text.encode(), np.uint8))
    assert len(bad) == 0
    np.testing.assert_array_equal(parsed, values)
    assert [int(text[s:].split()[0], 16) for s in starts[:50]] == values[:50].tolist()
    _, _, bad = hex_tokens(np.frombuffer(b"12 3g 4", np.uint8))
    assert bad.tolist() == [4]

    # Padded lines (read by columns) between free ones (read by numbers), as lines.
    table = rng.integers(0, 2 ** 24, size=(2 * FIXED_MIN_LINES, 5))
    padded = "".join("4 " + " ".join(f"{v:06x}" for v in row) + "\n" for row in table)
    free = "3 a bc\n\n  7 8 9 a\n"
    block = (free + padded + free).encode()
    lines = hex_lines(np.frombuffer(block, np.uint8))
    expected = [[int(v, 16) for v in line.split()] for line in block.decode().splitlines() if line.strip()]
    assert lines.bad == -1
    assert lines.count.tolist() == [len(line) for line in expected]
    np.testing.assert_array_equal(lines.values, np.concatenate(expected))
    np.testing.assert_array_equal(lines.values[lines.first], [line[0] for line in expected])
    assert [block[o:].split()[0] for o in lines.offset[:4].tolist()] == [b"3", b"7", b"4", b"4"]
    assert hex_lines(np.frombuffer(free.encode() + padded.replace("4 ", "4 x", 1).encode(), np.uint8)).bad == \
        len(free) + 2


@pytest.mark.judge
def test_fluent_file_written_by_openfoam_reads_back(tmp_path):
    """An independent writer: pentamesh's Gmsh 2.2 file through gmshToFoam, then OpenFOAM's
    foamMeshToFluent (unpadded hex, 1e-10 floats, one cell zone with a body of types)."""
    import shutil
    import subprocess

    from judges import foam_environment, make_foam_case

    for program in ("gmshToFoam", "foamMeshToFluent"):
        assert shutil.which(program), f"{program} is not installed; run scripts/install.sh"
    mesh = shuffled(two_zone_mesh(), seed=7)
    write_mesh(mesh, tmp_path / "two.msh", fmt="gmsh22")
    case = make_foam_case(tmp_path / "case")
    for args in (["gmshToFoam", str(tmp_path / "two.msh"), "-case", str(case), "-keepOrientation"],
                 ["foamMeshToFluent", "-case", str(case)]):
        done = subprocess.run(args, env=foam_environment(), capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    back, _ = read_volume_mesh(case / "fluentInterface" / "case.msh")
    assert back.n_cells == mesh.n_cells
    np.testing.assert_allclose(np.sort(back.cell_volumes()), np.sort(mesh.cell_volumes()), rtol=1e-9)
    # OpenFOAM writes its patches as pressure-outlet zones and drops the cell zones.
    assert {name: len(rows) for name, rows in back.face_sets.items()} == {"surface1": 12, "surface2": 12,
                                                                           "lateral": 40}
    for name in ("surface1", "surface2", "lateral"):
        assert face_keys(back, name) == face_keys(mesh, name), name


# --------------------------------------------------------------------------- command line


def test_quality_of_a_fluent_file_equals_that_of_the_vtu(tmp_path, capsys):
    mesh = shuffled(two_zone_mesh(4, 3, 4), seed=1)
    write_fluent(mesh, tmp_path / "mesh.msh")
    write_mesh(mesh, tmp_path / "mesh.vtu")
    reports = {}
    for name in ("mesh.msh", "mesh.vtu"):
        target = tmp_path / f"{name}.json"
        assert main(["quality", str(tmp_path / name), "--json", str(target)]) == 0
        reports[name] = json.loads(target.read_text())
    assert "equiangle skewness" in capsys.readouterr().out
    fluent, vtu = reports["mesh.msh"], reports["mesh.vtu"]
    assert fluent["cells"] == vtu["cells"] == mesh.n_cells
    assert fluent["nonpositive_volume"] == 0
    for info in METRICS:
        for key in ("min", "max"):
            assert fluent["metrics"][info.name][key] == pytest.approx(vtu["metrics"][info.name][key],
                                                                      rel=1e-6, abs=1e-9), (info.name, key)


def test_quality_of_the_real_fluent_file(niosh_mesh, tmp_path):
    write_fluent(niosh_mesh, tmp_path / "niosh.msh")
    write_mesh(niosh_mesh, tmp_path / "niosh.vtu")
    maxima = []
    for name in ("niosh.msh", "niosh.vtu"):
        assert main(["quality", str(tmp_path / name), "--json", str(tmp_path / "q.json")]) == 0
        report = json.loads((tmp_path / "q.json").read_text())
        maxima.append({info.name: report["metrics"][info.name]["max"] for info in METRICS})
    for name in maxima[0]:
        assert maxima[0][name] == pytest.approx(maxima[1][name], rel=1e-6), name


@pytest.mark.judge
def test_convert_fluent_to_vtu_and_gmsh22_passes_checkmesh(tmp_path, capsys):
    mesh = shuffled(two_zone_mesh(), seed=4)
    source = write_fluent(mesh, tmp_path / "fluent.msh")
    assert main(["convert", str(source), str(tmp_path / "out.vtu")]) == 0
    assert main(["convert", str(source), str(tmp_path / "out.msh"), "--format", "gmsh22"]) == 0
    out = capsys.readouterr().out
    assert "zones inner, outer" in out and "interface (12)" in out

    vtu, _ = read_volume_mesh(tmp_path / "out.vtu")
    assert vtu.n_cells == mesh.n_cells
    assert vtu.cell_volumes().sum() == pytest.approx(12.0, rel=1e-9)
    gmsh, _ = read_volume_mesh(tmp_path / "out.msh")
    assert gmsh.zone_names == ("inner", "outer")
    for name in mesh.face_sets:
        assert face_keys(gmsh, name) == face_keys(mesh, name), name

    result = checkmesh(tmp_path / "out.msh", "gmshToFoam", tmp_path / "case")
    assert result.ok, result.text[-3000:]
    assert result.n_cells == mesh.n_cells
    assert {"surface1": 12, "surface2": 12, "lateral": 40}.items() <= result.patches.items()


@pytest.mark.judge
def test_convert_fluent_to_fluent_passes_checkmesh(tmp_path):
    """Reading a Fluent file and writing it again gives a file OpenFOAM takes as the first."""
    mesh = shuffled(two_zone_mesh(), seed=6)
    source = write_fluent(mesh, tmp_path / "a.msh")
    assert main(["convert", str(source), str(tmp_path / "b.msh"), "--format", "fluent"]) == 0
    result = checkmesh(tmp_path / "b.msh", "fluent3DMeshToFoam", tmp_path / "case")
    assert result.ok, result.text[-3000:]
    assert result.patches == {"surface1": 12, "surface2": 12, "lateral": 40}
    assert result.cell_zones == ["inner", "outer"]


# --------------------------------------------------------------------------- bad files


BAD_FILES = {
    # name: (edit of a good file's text, words the one-line error must hold)
    "truncated in the faces": (lambda t: t[:t.index("(13 (3 ") + 200], ["not closed", "truncated"]),
    "truncated in the nodes": (lambda t: t[:t.index("(12 (0 ") - 50], ["not closed", "truncated"]),
    "truncated after the nodes": (lambda t: t[:t.index("(12 (0 ")], ["no face zones"]),
    "a letter in the faces": (lambda t: t.replace("\n4 ", "\n4 zz", 1), ["'zz", "expected hexadecimal"]),
    "a face line too short": (lambda t: re.sub(r"\n4 (\S+ )", "\n4 ", t, count=1), ["one face per line"]),
    "a node missing": (lambda t: re.sub(r"\n[^\n]*\n\)\)\n\(12", "\n))\n(12", t, count=1), ["expected 180"]),
    "tetrahedra": (lambda t: re.sub(r"\(12 \(2 (\S+) (\S+) 1 6\)\)", r"(12 (2 \1 \2 1 2))", t),
                   ["tetrahedron", "expected 6-node wedges"]),
    "binary nodes": (lambda t: t.replace("(10 (1 ", "(3010 (1 ", 1), ["binary section (3010", "ASCII"]),
    "a 2D mesh": (lambda t: t.replace("(2 3)", "(2 2)"), ["2D mesh"]),
    "a face of another cell": (lambda t: re.sub(r"(\n3 \S+ \S+ \S+ )(\S+)", r"\g<1>2", t, count=1),
                               ["not wedges", "expected 2 triangles and 3 quads"]),
    "a node beyond the count": (lambda t: re.sub(r"(\n3 )(\S+)", r"\g<1>ffffff", t, count=1),
                                ["uses node ffffff", "expected 1 to 3c"]),
    "a quad turned over": (lambda t: re.sub(r"\n4 (\S+) (\S+) (\S+) (\S+) ", r"\n4 \4 \3 \2 \1 ", t, count=1),
                           ["do not join into a wedge", "right-hand normal into c0"]),
    "garbage": (lambda t: '(0 "x")\nhello\n', ["found b'hello", "expected a section"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_fluent_file_exits_2_with_one_line(tmp_path, capsys, case):
    edit, words = BAD_FILES[case]
    mesh = block_wedge_mesh(3, 2, 4, size=(3.0, 2.0, 2.0))
    good = write_fluent(mesh, tmp_path / "good.msh").read_text()
    path = tmp_path / "bad.msh"
    bad = edit(good)
    assert bad != good
    path.write_text(bad)
    for command in (["quality", str(path)], ["convert", str(path), str(tmp_path / "out.vtu")]):
        assert main(command) == 2, case
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        assert "bad.msh" in err, err
        for word in words:
            assert word in err, (case, err)
    assert not (tmp_path / "out.vtu").exists()


def test_damaged_files_give_one_clear_error_or_a_mesh(tmp_path):
    """Random cuts, deletions and byte changes: never anything but an InputFileError of one line."""
    from mesher.fluent_reader import read_fluent

    good = write_fluent(shuffled(two_zone_mesh()), tmp_path / "good.msh").read_bytes()
    rng = np.random.default_rng(11)
    path = tmp_path / "damaged.msh"
    outcomes = {"refused": 0, "read": 0}
    for trial in range(400):
        data = bytearray(good)
        at = int(rng.integers(0, len(data)))
        if trial % 3 == 0:
            data = data[:max(at, 1)]
        elif trial % 3 == 1:
            del data[at:at + int(rng.integers(1, 40))]
        else:
            data[at] = int(rng.choice(list(b"0123456789abcdefz() \n\"-")))
        path.write_bytes(bytes(data))
        try:
            read_fluent(path)
        except InputFileError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(path)), str(exc)
            outcomes["refused"] += 1
        else:
            outcomes["read"] += 1
    assert outcomes["refused"] > 300, outcomes
    for text, words in (("(10 (0 1 ffffffffff 0 3))", "more than a file of 25 bytes can hold"),
                        ("(10 (0 1 -5 0 3))", "none negative"),
                        ("(2 3)\n(13 (0 1 ff 0))", "no node count")):
        path.write_text(text)
        with pytest.raises(InputFileError, match=re.escape(words)):
            read_fluent(path)


def test_empty_msh_is_refused(tmp_path):
    path = tmp_path / "empty.msh"
    path.write_text("")
    with pytest.raises(InputFileError, match="empty.msh: the file is empty"):
        read_volume_mesh(path)
    from mesher.fluent_reader import read_fluent

    with pytest.raises(InputFileError, match="empty.msh: the file is empty; expected a Fluent mesh"):
        read_fluent(path)
