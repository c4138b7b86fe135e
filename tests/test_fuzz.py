"""Fuzzing the readers and writers pentamesh wrote itself (issue 7, part 5), with hypothesis.

Readers - landmark files (mesher/landmark_io/, four formats), sessions
(mesher/session.py), depth tables (mesher/depth_tables.py) - get random and
mutated bytes and structurally mutated JSON: only MesherError subclasses may
escape, and every call is bounded by an alarm.

Writers - Fluent (mesher/export/fluent.py), FEBio (mesher/export/febio.py),
Abaqus (mesher/export/abaqus.py) - get random small valid meshes (random
positive wedge extrusions over a random Delaunay base, random zones by layer,
random face sets) and are read back by independent parsers: a Fluent parser
written here (counts, and every face's cells and orientation against the
geometry), xml.etree for FEBio and meshio for Abaqus.
"""

from __future__ import annotations

import json
import os
import re
import warnings
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
from limits import time_limit as _time_limit
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mesher.errors import MesherError
from mesher.volume import VolumeMesh

#: Examples per fuzz test; raise it for a longer campaign (PENTAMESH_FUZZ_EXAMPLES=2000).
N_FUZZ = int(os.environ.get("PENTAMESH_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=N_FUZZ, deadline=None, suppress_health_check=list(HealthCheck))
WRITERS = settings(max_examples=max(25, N_FUZZ // 3), deadline=None, suppress_health_check=list(HealthCheck))


def time_limit(seconds: int = 10):
    return _time_limit(seconds)


def only_mesher_errors(call):
    with time_limit(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            call()
        except MesherError:
            pass


# ----------------------------------------------------------------------------- seeds

FACE = None


def face():
    global FACE
    if FACE is None:
        from synthetic import height_field_surface

        FACE = height_field_surface(lambda x, y: 30 * np.exp(-(x ** 2 + y ** 2) / 3000.0), size=120.0, n=12)
    return FACE


def seed_landmark_texts() -> dict:
    """A valid file of every landmark format, written by pentamesh itself."""
    import tempfile
    from pathlib import Path

    from mesher.landmark_io import write_landmarks
    from mesher.landmarks import snap_landmarks

    xy = np.array([[0, 0], [30, 10], [-30, 10], [0, -30]], float)
    z = 30 * np.exp(-(xy ** 2).sum(axis=1) / 3000.0)
    landmarks = snap_landmarks(face(), ["Glabella", "Gonion L", "Gonion R", "Pogonion"], np.column_stack([xy, z]),
                               [5.5, 20.0, 20.0, 11.0], sd=[1.0, None, 2.0, None])
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        for ending in (".csv", ".json", ".mrk.json", ".pp"):
            path = Path(folder) / f"lm{ending}"
            write_landmarks(landmarks, path)
            out[ending] = path.read_text()
    return out


SEEDS = seed_landmark_texts()
ENDINGS = list(SEEDS)


@st.composite
def mutated_text(draw, seed: str):
    """``seed`` with a few random edits: delete, insert or replace a short span."""
    text = seed
    for _ in range(draw(st.integers(1, 4))):
        if not text:
            break
        at = draw(st.integers(0, len(text) - 1))
        span = draw(st.integers(0, 8))
        action = draw(st.sampled_from(["delete", "insert", "replace", "truncate"]))
        noise = draw(st.text(st.sampled_from(list('0123456789-.,eE"{}[]:<>/= \n\tnaif#') + ["\x00", "é"]), max_size=6))
        if action == "delete":
            text = text[:at] + text[at + span:]
        elif action == "insert":
            text = text[:at] + noise + text[at:]
        elif action == "replace":
            text = text[:at] + noise + text[at + span:]
        else:
            text = text[:at]
    return text


# ----------------------------------------------------------------------------- landmark readers

@FUZZ
@given(ending=st.sampled_from(ENDINGS), data=st.binary(max_size=400))
def test_landmark_readers_random_bytes(tmp_path_factory, ending, data):
    from mesher.landmark_io import read_landmark_records

    path = tmp_path_factory.mktemp("lm") / f"random{ending}"
    path.write_bytes(data)
    only_mesher_errors(lambda: read_landmark_records(path))


@FUZZ
@given(data=st.data(), ending=st.sampled_from(ENDINGS))
def test_landmark_readers_mutated_files(tmp_path_factory, data, ending):
    from mesher.depth_tables import load_table
    from mesher.landmark_io import read_landmarks

    text = data.draw(mutated_text(SEEDS[ending]))
    path = tmp_path_factory.mktemp("lm") / f"mutated{ending}"
    path.write_text(text, encoding="utf-8")
    only_mesher_errors(lambda: read_landmarks(path, face(), table=load_table("ttable2023")))


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10 ** 12, 10 ** 12) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=8,
)


def _paths(value, prefix=()):
    """Every path into a JSON value (keys and list indices)."""
    yield prefix
    if isinstance(value, dict):
        for key, child in value.items():
            yield from _paths(child, prefix + (key,))
    elif isinstance(value, list):
        for i, child in enumerate(value):
            yield from _paths(child, prefix + (i,))


def _replaced(value, path, new):
    if not path:
        return new
    value = json.loads(json.dumps(value))
    node = value
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = new
    return value


@st.composite
def structurally_mutated(draw, seed: dict):
    """``seed`` with one to three values anywhere in it replaced by random JSON."""
    value = seed
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(value))
        path = draw(st.sampled_from(paths))
        value = _replaced(value, path, draw(json_values))
    return value


@FUZZ
@given(data=st.data(), ending=st.sampled_from([".json", ".mrk.json"]))
def test_landmark_json_structural_mutations(tmp_path_factory, data, ending):
    from mesher.landmark_io import read_landmarks

    mutated = data.draw(structurally_mutated(json.loads(SEEDS[ending])))
    path = tmp_path_factory.mktemp("lm") / f"struct{ending}"
    path.write_text(json.dumps(mutated))
    only_mesher_errors(lambda: read_landmarks(path, face()))


# ----------------------------------------------------------------------------- sessions

@pytest.fixture(scope="module")
def session_seed(tmp_path_factory):
    from synthetic import plane_surface

    from mesher.landmark_io import read_landmarks
    from mesher.pipeline import MeshSettings
    from mesher.session import save_session, tissue_session, two_surface_session
    from mesher.surface_io import write_surface
    from mesher.tissue import tissue_settings

    folder = tmp_path_factory.mktemp("session")
    write_surface(plane_surface(0.0, 60.0, 4), folder / "a.stl")
    write_surface(plane_surface(4.0, 60.0, 4), folder / "b.stl")
    write_surface(face(), folder / "face.stl")
    save_session(two_surface_session(folder / "a.stl", folder / "b.stl", MeshSettings(grid_mm=3.0),
                                     output=folder / "m.vtu"), folder / "two.json")
    (folder / "lm.csv").write_text(SEEDS[".csv"])
    from mesher.surface_io import read_surface

    landmarks = read_landmarks(folder / "lm.csv", read_surface(folder / "face.stl"))
    save_session(tissue_session(folder / "face.stl", landmarks, tissue_settings()), folder / "tissue.json")
    return folder


@FUZZ
@given(data=st.data(), which=st.sampled_from(["two.json", "tissue.json"]), check=st.booleans())
def test_session_structural_mutations(session_seed, data, which, check):
    from mesher.session import load_session

    seed = json.loads((session_seed / which).read_text())
    mutated = data.draw(structurally_mutated(seed))
    path = session_seed / f"fuzz-{which}"
    path.write_text(json.dumps(mutated))
    only_mesher_errors(lambda: load_session(path, check_inputs=check))


def test_tissue_session_without_inputs(session_seed):
    """Found by the fuzzer: a tissue session with ``"inputs": []`` read inputs[0]."""
    from mesher.session import load_session

    data = json.loads((session_seed / "tissue.json").read_text())
    data["inputs"] = []
    path = session_seed / "no-inputs.json"
    path.write_text(json.dumps(data))
    with pytest.raises(MesherError, match="roles"):
        load_session(path, check_inputs=True)


@FUZZ
@given(data=st.data(), which=st.sampled_from(["two.json", "tissue.json"]))
def test_session_text_mutations(session_seed, data, which):
    from mesher.session import load_session

    text = data.draw(mutated_text((session_seed / which).read_text()))
    path = session_seed / f"fuzz-text-{which}"
    path.write_text(text, encoding="utf-8")
    only_mesher_errors(lambda: load_session(path, check_inputs=True))


@FUZZ
@given(data=st.binary(max_size=300))
def test_session_random_bytes(tmp_path_factory, data):
    from mesher.session import load_session

    path = tmp_path_factory.mktemp("s") / "random.json"
    path.write_bytes(data)
    only_mesher_errors(lambda: load_session(path))


# ----------------------------------------------------------------------------- depth tables

TABLE_SEED = "# citation: fuzz\ncode,mean_mm,sd_mm\ng,5.5,1.2\nn,6.0,\npog,11.0,2.5\n"


@FUZZ
@given(data=st.data(), raw=st.booleans())
def test_depth_table_reader(tmp_path_factory, data, raw):
    from mesher.depth_tables import load_table

    path = tmp_path_factory.mktemp("t") / "table.csv"
    if raw:
        path.write_bytes(data.draw(st.binary(max_size=300)))
    else:
        path.write_text(data.draw(mutated_text(TABLE_SEED)), encoding="utf-8")
    only_mesher_errors(lambda: load_table(path))


# ----------------------------------------------------------------------------- random meshes

@st.composite
def random_meshes(draw):
    """A random positive wedge extrusion: Delaunay base, 1 to 4 layers, 1 or 2 zones, face sets."""
    from scipy.spatial import Delaunay

    seed = draw(st.integers(0, 2 ** 31))
    rng = np.random.default_rng(seed)
    n_points = draw(st.integers(4, 30))
    xy = rng.uniform(-10, 10, (n_points, 2))
    tri = Delaunay(xy).simplices.astype(np.int64)
    e1, e2 = xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 0]]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    tri = tri[np.abs(area) > 1e-3]
    area = area[np.abs(area) > 1e-3]
    tri[area < 0] = tri[area < 0][:, [0, 2, 1]]  # counter-clockwise from +z
    n_layers = draw(st.integers(1, 4))
    base = rng.uniform(-2, 2, len(xy))
    heights = np.cumsum(rng.uniform(0.2, 3.0, (len(xy), n_layers)), axis=1)
    levels = np.column_stack([base, base[:, None] + heights])  # (p, n + 1), increasing
    n_levels = n_layers + 1
    points = np.column_stack([np.repeat(xy, n_levels, axis=0), levels.ravel()])
    layer = np.arange(n_layers)
    bottom = tri[:, None, :] * n_levels + layer[None, :, None]
    wedges = np.concatenate([bottom, bottom + 1], axis=2).reshape(-1, 6)
    cell_layer = np.tile(layer, len(tri))
    split = draw(st.integers(1, n_layers)) if n_layers > 1 and draw(st.booleans()) else n_layers
    cell_zone = (cell_layer >= split).astype(np.int32)
    zone_names = ("volume",) if split == n_layers else ("inner", "outer zone")
    cells = np.arange(len(wedges))
    face_sets = {
        "surface1": np.column_stack([cells[cell_layer == 0], np.zeros((cell_layer == 0).sum(), int)]),
        "surface2": np.column_stack([cells[cell_layer == n_layers - 1], np.ones((cell_layer == n_layers - 1).sum(), int)]),
    }
    kinds = {"surface1": "wall", "surface2": "wall"}
    if split < n_layers:
        lower = cells[cell_layer == split - 1]
        face_sets["interface"] = np.column_stack([lower, np.ones(len(lower), int)])
        kinds["interface"] = "interface"
    # Lateral: side faces (local 2, 3, 4) used by one wedge only; a random part of them.
    from mesher.topology import face_topology

    topo = face_topology(wedges)
    side = (topo.quad_neighbour < 0)
    rows = np.column_stack([topo.quad_owner[side], topo.quad_owner_face[side]])
    keep = rng.random(len(rows)) < draw(st.sampled_from([0.0, 0.5, 1.0]))
    if keep.any():
        face_sets["lateral"] = rows[keep]
        kinds["lateral"] = "patch"
    mesh = VolumeMesh(points=points, wedges=wedges, cell_zone=cell_zone, cell_layer=cell_layer,
                      cell_column=np.repeat(np.arange(len(tri)), n_layers), zone_names=zone_names,
                      face_sets=face_sets, face_set_kinds=kinds)
    assert (mesh.cell_volumes() > 0).all()
    return mesh


def parse_fluent(text: str) -> dict:
    """Nodes, cell zones and faces of an ASCII Fluent mesh, read here from scratch."""
    nodes = []
    cells = {}
    faces = []  # (zone id, bc, nodes tuple, c0, c1)
    declared = {}
    pattern = re.compile(r"\((10|12|13) \(([0-9a-fA-F ]+)\)(\(\n?)?")
    for match in pattern.finditer(text):
        section, header, has_body = match.group(1), match.group(2).split(), match.group(3)
        values = [int(v, 16) for v in header]
        if values[0] == 0:
            declared[section] = values[2] - values[1] + 1
            continue
        if section == "12":
            cells[values[0]] = (values[1], values[2], values[4])
            continue
        end = text.index("))", match.end())
        body = text[match.end():end].split("\n")
        rows = [line.split() for line in body if line.strip()]
        if section == "10":
            nodes += [[float(v) for v in row] for row in rows]
        else:
            for row in rows:
                count = int(row[0], 16)
                ids = [int(v, 16) for v in row[1:]]
                assert len(ids) == count + 2, row
                faces.append((values[0], values[3], tuple(ids[:count]), ids[count], ids[count + 1]))
    names = dict((int(z), (kind, name)) for z, kind, name in re.findall(r"\(45 \((\d+) (\S+) (\S+)\)\(\)\)", text))
    return {"nodes": np.array(nodes), "cells": cells, "faces": faces, "declared": declared, "names": names}


@WRITERS
@given(random_meshes())
def test_fluent_writer_round_trip(tmp_path_factory, mesh):
    from mesher.export import write_mesh
    from mesher.topology import face_topology

    path = tmp_path_factory.mktemp("fluent") / "mesh.msh"
    write_mesh(mesh, path, fmt="fluent")
    parsed = parse_fluent(path.read_text())
    topo = face_topology(mesh.wedges)
    assert parsed["declared"] == {"10": mesh.n_points, "12": mesh.n_cells, "13": topo.n_faces}
    np.testing.assert_allclose(parsed["nodes"], mesh.points, atol=1e-9)
    assert sum(hi - lo + 1 for lo, hi, kind in parsed["cells"].values()) == mesh.n_cells
    assert all(kind == 6 for _, _, kind in parsed["cells"].values())
    faces = parsed["faces"]
    assert len(faces) == topo.n_faces
    # Every cell has exactly five faces; boundary faces have c1 = 0; the right-hand
    # normal of every face points into c0 (from the geometry, not the writer's tables).
    uses = np.zeros(mesh.n_cells + 1, int)
    # Cell ids in the file are zone by zone: map back through the cell ranges' order.
    order = np.argsort(mesh.cell_zone, kind="stable")
    centroid = mesh.points[mesh.wedges].mean(axis=1)[order]  # by file cell id - 1
    boundary = 0
    for zone, bc, nodes, c0, c1 in faces:
        assert 1 <= c0 <= mesh.n_cells and 0 <= c1 <= mesh.n_cells and c0 != c1
        uses[c0] += 1
        uses[c1] += 1
        boundary += c1 == 0
        p = parsed["nodes"][np.array(nodes) - 1]
        normal = np.cross(p[1] - p[0], p[2] - p[0]) if len(nodes) == 3 else np.cross(p[2] - p[0], p[3] - p[1])
        assert normal @ (centroid[c0 - 1] - p.mean(axis=0)) > 0, "face normal does not point into c0"
        if c1:
            assert normal @ (centroid[c1 - 1] - p.mean(axis=0)) < 0
    assert (uses[1:] == 5).all()
    assert boundary == topo.n_boundary
    # Face zones: each face set is one zone of its size.
    zone_sizes = {}
    for zone, *_ in faces:
        zone_sizes[zone] = zone_sizes.get(zone, 0) + 1
    by_name = {name: zone_sizes.get(z, 0) for z, (kind, name) in parsed["names"].items()}
    for name, rows in mesh.face_sets.items():
        assert by_name[name.replace(" ", "_")] == len(rows), name


@WRITERS
@given(random_meshes())
def test_febio_writer_round_trip(tmp_path_factory, mesh):
    from mesher.export import write_mesh

    path = tmp_path_factory.mktemp("febio") / "mesh.feb"
    write_mesh(mesh, path)
    root = ET.parse(path).getroot()
    assert root.tag == "febio_spec" and root.get("version") == "4.0"
    nodes = root.findall("./Mesh/Nodes/node")
    assert len(nodes) == mesh.n_points
    xyz = np.array([[float(v) for v in node.text.split(",")] for node in nodes])
    np.testing.assert_array_equal(xyz, mesh.points)
    blocks = root.findall("./Mesh/Elements")
    assert sorted(b.get("name") for b in blocks) == sorted(mesh.zone_names)
    elements = [e for b in blocks for e in b.findall("elem")]
    assert len(elements) == mesh.n_cells and all(b.get("type") == "penta6" for b in blocks)
    ids = sorted(int(e.get("id")) for e in elements)
    assert ids == list(range(1, mesh.n_cells + 1))
    connectivity = np.array([[int(v) for v in e.text.split(",")] for e in elements]) - 1
    from mesher.volume import wedge_volumes

    assert (wedge_volumes(xyz, connectivity) > 0).all()
    surfaces = {s.get("name"): s for s in root.findall("./Mesh/Surface")}
    node_sets = {s.get("name"): s for s in root.findall("./Mesh/NodeSet")}
    for name, rows in mesh.face_sets.items():
        facets = list(surfaces[name])
        assert len(facets) == len(rows)
        assert {f.tag for f in facets} <= {"tri3", "quad4"}
        listed = [int(v) for v in node_sets[name].text.replace("\n", "").split(",")]
        assert len(listed) == len(mesh.node_set(name))
    domains = root.findall("./MeshDomains/SolidDomain")
    materials = {m.get("name") for m in root.findall("./Material/material")}
    assert {d.get("mat") for d in domains} <= materials and len(domains) == len(blocks)


@WRITERS
@given(random_meshes())
def test_abaqus_writer_round_trip(tmp_path_factory, mesh):
    from mesher.export import write_mesh
    from mesher.export.abaqus import abaqus_name

    path = tmp_path_factory.mktemp("abaqus") / "mesh.inp"
    write_mesh(mesh, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        read = meshio.read(path)
    np.testing.assert_allclose(read.points, mesh.points, rtol=1e-11, atol=1e-9)
    np.testing.assert_array_equal(read.cells_dict["wedge"], mesh.wedges)
    sets = {name.upper(): value for name, value in read.cell_sets.items()}
    for zone, name in enumerate(mesh.zone_names):
        members = np.concatenate(sets[abaqus_name(name).upper()])
        np.testing.assert_array_equal(np.sort(members), np.flatnonzero(mesh.cell_zone == zone))
    points = {name.upper(): value for name, value in read.point_sets.items()}
    for name in mesh.face_sets:
        np.testing.assert_array_equal(np.sort(points[abaqus_name(name).upper()]), mesh.node_set(name))
        per_face = sum(len(np.concatenate(v)) for k, v in sets.items() if k.startswith(abaqus_name(name).upper() + "_S"))
        assert per_face == len(mesh.face_sets[name])
