"""Independent judges: programs no one here wrote, run on files pentamesh writes.

- :func:`checkmesh`: OpenFOAM's ``gmshToFoam`` / ``fluent3DMeshToFoam`` then
  ``checkMesh`` (topology, negative volumes, skewness, non-orthogonality).
- :func:`run_calculix`: CalculiX ``ccx`` on an Abaqus ``.inp`` of C3D6 wedges
  (an inverted wedge stops it with ``nonpositive jacobian``).
- :func:`vtk_read_volumes`: VTK's own reader and cell-size filter on a ``.vtu``;
  :func:`vtk_clip_volume` and :func:`vtk_cut_cell_data` clip and slice it.
- :func:`vtk93_cell_sizes` (and ``vtk93_*`` beside the others): the same under
  VTK 9.3.1, the old linear-wedge order, in the environment ``.judges/vtk93``.

A missing program skips the test that needs it, with the reason (the program
and how to install it), on a machine without the judges (``pip install .``
alone, Windows, macOS). Where judges are required (``CI`` or
``PENTAMESH_REQUIRE_JUDGES`` set, as ``.ci/run`` does) a missing program
raises :class:`JudgeUnavailable` instead, so the test fails and never skips.
``scripts/install.sh`` installs them all.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Where Debian's openfoam package keeps its etc folder.
FOAM_ETC = "/usr/share/openfoam/etc"

#: Seconds any judge program may run before it counts as failed.
JUDGE_TIMEOUT_S = 300

_NUMBER = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|inf)"

CONVERTERS = ("gmshToFoam", "fluent3DMeshToFoam")


class JudgeUnavailable(RuntimeError):
    """A judge program is not installed (run scripts/install.sh)."""


def judges_required() -> bool:
    """True where a missing judge must fail the test (CI, or ``PENTAMESH_REQUIRE_JUDGES=1``)."""
    return any(os.environ.get(name, "").lower() not in ("", "0", "false") for name in ("CI", "PENTAMESH_REQUIRE_JUDGES"))


def unavailable(reason: str):
    """Raise :class:`JudgeUnavailable` where judges are required, else skip the test with ``reason``."""
    if judges_required():
        raise JudgeUnavailable(reason)
    import pytest

    pytest.skip(f"judge not installed: {reason}")


def _require(program: str) -> str:
    found = shutil.which(program)
    if found is None:
        unavailable(f"{program} is not installed (PATH={os.environ.get('PATH', '')}); run scripts/install.sh")
    return found


# --------------------------------------------------------------------------- OpenFOAM

_CONTROL_DICT = """\
FoamFile { version 2.0; format ascii; class dictionary; location "system"; object controlDict; }
application     checkMesh;
startFrom       startTime;
startTime       0;
stopAt          endTime;
endTime         1;
deltaT          1;
writeControl    timeStep;
writeInterval   1;
writeFormat     ascii;
writePrecision  10;
"""

_FV_SCHEMES = """\
FoamFile { version 2.0; format ascii; class dictionary; location "system"; object fvSchemes; }
ddtSchemes           { default steadyState; }
gradSchemes          { default Gauss linear; }
divSchemes           { default none; }
laplacianSchemes     { default Gauss linear corrected; }
interpolationSchemes { default linear; }
snGradSchemes        { default corrected; }
"""

_FV_SOLUTION = """\
FoamFile { version 2.0; format ascii; class dictionary; location "system"; object fvSolution; }
solvers { }
"""


@dataclass(frozen=True)
class CheckMeshResult:
    """What OpenFOAM's converter and ``checkMesh`` said about a mesh.

    Attributes
    ----------
    ok : bool
        ``checkMesh`` printed ``Mesh OK.`` (and the converter succeeded).
    failed_checks : int
        From ``Failed N mesh checks.``; 0 when OK; -1 when the converter or
        ``checkMesh`` itself failed.
    text : str
        The converter's output followed by checkMesh's full output.
    patches : dict of str to int
        Boundary patch name -> number of faces (empty patches left out).
    cell_zones : list of str
        Cell zone names, if any.
    n_cells : int
    max_skewness, max_non_orthogonality, max_aspect_ratio : float
        NaN when not printed.
    min_volume : float
        Smallest cell volume (mesh units^3), NaN when not printed.
    """

    ok: bool
    failed_checks: int
    text: str
    patches: dict = field(default_factory=dict)
    cell_zones: list = field(default_factory=list)
    n_cells: int = 0
    max_skewness: float = float("nan")
    max_non_orthogonality: float = float("nan")
    max_aspect_ratio: float = float("nan")
    min_volume: float = float("nan")


def foam_available() -> bool:
    """True if the OpenFOAM converters, ``checkMesh`` and its etc folder are installed."""
    programs = (*CONVERTERS, "checkMesh")
    return all(shutil.which(p) for p in programs) and Path(FOAM_ETC, "controlDict").is_file()


def foam_environment() -> dict:
    """The environment OpenFOAM's Debian binaries need to find their etc files.

    ``FOAM_ETC`` alone is not enough for the v1912 binaries: they look for
    ``$WM_PROJECT_DIR/etc/controlDict``, so both are set.
    """
    env = dict(os.environ)
    env["FOAM_ETC"] = FOAM_ETC
    env["WM_PROJECT_DIR"] = str(Path(FOAM_ETC).parent)
    env.setdefault("FOAM_SIGFPE", "false")
    return env


def make_foam_case(workdir) -> Path:
    """Write a minimal OpenFOAM case (``system/`` with three dictionaries) in ``workdir``."""
    case = Path(workdir)
    (case / "system").mkdir(parents=True, exist_ok=True)
    (case / "system" / "controlDict").write_text(_CONTROL_DICT)
    (case / "system" / "fvSchemes").write_text(_FV_SCHEMES)
    (case / "system" / "fvSolution").write_text(_FV_SOLUTION)
    return case


def _run(args, cwd, env=None, timeout=JUDGE_TIMEOUT_S) -> tuple[int, str]:
    """Run a program; return (exit status, stdout + stderr). A timeout is status -9."""
    try:
        done = subprocess.run(
            args, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, text=True, errors="replace", timeout=timeout,
        )
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout or b""
        out = out.decode(errors="replace") if isinstance(out, bytes) else out
        return -9, out + f"\n[judge] {args[0]} timed out after {timeout} s\n"
    return done.returncode, done.stdout


def _float(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    return float(match.group(1)) if match else float("nan")


def _table(text: str, heading: str) -> list[list[str]]:
    """Rows (split on whitespace) of the table that follows ``heading`` up to a blank line."""
    start = text.find(heading)
    if start < 0:
        return []
    rows = []
    for line in text[start:].splitlines()[1:]:
        if not line.strip():
            break
        rows.append(line.split())
    return rows


def parse_checkmesh(text: str) -> dict:
    """The fields of :class:`CheckMeshResult` (except ``text``) from checkMesh output."""
    ok = "Mesh OK." in text
    failed = re.search(r"Failed\s+(\d+)\s+mesh\s+checks", text)
    failed_checks = 0 if ok else (int(failed.group(1)) if failed else -1)
    patches = {}
    for row in _table(text, "Checking patch topology"):
        if len(row) >= 3 and row[0] != "Patch" and row[1].isdigit():
            patches[row[0]] = int(row[1])
    zones = []
    for row in _table(text, "Checking basic cellZone addressing"):
        if len(row) >= 2 and row[0] != "CellZone" and row[1].isdigit():
            zones.append(row[0])
    cells = re.search(r"^\s*cells:\s+(\d+)", text, re.MULTILINE)
    return dict(
        ok=ok,
        failed_checks=failed_checks,
        patches=patches,
        cell_zones=zones,
        n_cells=int(cells.group(1)) if cells else 0,
        max_skewness=_float(r"Max skewness = " + _NUMBER, text),
        max_non_orthogonality=_float(r"non-orthogonality Max: " + _NUMBER, text),
        max_aspect_ratio=_float(r"Max aspect ratio(?: =|:) " + _NUMBER, text),
        min_volume=_float(r"Min(?:imum negative)? volume(?: =|:) " + _NUMBER, text),
    )


def checkmesh(mesh_file, converter: str, workdir, all_geometry: bool = False,
              keep_orientation: bool = True, timeout: float = JUDGE_TIMEOUT_S) -> CheckMeshResult:
    """Convert a mesh to OpenFOAM and run ``checkMesh`` on it.

    Parameters
    ----------
    mesh_file : str or Path
        Gmsh 2.2 ASCII ``.msh`` for ``gmshToFoam``, Fluent ``.msh`` for
        ``fluent3DMeshToFoam``.
    converter : {"gmshToFoam", "fluent3DMeshToFoam"}
    workdir : str or Path
        A folder for the case (created; reuse a fresh one per call).
    all_geometry : bool
        Pass ``-allGeometry`` to checkMesh.
    keep_orientation : bool
        Pass ``-keepOrientation`` to gmshToFoam, so that it judges the cells as
        written instead of silently re-orienting inverted prisms.
    timeout : float
        Seconds for each program.

    Returns
    -------
    CheckMeshResult

    Raises
    ------
    JudgeUnavailable
        The converter or checkMesh is not installed.
    """
    if converter not in CONVERTERS:
        raise ValueError(f"converter {converter!r}; expected one of {CONVERTERS}")
    convert = _require(converter)
    check = _require("checkMesh")
    if not Path(FOAM_ETC, "controlDict").is_file():
        unavailable(f"{FOAM_ETC}/controlDict is missing; install the Debian package openfoam")
    mesh_file = Path(mesh_file).resolve()
    case = make_foam_case(Path(workdir).resolve())
    env = foam_environment()
    args = [convert, str(mesh_file), "-case", str(case)]
    if converter == "gmshToFoam" and keep_orientation:
        args.append("-keepOrientation")
    status, convert_text = _run(args, case, env, timeout)
    header = f"[judge] {' '.join(args)} -> exit {status}\n"
    if status != 0 or not (case / "constant" / "polyMesh" / "faces").exists():
        return CheckMeshResult(ok=False, failed_checks=-1, text=header + convert_text)
    check_args = [check, "-case", str(case)] + (["-allGeometry"] if all_geometry else [])
    status, check_text = _run(check_args, case, env, timeout)
    text = header + convert_text + f"\n[judge] {' '.join(check_args)} -> exit {status}\n" + check_text
    fields = parse_checkmesh(check_text)
    if status != 0:
        fields.update(ok=False, failed_checks=-1)
    return CheckMeshResult(text=text, **fields)


# --------------------------------------------------------------------------- CalculiX

#: Material of the CalculiX judge: soft tissue in mm-N-MPa units.
SOFT_TISSUE_MATERIAL = """\
*MATERIAL, NAME=SOFT
*ELASTIC
0.1, 0.45
*SOLID SECTION, ELSET=EALL, MATERIAL=SOFT
"""


@dataclass(frozen=True)
class CalculixResult:
    """What ``ccx`` said about a static step.

    Attributes
    ----------
    ok : bool
        ``Job finished``, exit status 0, no ``*ERROR`` and no nonpositive jacobian.
    text : str
        ccx's output (and the tail of the input it ran, after a marker line).
    warnings : list of str
        Lines that start with ``*WARNING``.
    displacements : (n, 3) float64 or None
        Nodal displacements (mm) from the ``.dat`` file, in node order, if the
        step printed them (``*NODE PRINT, NSET=NALL`` / ``U``).
    node_ids : (n,) int64 or None
        The node numbers of the rows of ``displacements``.
    """

    ok: bool
    text: str
    warnings: list = field(default_factory=list)
    displacements: np.ndarray | None = None
    node_ids: np.ndarray | None = None


def static_step(fixed_nset: str = "A", pressure: tuple | None = None,
                cload: tuple | None = None, print_nset: str = "NALL") -> str:
    """The text of a standard static step.

    Parameters
    ----------
    fixed_nset : str
        Node set held in all three directions (``*BOUNDARY`` 1 to 3).
    pressure : (surface_name, magnitude_MPa), optional
        A ``*DLOAD`` pressure on an element ``*SURFACE`` (positive pushes in).
    cload : (nset_or_node, dof, force_N), optional
        A ``*CLOAD`` on a node set or node.
    print_nset : str
        Node set whose displacements go to the ``.dat`` file.

    Returns
    -------
    str
    """
    lines = ["*STEP", "*STATIC", "*BOUNDARY", f"{fixed_nset}, 1, 3"]
    if pressure is not None:
        lines += ["*DLOAD", f"{pressure[0]}, P, {pressure[1]:.9g}"]
    if cload is not None:
        lines += ["*CLOAD", f"{cload[0]}, {int(cload[1])}, {cload[2]:.9g}"]
    lines += [f"*NODE PRINT, NSET={print_nset}", "U", "*NODE FILE", "U", "*END STEP"]
    return "\n".join(lines) + "\n"


def _parse_dat_displacements(text: str):
    """Node ids and (n, 3) displacements of the last displacement block of a .dat file."""
    blocks = re.split(r"displacements \(vx,vy,vz\)[^\n]*\n", text)
    if len(blocks) < 2:
        return None, None
    rows = []
    for line in blocks[-1].splitlines():
        parts = line.split()
        if not parts:
            if rows:
                break
            continue
        if len(parts) != 4 or not parts[0].isdigit():
            break
        rows.append(parts)
    if not rows:
        return None, None
    table = np.array(rows, dtype=float)
    return table[:, 0].astype(np.int64), table[:, 1:]


def run_calculix(inp_file, workdir, step_text: str | None = None, material: str = SOFT_TISSUE_MATERIAL,
                 timeout: float = JUDGE_TIMEOUT_S) -> CalculixResult:
    """Run ``ccx`` on a mesh ``.inp`` with a material and a static step appended.

    Parameters
    ----------
    inp_file : str or Path
        An Abaqus input with ``*NODE``, ``*ELEMENT, TYPE=C3D6, ELSET=EALL`` and
        the sets the step refers to. It is copied, not changed.
    workdir : str or Path
        Folder for the job (``job.inp``, ``job.dat``, ...).
    step_text : str, optional
        A step appended after ``material``; build one with :func:`static_step`.
        If None, the input is run as it is (it must hold its own material
        and step).
    material : str
        Material and ``*SOLID SECTION`` cards appended before the step
        (ignored when ``step_text`` is None).

    Returns
    -------
    CalculixResult

    Raises
    ------
    JudgeUnavailable
        ``ccx`` is not installed.
    """
    ccx = _require("ccx")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    deck = Path(inp_file).read_text()
    if step_text is not None:
        deck = deck.rstrip("\n") + "\n" + material + step_text
    (workdir / "job.inp").write_text(deck)
    env = dict(os.environ, OMP_NUM_THREADS="1", CCX_NPROC_STIFFNESS="1")
    status, text = _run([ccx, "-i", "job"], workdir, env, timeout)
    lowered = text.lower()
    dat = workdir / "job.dat"
    dat_text = dat.read_text(errors="replace") if dat.exists() else ""
    ok = (
        status == 0
        and "job finished" in lowered
        and "*error" not in lowered
        and "nonpositive jacobian" not in lowered
        and "*error" not in dat_text.lower()
    )
    warnings = [line.strip() for line in text.splitlines() if line.strip().upper().startswith("*WARNING")]
    node_ids, displacements = _parse_dat_displacements(dat_text)
    return CalculixResult(
        ok=ok,
        text=f"[judge] ccx -i job -> exit {status}\n" + text,
        warnings=warnings,
        displacements=displacements,
        node_ids=node_ids,
    )


# --------------------------------------------------------------------------- VTK

def _vtk_grid(path):
    """A ``.vtu`` read by VTK's own XML reader (the vtkUnstructuredGrid)."""
    try:
        from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
    except ImportError as exc:  # pragma: no cover - CI installs vtk
        unavailable(f"the vtk Python package is not installed ({exc})")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(path)
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def vtk_read_volumes(path) -> np.ndarray:
    """Cell volumes of a ``.vtu`` as VTK itself computes them (signed).

    VTK's reader and ``vtkCellSizeFilter`` know nothing of meshio or
    pentamesh, so a wrong wedge node order shows up here as negative volumes
    (as it would in ParaView).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    (k,) float64
        One volume per cell (file units^3); 0 for cells without volume.

    Raises
    ------
    JudgeUnavailable
        The ``vtk`` Python package is not installed.
    FileNotFoundError
    """
    grid = _vtk_grid(path)
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkFiltersVerdict import vtkCellSizeFilter

    if grid is None or grid.GetNumberOfCells() == 0:
        return np.zeros(0)
    sizes = vtkCellSizeFilter()
    sizes.SetInputData(grid)
    sizes.ComputeVertexCountOff()
    sizes.ComputeLengthOff()
    sizes.ComputeAreaOff()
    sizes.ComputeVolumeOn()
    sizes.Update()
    return np.asarray(vtk_to_numpy(sizes.GetOutput().GetCellData().GetArray("Volume")), dtype=np.float64)


def vtk_cell_types(path) -> np.ndarray:
    """(k,) int: VTK cell type of each cell of a ``.vtu`` (13 = VTK_WEDGE)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    return np.asarray(vtk_to_numpy(_vtk_grid(path).GetCellTypesArray()))


def _vtk_cut_output(path, origin, normal, table_based: bool, slice_: bool, keep_cell_data: bool):
    """A ``.vtu`` read by VTK and clipped (or sliced) by a plane; the filter's output."""
    grid = _vtk_grid(path)
    from vtkmodules.vtkCommonDataModel import vtkPlane
    from vtkmodules.vtkFiltersCore import vtkCutter
    from vtkmodules.vtkFiltersGeneral import vtkClipDataSet, vtkTableBasedClipDataSet

    if not keep_cell_data:
        grid.GetCellData().Initialize()
    plane = vtkPlane()
    plane.SetOrigin(*map(float, origin))
    plane.SetNormal(*map(float, normal))
    if slice_:
        cut = vtkCutter()
        cut.SetCutFunction(plane)
    else:
        cut = vtkTableBasedClipDataSet() if table_based else vtkClipDataSet()
        cut.SetClipFunction(plane)
    cut.SetInputData(grid)
    cut.Update()
    return cut.GetOutput()


def vtk_clip_volume(path, origin, normal, table_based: bool = False) -> float:
    """Signed volume VTK gives the part of a ``.vtu`` on the side a plane's normal points to.

    The file is clipped with ``vtkClipDataSet`` (or ``vtkTableBasedClipDataSet``,
    as ParaView's Clip) and the pieces' volumes summed with ``vtkCellSizeFilter``:
    a clip that keeps the geometry but turns the pieces inside out gives a
    negative sum. The cell data is dropped first: VTK reads it out of bounds
    when it clips Lagrange cells, and VTK 9.3 can crash doing so (see
    :mod:`mesher.export.meshio_formats`); this judge is about the geometry.

    Parameters
    ----------
    path : str or Path
    origin : (3,) float
        A point of the plane (file units, mm for pentamesh).
    normal : (3,) float
        The plane's normal; the part it points into is kept.
    table_based : bool
        Use ``vtkTableBasedClipDataSet`` instead of ``vtkClipDataSet``.

    Returns
    -------
    float
        Sum of the signed volumes of the kept cells (file units^3).

    Raises
    ------
    JudgeUnavailable
        The ``vtk`` Python package is not installed (where judges are required).
    FileNotFoundError
    """
    out = _vtk_cut_output(path, origin, normal, table_based, False, keep_cell_data=False)
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkFiltersVerdict import vtkCellSizeFilter

    sizes = vtkCellSizeFilter()
    sizes.SetInputData(out)
    sizes.ComputeVertexCountOff()
    sizes.ComputeLengthOff()
    sizes.ComputeAreaOff()
    sizes.Update()
    volume = sizes.GetOutput().GetCellData().GetArray("Volume")
    return float(vtk_to_numpy(volume).sum()) if volume is not None else 0.0


def vtk_cut_cell_data(path, origin, normal, name: str, slice_: bool = False) -> np.ndarray:
    """One cell data array on the pieces of a ``.vtu`` clipped or sliced by a plane.

    ``vtkTableBasedClipDataSet`` is what ParaView's Clip runs, ``vtkCutter``
    what its Slice runs; every piece should carry the value of the cell it
    was cut from.

    Parameters
    ----------
    path : str or Path
    origin, normal : (3,) float
        The plane, as for :func:`vtk_clip_volume`.
    name : str
        A cell data array of the file.
    slice_ : bool
        Slice (``vtkCutter``: polygons) instead of clip.

    Returns
    -------
    (j,) array
        The array's values on the ``j`` pieces.
    """
    out = _vtk_cut_output(path, origin, normal, True, bool(slice_), keep_cell_data=True)
    from vtkmodules.util.numpy_support import vtk_to_numpy

    array = out.GetCellData().GetArray(name)
    if array is None:
        raise KeyError(f"{path}: the cut output has no cell data {name!r}")
    return np.asarray(vtk_to_numpy(array)).copy()


def vtk_field_data(path) -> dict:
    """The field data of a ``.vtu`` as VTK's reader sees it: name -> (j,) array."""
    grid = _vtk_grid(path)
    from vtkmodules.util.numpy_support import vtk_to_numpy

    fields = grid.GetFieldData()
    arrays = (fields.GetAbstractArray(i) for i in range(fields.GetNumberOfArrays()))
    return {a.GetName(): np.asarray(vtk_to_numpy(a)) for a in arrays if hasattr(a, "GetNumberOfComponents")}


# --------------------------------------------------------------------------- VTK 9.3 (older ParaView)

#: Python of the second virtual environment that holds VTK 9.3.1 (and numpy < 2):
#: the linear wedge's node order of VTK <= 9.6, i.e. of ParaView up to 6.1.
VTK93_PYTHON = Path(__file__).resolve().parents[1] / ".judges" / "vtk93" / "bin" / "python"

#: The functions of this module that :func:`_vtk93` may run in that environment.
_VTK93_FUNCTIONS = ("vtk_read_volumes", "vtk_clip_volume", "vtk_cut_cell_data", "vtk_field_data")


def _vtk93(function: str, path, *args, timeout: float = JUDGE_TIMEOUT_S):
    """Run one VTK function of this module under VTK 9.3.1 (a subprocess) and return its result.

    The subprocess runs this very file (``python judges.py FUNCTION PATH OUT.npz
    ARGS_JSON``), so VTK 9.3 and the VTK of the test process run the same code.
    """
    import json
    import tempfile

    if function not in _VTK93_FUNCTIONS:
        raise ValueError(f"function {function!r}; expected one of {_VTK93_FUNCTIONS}")
    if not VTK93_PYTHON.is_file():
        unavailable(f"{VTK93_PYTHON} is missing; expected a virtual environment with vtk==9.3.1 and numpy<2 "
                    "(run scripts/install.sh)")
    path = Path(path).resolve()
    if not path.is_file():
        raise FileNotFoundError(path)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder, "result.npz")
        argv = [str(VTK93_PYTHON), str(Path(__file__).resolve()), function, str(path), str(out), json.dumps(args)]
        status, text = _run(argv, folder, dict(os.environ, PYTHONPATH=""), timeout)
        if status != 0 or not out.is_file():
            raise RuntimeError(f"[judge] VTK 9.3 {function}({path}) -> exit {status}\n{text[-3000:]}")
        with np.load(out, allow_pickle=False) as saved:
            version = str(saved["vtk_version"])
            if not version.startswith("9.3."):
                unavailable(f"{VTK93_PYTHON} has VTK {version}; expected 9.3.x (run scripts/install.sh)")
            if function == "vtk_field_data":
                return {key[len("field:"):]: saved[key] for key in saved.files if key.startswith("field:")}
            return saved["result"]


def vtk93_cell_sizes(path) -> np.ndarray:
    """Like :func:`vtk_read_volumes`, but as VTK 9.3.1 computes them (old linear-wedge order).

    Returns
    -------
    (k,) float64
        Signed cell volumes (file units^3).

    Raises
    ------
    JudgeUnavailable
        ``.judges/vtk93`` is missing or holds another VTK, where judges are
        required (elsewhere the test is skipped with the reason).
    """
    return np.asarray(_vtk93("vtk_read_volumes", path), dtype=np.float64)


def vtk93_clip_volume(path, origin, normal, table_based: bool = False) -> float:
    """Like :func:`vtk_clip_volume`, under VTK 9.3.1."""
    return float(_vtk93("vtk_clip_volume", path, [float(v) for v in origin], [float(v) for v in normal],
                        bool(table_based)))


def vtk93_cut_cell_data(path, origin, normal, name: str, slice_: bool = False) -> np.ndarray:
    """Like :func:`vtk_cut_cell_data`, under VTK 9.3.1."""
    return np.asarray(_vtk93("vtk_cut_cell_data", path, [float(v) for v in origin], [float(v) for v in normal],
                             str(name), bool(slice_)))


def vtk93_field_data(path) -> dict:
    """Like :func:`vtk_field_data`, under VTK 9.3.1."""
    return _vtk93("vtk_field_data", path)


if __name__ == "__main__":
    # The VTK 9.3 subprocess of _vtk93: FUNCTION PATH OUT.npz ARGS_JSON.
    import json
    import sys

    from vtkmodules.vtkCommonCore import vtkVersion

    name, source, target, extra = sys.argv[1:5]
    if name not in _VTK93_FUNCTIONS:
        sys.exit(f"unknown function {name!r}; expected one of {_VTK93_FUNCTIONS}")
    value = globals()[name](source, *json.loads(extra))
    if isinstance(value, dict):
        np.savez(target, vtk_version=vtkVersion.GetVTKVersion(), **{f"field:{k}": v for k, v in value.items()})
    else:
        np.savez(target, vtk_version=vtkVersion.GetVTKVersion(), result=np.asarray(value))
