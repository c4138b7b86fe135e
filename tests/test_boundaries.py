"""Boundaries the code must keep, enforced: who imports whom, how bugs are reported.

The import rules are read from the source with an AST walk over every ``.py``
in ``mesher/`` and ``app/``, counting every import the way import-linter does:
module level and inside functions (lazy imports), relative and absolute, under
``if TYPE_CHECKING:`` too.

- No import cycle among ``mesher`` modules (a cycle is reported as a chain
  ``a -> b -> a`` with the file and line of each import).
- ``mesher`` never imports ``app`` nor ``open3d.visualization`` (its ray
  queries use ``open3d.t.geometry`` and ``open3d.core``).
- ``app/state.py``, the model of the GUI, never imports the GUI toolkit.

Then the two kinds of failure: bad input exits 2 with one line, an
:class:`~mesher.errors.InternalError` (or any unexpected exception) exits 1
asking for a report, and the GUI says "bug" and keeps the work. Last, the
GUI's export writes the very file the command line writes.
"""

from __future__ import annotations

import ast
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import pytest

from synthetic import height_field_surface, plane_surface

from mesher.cli import main
from mesher.errors import InternalError, ParameterError

ROOT = Path(__file__).resolve().parents[1]


# --- reading imports -------------------------------------------------------------


@dataclass(frozen=True)
class Import:
    """One imported name, where it is imported.

    Attributes
    ----------
    target : str
        Absolute dotted name: a module, or ``module.name`` for ``from module import name``.
    module : str
        The module ``from ... import`` names (``target`` itself for ``import x``).
    file : str
        The importing file, relative to the folder of its top package (``mesher/cli.py``).
    line : int
        Line of the import statement.
    """

    target: str
    module: str
    file: str
    line: int

    def where(self) -> str:
        return f"{self.file}:{self.line}"


def package_modules(root: Path, packages=("mesher", "app")) -> dict[str, Path]:
    """Every module of ``packages`` under ``root``, by dotted name.

    Returns
    -------
    dict of str to Path
        ``{"mesher.volume": .../mesher/volume.py, "mesher": .../mesher/__init__.py, ...}``.
    """
    modules = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def imports_of(name: str, path: Path) -> list[Import]:
    """Every import in the module ``name`` (file ``path``), relative ones made absolute.

    Parameters
    ----------
    name : str
        Dotted module name (``"mesher.commands.mesh"``); a package's name for its ``__init__.py``.
    path : Path

    Returns
    -------
    list of Import
        One per imported name, in the order of ``ast.walk``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    file = path.relative_to(path.parents[name.count(".") + is_package]).as_posix()
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [Import(alias.name, alias.name, file, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(package, node.level, node.module, file, node.lineno)
            found += [Import(f"{module}.{alias.name}", module, file, node.lineno) for alias in node.names]
    return found


def _absolute(package: str, level: int, module: str | None, file: str, line: int) -> str:
    """The absolute module of ``from <level dots><module> import ...`` inside ``package``."""
    if level == 0:
        return module
    parts = package.split(".")
    if level - 1 >= len(parts):
        raise ValueError(f"{file}:{line}: relative import goes {level} levels up from {package}; "
                         f"expected at most {len(parts)}")
    base = parts[:len(parts) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def import_graph(modules: dict[str, Path], prefix: str) -> dict[str, dict[str, Import]]:
    """Edges between the modules whose name starts with ``prefix``.

    ``from pkg import name`` is an import of ``pkg.name`` when that is a module
    (``from . import vec3``), else of ``pkg``. Self-imports are left out.

    Returns
    -------
    dict of str to dict of str to Import
        ``graph[a][b]`` is the first import of ``b`` in ``a``.
    """
    inside = {name for name in modules if name == prefix or name.startswith(prefix + ".")}
    graph = {name: {} for name in sorted(inside)}
    for name in graph:
        for imp in imports_of(name, modules[name]):
            target = imp.target if imp.target in modules else imp.module
            if target in inside and target != name:
                graph[name].setdefault(target, imp)
    return graph


def strongly_connected(graph: dict[str, dict]) -> list[frozenset]:
    """Groups of two or more modules that import each other, directly or not (Tarjan)."""
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.add(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(frozenset(group))

    for v in graph:
        if v not in index:
            visit(v)
    return groups


def cycle_chain(graph: dict[str, dict[str, Import]], group: frozenset) -> str:
    """One cycle through the group, readable: ``a -> b (a.py:3) -> a (b.py:40)``."""
    start = min(group)
    # Breadth-first from start back to start, inside the group: the shortest cycle.
    paths = {start: [start]}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v]):
            if w == start:
                chain = paths[v] + [start]
                steps = [f"{b} ({graph[a][b].where()})" for a, b in zip(chain, chain[1:])]
                return " -> ".join([start] + steps)
            if w in group and w not in paths:
                paths[w] = paths[v] + [w]
                queue.append(w)
    raise AssertionError(f"no cycle through {start} in {sorted(group)}; expected one in a strongly connected group")


@pytest.fixture(scope="module")
def modules() -> dict[str, Path]:
    return package_modules(ROOT)


@pytest.fixture(scope="module")
def mesher_graph(modules):
    return import_graph(modules, "mesher")


# --- the scanner sees what it must -----------------------------------------------


def test_scanner_finds_a_cycle_made_by_a_lazy_relative_import(tmp_path):
    """A module-level absolute import one way and a relative import inside a
    function the other way make a cycle, reported with both places."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("import pkg.sub.b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from .. import a\n    return a\n")
    (pkg / "c.py").write_text("from .a import nothing_to_see\n")
    graph = import_graph(package_modules(tmp_path, ("pkg",)), "pkg")
    assert graph["pkg.c"].keys() == {"pkg.a"}
    groups = strongly_connected(graph)
    assert groups == [frozenset({"pkg.a", "pkg.sub.b"})]
    assert cycle_chain(graph, groups[0]) == "pkg.a -> pkg.sub.b (pkg/a.py:1) -> pkg.a (pkg/sub/b.py:2)"


def test_scanner_sees_the_lazy_imports_of_mesher(mesher_graph):
    """Sanity check on the real tree: an import inside a method counts."""
    # VolumeMesh.topology imports mesher.topology inside the cached property.
    assert "mesher.topology" in mesher_graph["mesher.volume"]
    assert "mesher.vec3" in mesher_graph["mesher.quality"]  # from . import vec3


# --- the rules -----------------------------------------------------------------------


def test_no_import_cycles_among_mesher_modules(mesher_graph):
    groups = strongly_connected(mesher_graph)
    chains = [cycle_chain(mesher_graph, g) + f"  [all of: {', '.join(sorted(g))}]" for g in groups]
    assert not chains, "import cycles among mesher modules; expected none:\n" + "\n".join(chains)


def _forbidden(imp: Import, prefixes) -> bool:
    return any(imp.target == p or imp.target.startswith(p + ".") or
               imp.module == p or imp.module.startswith(p + ".") for p in prefixes)


def _attribute_uses(path: Path, module: str, attribute: str) -> list[int]:
    """Lines where a name bound by ``import module [as x]`` is used as ``x.attribute``.

    ``import open3d as o3d`` then ``o3d.visualization.gui`` reaches the GUI
    without naming it in an import.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    aliases = {alias.asname or alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
               for alias in node.names if alias.name == module}
    return sorted(node.lineno for node in ast.walk(tree)
                  if isinstance(node, ast.Attribute) and node.attr == attribute
                  and isinstance(node.value, ast.Name) and node.value.id in aliases)


def test_mesher_never_imports_app_or_open3d_visualization(modules):
    bad = []
    for name, path in modules.items():
        if not name.startswith("mesher"):
            continue
        bad += [f"{imp.where()}: imports {imp.target}" for imp in imports_of(name, path)
                if _forbidden(imp, ("app", "open3d.visualization"))]
        bad += [f"{path.relative_to(ROOT)}:{line}: uses open3d.visualization"
                for line in _attribute_uses(path, "open3d", "visualization")]
    assert not bad, ("mesher imports the app or Open3D's GUI; expected only numpy, scipy, meshio and "
                     "open3d.t.geometry / open3d.core:\n" + "\n".join(bad))


def test_app_state_never_imports_the_gui_toolkit(modules):
    path = modules["app.state"]
    bad = [f"{imp.where()}: imports {imp.target}" for imp in imports_of("app.state", path)
           if _forbidden(imp, ("open3d.visualization",))]
    bad += [f"app/state.py:{line}: uses open3d.visualization"
            for line in _attribute_uses(path, "open3d", "visualization")]
    assert not bad, "app/state.py (the model) imports the GUI toolkit; expected no open3d.visualization:\n" + \
        "\n".join(bad)


def test_forbidden_import_detection_sees_every_spelling(tmp_path):
    """``import a.b``, ``from a import b``, ``from a.b import c`` and ``x.b`` after ``import a as x``."""
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "__init__.py").write_text("")
    spellings = {
        "one": "import open3d.visualization.gui as gui\n",
        "two": "from open3d import visualization\n",
        "three": "def f():\n    from open3d.visualization import rendering\n",
    }
    for stem, text in spellings.items():
        (tmp_path / "m" / f"{stem}.py").write_text(text)
    (tmp_path / "m" / "four.py").write_text("import open3d as o3d\n\ndef f():\n    return o3d.visualization\n")
    (tmp_path / "m" / "fine.py").write_text("import open3d as o3d\nfrom open3d.t.geometry import RaycastingScene\n"
                                            "scene = o3d.t.geometry.RaycastingScene()\n")
    found = package_modules(tmp_path, ("m",))
    for stem in spellings:
        assert any(_forbidden(i, ("open3d.visualization",)) for i in imports_of(f"m.{stem}", found[f"m.{stem}"])), stem
    assert _attribute_uses(found["m.four"], "open3d", "visualization") == [4]
    assert not any(_forbidden(i, ("open3d.visualization",)) for i in imports_of("m.fine", found["m.fine"]))
    assert _attribute_uses(found["m.fine"], "open3d", "visualization") == []


# --- bugs and bad input through the command line ---------------------------------------


def run(argv) -> int:
    """Exit status of ``main(argv)``, whether it returns it or argparse exits."""
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:
        return int(exc.code)


def one_line(capsys) -> str:
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_internal_error_exits_1_asking_for_a_report(monkeypatch, capsys):
    from mesher.commands import formats

    def broken(args):
        raise InternalError("3 wedges with non-positive volume; expected none")

    monkeypatch.delenv("PENTAMESH_DEBUG", raising=False)
    monkeypatch.setattr(formats, "run", broken)
    assert run(["formats"]) == 1
    line = one_line(capsys)
    assert line.startswith("pentamesh: internal error: 3 wedges with non-positive volume; expected none; ")
    assert "please report" in line and "PENTAMESH_DEBUG=1" in line


def test_unexpected_exception_is_a_bug_too(monkeypatch, capsys):
    """A KeyError no check anticipated: exit 1, named with its type, not a traceback."""
    from mesher.commands import formats

    def broken(args):
        raise KeyError("lateral")

    monkeypatch.delenv("PENTAMESH_DEBUG", raising=False)
    monkeypatch.setattr(formats, "run", broken)
    assert run(["formats"]) == 1
    line = one_line(capsys)
    assert line.startswith("pentamesh: internal error: KeyError: 'lateral'; please report")


def test_debug_variable_shows_the_traceback(monkeypatch, capsys):
    from mesher.commands import formats

    def broken(args):
        raise InternalError("fill did not converge after 200 iterations; expected convergence")

    monkeypatch.setenv("PENTAMESH_DEBUG", "1")
    monkeypatch.setattr(formats, "run", broken)
    assert run(["formats"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "in broken" in err
    assert err.strip().splitlines()[-1].startswith("pentamesh: internal error: fill did not converge")


def test_bad_input_still_exits_2(monkeypatch, tmp_path, capsys):
    from mesher.commands import formats

    monkeypatch.delenv("PENTAMESH_DEBUG", raising=False)
    assert run(["mesh", tmp_path / "none.stl", tmp_path / "none2.stl", "-o", tmp_path / "out.vtu"]) == 2
    line = one_line(capsys)
    assert line.startswith("pentamesh: error: ") and "none.stl" in line and "internal" not in line
    assert not (tmp_path / "out.vtu").exists()

    def refused(args):
        raise ParameterError("grid 0 mm; expected a positive size")

    monkeypatch.setattr(formats, "run", refused)
    assert run(["formats"]) == 2
    assert one_line(capsys) == "pentamesh: error: grid 0 mm; expected a positive size"


def test_internal_error_is_not_bad_input():
    """No handler of bad input (``except MesherError`` or ``except ValueError``) catches a bug."""
    from mesher.errors import MesherError

    assert issubclass(InternalError, RuntimeError)
    assert not issubclass(InternalError, (MesherError, ValueError))


# --- the GUI: a bug says so and keeps the work; export is the CLI's file ----------------------


def two_planes():
    """3 mm between a flat 20 mm square and a slightly tilted one (250 wedges at 4 mm)."""
    low = plane_surface(0.0, size=20.0, n=4, name="low")
    high = height_field_surface(lambda x, y: 3.0 + 0.05 * x, size=20.0, n=4, name="high")
    return low, high


def assert_same_bytes(path: Path, expected: Path) -> None:
    """The two files are equal byte for byte; else say where they first differ."""
    a, b = path.read_bytes(), expected.read_bytes()
    if a != b:
        first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
        raise AssertionError(f"{path.name} ({len(a)} bytes) differs from {expected.name} ({len(b)} bytes) "
                             f"from byte {first}: {a[first:first + 40]!r} instead of {b[first:first + 40]!r}")


@pytest.fixture
def two_plane_controller():
    from app.backend import MesherBackend
    from app.controller import Controller, NullView
    from app.state import AppState, SurfaceSlot

    ctl = Controller(AppState(), MesherBackend(), NullView(), threaded=False)
    ctl.set_mode("two_surfaces")
    ctl.set_setting("grid_mm", 4.0)
    low, high = two_planes()
    ctl.state.surfaces = {"surface1": SurfaceSlot(low, "surface1"), "surface2": SurfaceSlot(high, "surface2")}
    return ctl


def test_gui_shows_an_internal_error_as_a_bug_and_keeps_the_work(two_plane_controller, tmp_path):
    from app.controller import BUG_NOTE

    ctl = two_plane_controller
    ctl.generate()
    good = ctl.state.mesh_result
    assert good is not None, ctl.view.errors
    before = ctl.state.document

    def broken(document, surfaces, progress=None, cancel=None):
        raise InternalError("3 wedges with non-positive volume; expected none")

    ctl.backend.generate = broken
    ctl.generate()
    title, message = ctl.view.errors[-1]
    assert title == "Generate mesh: internal error"
    assert message.startswith("3 wedges with non-positive volume") and BUG_NOTE in message and "bug" in message
    assert not ctl.busy and ctl.state.document is before and ctl.state.mesh_result is good

    def broken_export(mesh, path, fmt, sets):
        raise InternalError("face 7 has 3 cells; expected at most 2")

    ctl.backend.export = broken_export
    assert not ctl.export(tmp_path / "mesh.msh", "fluent", ["surface1"])
    assert ctl.view.errors[-1][0] == "Export: internal error" and BUG_NOTE in ctl.view.errors[-1][1]
    assert ctl.state.document is before and ctl.state.mesh_result is good


def test_gui_autosave_bug_is_a_status_line_not_a_crash(two_plane_controller, tmp_path):
    """Autosave runs after every edit: a bug there must not escape the edit handler."""
    ctl = two_plane_controller
    ctl.state.autosave_path = tmp_path / "autosave.json"

    def broken(path, document, surfaces, extra=None):
        raise InternalError("session writer lost the frame; expected it in the file")

    ctl.backend.save_session = broken
    ctl.set_setting("grid_mm", 5.0)
    assert ctl.state.document.settings.for_mode(ctl.state.document.mode).grid_mm == 5.0
    assert ctl.state.status.startswith("autosave failed: internal error (a bug; please report it): ")


def test_gui_export_writes_the_command_lines_fluent_file(tmp_path):
    """Every set chosen: the GUI writes the mesh it was given, so its Fluent file
    is the command line's byte for byte (a copy of the mesh would lose the
    seeded face topology and number the faces in another order)."""
    from app.backend import MesherBackend

    from mesher.export import write_mesh
    from mesher.pipeline import MeshSettings, mesh_two_surfaces

    result = mesh_two_surfaces(*two_planes(), MeshSettings(grid_mm=4.0))
    MesherBackend().export(result.mesh, tmp_path / "gui.msh", "fluent", list(result.mesh.face_sets))
    write_mesh(result.mesh, tmp_path / "cli.msh", "fluent")
    assert_same_bytes(tmp_path / "gui.msh", tmp_path / "cli.msh")


def test_gui_export_of_some_sets_keeps_the_seeded_topology(tmp_path):
    from app.backend import MesherBackend, with_face_sets
    from mesher.volume import VolumeMesh

    from mesher.export import write_mesh
    from mesher.pipeline import MeshSettings, mesh_two_surfaces

    mesh = mesh_two_surfaces(*two_planes(), MeshSettings(grid_mm=4.0)).mesh
    assert with_face_sets(mesh, [*mesh.face_sets, "not a set"]) is mesh
    subset = with_face_sets(mesh, ["surface1", "surface2"])
    assert set(subset.face_sets) == set(subset.face_set_kinds) == {"surface1", "surface2"}
    assert subset.topology is mesh.topology
    assert subset.cell_volumes() is mesh.cell_volumes()
    # The file is the one of the mesh with the seeded topology, not of a recomputed one.
    MesherBackend().export(mesh, tmp_path / "gui.msh", "fluent", ["surface1", "surface2"])
    write_mesh(subset, tmp_path / "expected.msh", "fluent")
    assert_same_bytes(tmp_path / "gui.msh", tmp_path / "expected.msh")
    # Any copy with other face sets keeps the known topology (VolumeMesh.known_topology) ...
    plain = dataclasses.replace(mesh, face_sets=subset.face_sets, face_set_kinds=subset.face_set_kinds)
    write_mesh(plain, tmp_path / "copy.msh", "fluent")
    assert_same_bytes(tmp_path / "copy.msh", tmp_path / "gui.msh")
    # ... and a mesh that never knew it numbers the faces otherwise: the test tells them apart.
    fresh = VolumeMesh(mesh.points, mesh.wedges, mesh.cell_zone, mesh.cell_layer, mesh.cell_column, mesh.zone_names,
                       subset.face_sets, subset.face_set_kinds)
    write_mesh(fresh, tmp_path / "recomputed.msh", "fluent")
    assert (tmp_path / "recomputed.msh").read_bytes() != (tmp_path / "gui.msh").read_bytes(), \
        "a recomputed topology numbers the faces like the structured one; this test no longer tells them apart"
