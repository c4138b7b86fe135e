"""Faults (issue 7, parts 3 and 4): full and read-only disks, a killed export,
Cancel during meshing, the GUI autosave after a crash, and the memory guard.

Every export failure must give an :class:`ExportError`, leave nothing at the
target (or the old complete file) and no temporary file behind.
"""

from __future__ import annotations

import builtins
import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from limits import time_limit

from mesher.errors import ExportError, ParameterError
from mesher.export import FORMATS, _load_all, write_mesh
from synthetic import block_wedge_mesh, height_field_surface, plane_surface

_load_all()

#: (format, file name) of every registered writer.
EXPORTS = [(name, f"mesh{fmt.extensions[0]}") for name, fmt in sorted(FORMATS.items())]

OLD_CONTENT = b"the old, complete file\n"


@pytest.fixture(scope="module")
def mesh():
    """2,400 wedges: every format writes well over 64 KiB."""
    return block_wedge_mesh(20, 20, 3, size=(20.0, 20.0, 3.0))


def leftovers(folder: Path, target: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.name.startswith(f".{target.stem}.") and p.name.endswith(".part")]


def assert_nothing_written(folder: Path, target: Path, old: bytes | None):
    if old is None:
        assert not target.exists(), f"{target} exists after a failed export"
    else:
        assert target.read_bytes() == old, "the old file was damaged"
    assert leftovers(folder, target) == [], "a temporary file was left behind"




# ----------------------------------------------------------------------------- full disk (patched)

class _FullFile:
    """A file object that takes ``budget`` bytes, then fails like a full disk."""

    def __init__(self, handle, budget):
        self._handle = handle
        self._budget = budget

    def write(self, data):
        self._budget -= len(data)
        if self._budget < 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self._handle.write(data)

    def __getattr__(self, name):
        return getattr(self._handle, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._handle.close()
        return False

    def __iter__(self):
        return iter(self._handle)


@pytest.fixture
def full_disk(monkeypatch):
    """Every file opened for writing under a ``full`` folder holds 20 KiB, then ENOSPC."""
    real_open = builtins.open

    def patched_open(file, mode="r", *args, **kwargs):
        handle = real_open(file, mode, *args, **kwargs)
        if any(c in mode for c in "wax+") and "full" in str(file):
            return _FullFile(handle, 20_000)
        return handle

    monkeypatch.setattr(builtins, "open", patched_open)
    # np.savetxt and pathlib write through io.open; meshio's XML writer through open.
    import io

    monkeypatch.setattr(io, "open", patched_open)


#: Writers that write in C (netCDF, HDF5, the Gmsh SDK) do not go through Python's
#: file objects, so the patch cannot fill their disk; the real tmpfs test covers them.
C_WRITERS = {"exodus", "med", "gmsh"}


@pytest.mark.parametrize("old", [None, OLD_CONTENT], ids=["new", "replace"])
@pytest.mark.parametrize("fmt, name", [e for e in EXPORTS if e[0] not in C_WRITERS])
def test_full_disk_is_an_export_error(tmp_path, mesh, full_disk, fmt, name, old):
    folder = tmp_path / "full"
    folder.mkdir()
    target = folder / name
    if old is not None:
        target.write_bytes(old)
    with pytest.raises(ExportError, match="No space left|writing failed"):
        write_mesh(mesh, target, fmt=fmt)
    assert_nothing_written(folder, target, old)


@pytest.mark.parametrize("fmt, name", EXPORTS)
def test_failing_rename_is_an_export_error(tmp_path, mesh, monkeypatch, fmt, name):
    """The last step (rename over the target) fails: the old file stays, the temporary goes."""
    import mesher.atomic

    def no_space(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    target = tmp_path / name
    target.write_bytes(OLD_CONTENT)
    monkeypatch.setattr(mesher.atomic.os, "replace", no_space)
    with pytest.raises(ExportError, match="No space left"):
        write_mesh(mesh, target, fmt=fmt)
    assert_nothing_written(tmp_path, target, OLD_CONTENT)


def test_full_disk_through_the_cli_is_one_line(tmp_path, capsys, full_disk):
    from badinputs import plane_file

    from mesher.cli import main

    folder = tmp_path / "full"
    folder.mkdir()
    s1, s2 = plane_file(tmp_path, "a", z=0.0), plane_file(tmp_path, "b", z=4.0)
    target = folder / "out.vtu"
    status = main(["mesh", str(s1), str(s2), "-o", str(target), "--grid", "1"])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert "No space left" in err
    assert_nothing_written(folder, target, None)


# ----------------------------------------------------------------------------- real tmpfs

def _mount(folder: Path, options: str) -> bool:
    if os.geteuid() != 0:
        return False
    result = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                            capture_output=True, timeout=20)
    return result.returncode == 0


@pytest.fixture
def tiny_tmpfs(tmp_path):
    """A real 64 KiB tmpfs (needs root and mount rights; skipped with the reason otherwise)."""
    folder = tmp_path / "tiny"
    folder.mkdir()
    if not _mount(folder, "size=64k"):
        pytest.skip("mount -t tmpfs needs root with mount rights here; the patched full-disk tests cover this")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], timeout=20)


@pytest.mark.parametrize("fmt, name", EXPORTS)
def test_real_full_disk(tiny_tmpfs, mesh, fmt, name):
    target = tiny_tmpfs / name
    with pytest.raises(ExportError, match="No space left|writing failed|disk is full"):
        write_mesh(mesh, target, fmt=fmt)
    assert_nothing_written(tiny_tmpfs, target, None)
    # The disk is usable again: nothing of the failed export holds space.
    small = block_wedge_mesh(1, 1, 1)
    write_mesh(small, tiny_tmpfs / "small.inp")
    assert (tiny_tmpfs / "small.inp").stat().st_size > 0


@pytest.fixture
def read_only_folder(tmp_path):
    """A folder no one may write in: chmod for users, a read-only tmpfs for root."""
    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "mesh.inp").write_bytes(OLD_CONTENT)
    if os.geteuid() != 0:
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)
        return
    if not _mount(folder, "size=64k"):
        pytest.skip("root ignores chmod and mount -t tmpfs is not permitted here")
    try:
        (folder / "mesh.inp").write_bytes(OLD_CONTENT)
        subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True, timeout=20)
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], timeout=20)


@pytest.mark.parametrize("fmt, name", EXPORTS)
def test_read_only_folder_is_an_export_error(read_only_folder, mesh, fmt, name):
    target = read_only_folder / name
    old = OLD_CONTENT if target.exists() else None
    with pytest.raises(ExportError, match="cannot write"):
        write_mesh(mesh, target, fmt=fmt)
    assert_nothing_written(read_only_folder, target, old)


def test_read_only_folder_through_the_cli(read_only_folder, tmp_path, capsys):
    from badinputs import plane_file

    from mesher.cli import main

    s1, s2 = plane_file(tmp_path, "a", z=0.0), plane_file(tmp_path, "b", z=4.0)
    target = read_only_folder / "mesh.inp"
    status = main(["mesh", str(s1), str(s2), "-o", str(target), "--grid", "3"])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert_nothing_written(read_only_folder, target, OLD_CONTENT)


# ----------------------------------------------------------------------------- killed during export

_EXPORT_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from synthetic import block_wedge_mesh
    from mesher.export import write_mesh
    mesh = block_wedge_mesh(250, 250, 4)  # 500,000 wedges, about 50 MB of Abaqus text
    print("writing", flush=True)
    write_mesh(mesh, {target!r})
    print("done", flush=True)
""")


@pytest.mark.parametrize("old", [None, OLD_CONTENT], ids=["new", "replace"])
def test_killed_export_leaves_no_partial_file(tmp_path, old):
    target = tmp_path / "big.inp"
    if old is not None:
        target.write_bytes(old)
    script = _EXPORT_SCRIPT.format(tests=str(Path(__file__).parent), target=str(target))
    process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "writing"
        deadline = time.monotonic() + 120
        # Wait until the temporary file holds a few MB: the kill lands mid-write.
        while time.monotonic() < deadline:
            parts = leftovers(tmp_path, target)
            if parts and parts[0].stat().st_size > 2_000_000:
                break
            assert process.poll() is None, "the export finished before it could be killed; make it bigger"
            time.sleep(0.01)
        else:
            pytest.fail("the export never started writing")
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == -signal.SIGKILL
    if old is None:
        assert not target.exists(), "a partial file is at the target"
    else:
        assert target.read_bytes() == old
    # A killed process cannot clean up: its temporary file stays, hidden (".big.*.part"),
    # never under the target's name; the next export is not disturbed by it.
    assert all(p.name.endswith(".part") for p in leftovers(tmp_path, target))
    write_mesh(block_wedge_mesh(2, 2, 1), target)
    assert target.read_text().startswith("*HEADING")


# ----------------------------------------------------------------------------- cancel

def _pair():
    s1 = height_field_surface(lambda x, y: 2 * np.sin(x / 15.0), size=60.0, n=20, name="s1")
    s2 = height_field_surface(lambda x, y: 6 + np.cos(y / 12.0), size=60.0, n=20, name="s2")
    return s1, s2


def _snapshot(result):
    mesh = result.mesh
    return ([np.array(mesh.points), np.array(mesh.wedges), np.array(mesh.cell_zone), np.array(mesh.cell_layer)]
            + [np.array(rows) for rows in mesh.face_sets.values()], repr(result.report))


def test_cancel_raises_and_the_previous_mesh_stays():
    from mesher.pipeline import Cancelled, MeshSettings, mesh_two_surfaces

    s1, s2 = _pair()
    settings = MeshSettings(grid_mm=2.0)
    previous = mesh_two_surfaces(s1, s2, settings)
    arrays, report = _snapshot(previous)
    stages = []
    with pytest.raises(Cancelled):
        mesh_two_surfaces(s1, s2, settings, progress=lambda f, s: stages.append(s), cancel=lambda: True)
    assert len(stages) == 1, "cancel must be honoured at the first check"
    # Cancel at every later check too (the n-th call of cancel() says yes).
    n_checks = len(mesh_two_surfaces(s1, s2, settings, progress=None).report["seconds"])
    for n in range(1, n_checks + 1):
        calls = []

        def cancel():
            calls.append(1)
            return len(calls) >= n

        with pytest.raises(Cancelled):
            mesh_two_surfaces(s1, s2, settings, cancel=cancel)
    after, after_report = _snapshot(previous)
    assert after_report == report
    for a, b in zip(arrays, after):
        np.testing.assert_array_equal(a, b)
    assert not previous.mesh.points.flags.writeable  # nothing could have changed it in place


def test_cancel_inside_the_build_stops_before_the_wedges(monkeypatch):
    """Cancel pressed while the repair judges the columns stops there: the wedges are never built."""
    import mesher.layout
    import mesher.pipeline
    from mesher.pipeline import Cancelled, MeshSettings, mesh_two_surfaces

    pressed, built = [], []
    judge = mesher.layout.ColumnLayout.foam_worst

    def judging(self, checked=None):
        pressed.append(True)  # the user presses Cancel while the faces are judged
        return judge(self, checked)

    extrude = mesher.pipeline.extrude_cells
    monkeypatch.setattr(mesher.layout.ColumnLayout, "foam_worst", judging)
    monkeypatch.setattr(mesher.pipeline, "extrude_cells", lambda *a, **k: built.append(True) or extrude(*a, **k))
    with pytest.raises(Cancelled):
        mesh_two_surfaces(*_pair(), MeshSettings(grid_mm=2.0), cancel=lambda: bool(pressed))
    assert pressed and not built


def test_cancel_during_the_smoothing_stops_it(monkeypatch):
    """Cancel pressed during the first smoothing iteration stops at the next one, before any wedge."""
    import mesher.pipeline
    import mesher.smooth
    from mesher.pipeline import Cancelled, MeshSettings, mesh_two_surfaces

    pressed, built, steps = [], [], []
    make = mesher.smooth._laplacian

    def counting(graph, vertical):
        laplacian = make(graph, vertical)

        def step(zz):
            steps.append(True)
            pressed.append(True)  # the user presses Cancel while the smoothing runs
            return laplacian(zz)

        return step

    extrude = mesher.pipeline.extrude_cells
    monkeypatch.setattr(mesher.smooth, "_laplacian", counting)
    monkeypatch.setattr(mesher.pipeline, "extrude_cells", lambda *a, **k: built.append(True) or extrude(*a, **k))
    with pytest.raises(Cancelled):
        mesh_two_surfaces(*_pair(), MeshSettings(grid_mm=2.0), cancel=lambda: bool(pressed))
    # One Taubin iteration (two steps), then the next iteration's checkpoint stopped it (10 would run).
    assert len(steps) == 2 and not built


def test_cancel_during_the_quality_of_a_mesh_caches_nothing():
    """The application's quality step (metrics and report) stops between blocks on Cancel, and the
    mesh keeps no half-made quality; without Cancel it is computed and cached."""
    from app.backend import MesherBackend
    from mesher.pipeline import Cancelled, MeshSettings, mesh_two_surfaces

    mesh = mesh_two_surfaces(*_pair(), MeshSettings(grid_mm=2.0)).mesh
    with pytest.raises(Cancelled):
        MesherBackend().quality(mesh, cancel=lambda: True)
    assert "quality" not in mesh.__dict__
    metrics, report = MesherBackend().quality(mesh, cancel=lambda: False)
    assert metrics["skewness"].shape == (mesh.n_cells,) and report["openfoam"]["max_skewness"] > 0
    assert mesh.quality is mesh.compute_quality()


def test_cancel_in_the_tissue_pipeline():
    from mesher.landmarks import snap_landmarks
    from mesher.pipeline import Cancelled
    from mesher.tissue import mesh_tissue, tissue_settings

    face = height_field_surface(lambda x, y: 30 * np.exp(-(x ** 2 + y ** 2) / 3000.0), size=120.0, n=24)
    xy = np.array([[0, 0], [30, 10], [-30, 10], [0, -30], [20, -20]], float)
    z = 30 * np.exp(-(xy ** 2).sum(axis=1) / 3000.0)
    landmarks = snap_landmarks(face, [f"p{i}" for i in range(5)], np.column_stack([xy, z]), [5.0] * 5)
    for n in (1, 2, 3):
        calls = []
        with pytest.raises(Cancelled):
            mesh_tissue(face, landmarks, tissue_settings(grid_mm=5.0),
                        cancel=lambda: calls.append(1) or len(calls) >= n)


# ----------------------------------------------------------------------------- GUI autosave

def test_autosave_restores_the_landmarks_after_a_crash(tmp_path):
    """The controller autosaves the document as a session through the backend;
    a crash (the process ends without saving) leaves that file, and opening it
    gives back every landmark. No window is opened."""
    from badinputs import plane_file

    from app.backend import MesherBackend
    from app.state import AppState, Document, LandmarkEntry

    face_path = plane_file(tmp_path, "face", z=0.0, size=120.0, n=24,
                           height=lambda x, y: 30 * np.exp(-(x ** 2 + y ** 2) / 3000.0))
    backend = MesherBackend()
    face = backend.read_surface(face_path)
    entries = []
    for i, triangle in enumerate((10, 300, 600, 900, 1100)):
        bary = (0.2, 0.3, 0.5)
        point = tuple(float(v) for v in np.asarray(bary) @ face.points[face.triangles[triangle]])
        entries.append(LandmarkEntry(name=f"p{i}", code=f"p{i}", depth_mm=4.0 + i, source="user",
                                     triangle=triangle, barycentric=bary, point=point))
    entries.append(LandmarkEntry(name="unplaced", code="g", depth_mm=5.5))
    autosave = tmp_path / "state" / "autosave.json"
    autosave.parent.mkdir()
    state = AppState(Document(mode="landmarks", landmarks=tuple(entries)), autosave_path=autosave)
    backend.save_session(state.autosave_path, state.document, {"surface1": face}, extra={"autosave_of": None})
    del state  # the crash: nothing else is saved
    document, surfaces, app = backend.load_session(autosave)
    restored = {lm.name: lm for lm in document.landmarks}
    for lm in entries:
        got = restored[lm.name]
        assert (got.placed, got.depth_mm) == (lm.placed, lm.depth_mm)
        if lm.placed:
            assert got.triangle == lm.triangle
            np.testing.assert_allclose(got.point, lm.point, atol=1e-9)


# ----------------------------------------------------------------------------- memory guard

@pytest.fixture(scope="module")
def niosh_pair(shared_data):
    from mesher.surface_io import read_surface

    return (read_surface(shared_data / "headforms" / "niosh_medium_20k_face.stl"),
            read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl"))


def test_memory_guard_refuses_a_micron_grid_up_front(niosh_pair):
    from mesher.pipeline import MeshSettings, mesh_two_surfaces

    with time_limit(30), pytest.raises(ParameterError, match=r"\d+(\.\d+)? GiB") as caught:
        mesh_two_surfaces(*niosh_pair, MeshSettings(grid_mm=0.001))
    assert "available" in str(caught.value)


def test_memory_guard_refuses_a_thousand_layers_on_a_fine_grid():
    from mesher.levels import UniformCount
    from mesher.pipeline import MeshSettings, mesh_two_surfaces

    s1, s2 = plane_surface(0.0, 100.0, 4), plane_surface(10.0, 100.0, 4)
    # 0.2 mm over 100 x 100 mm: 500,000 base triangles x 1000 layers x 400 B = 200 GB.
    with time_limit(60), pytest.raises(ParameterError, match=r"GiB"):
        mesh_two_surfaces(s1, s2, MeshSettings(grid_mm=0.2, layers=UniformCount(1000)))


def test_memory_guard_through_the_cli(shared_data, tmp_path, capsys):
    from mesher.cli import main

    target = tmp_path / "out.vtu"
    with time_limit(60):
        status = main(["mesh", str(shared_data / "headforms" / "niosh_medium_20k_face.stl"),
                       str(shared_data / "respirators" / "invert_m_on_niosh_medium.stl"),
                       "-o", str(target), "--grid", "0.001"])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert "GiB" in err and not target.exists()


def test_memory_estimate_is_stated_in_gib():
    from mesher.resources import available_memory_bytes, check_memory

    available = available_memory_bytes()
    with pytest.raises(ParameterError) as caught:
        check_memory(2 * available, "a test request")
    assert f"{2 * available / 1024 ** 3:.1f} GiB" in str(caught.value)
    check_memory(0.5 * available, "a request that fits")  # no error


@pytest.mark.parametrize("preset, expected", [(None, "False"), ("1", "True")])
def test_small_pages_before_numpy_unless_the_user_chose(preset, expected):
    """The command line turns numpy's huge-page advice off; a user's own setting wins."""
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    if preset is not None:
        env["NUMPY_MADVISE_HUGEPAGE"] = preset
    code = ("from mesher.resources import prefer_small_pages; prefer_small_pages(); import numpy; "
            "print(numpy._core.multiarray._get_madvise_hugepage())")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == expected


def test_small_pages_after_numpy_uses_the_switch():
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    code = ("import numpy; assert numpy._core.multiarray._get_madvise_hugepage(); "
            "from mesher.resources import prefer_small_pages; prefer_small_pages(); "
            "print(numpy._core.multiarray._get_madvise_hugepage())")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
