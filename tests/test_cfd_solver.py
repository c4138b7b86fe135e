"""A short OpenFOAM run on the three-zone CFD mesh: the solver is the judge.

The NIOSH head with the Invert mask at a coarse grid (8 mm, 4 mm under the
mask) is written as Fluent, converted with ``fluent3DMeshToFoam`` and solved
with ``potentialFoam`` (air coming in through the exterior plane, leaving
through the lateral sides, the headform a wall; the respirator's faces are
interior faces, so the flow passes the medium as it would a porous zone
without its resistance). The run must finish without a FOAM error and give a
finite velocity field.
"""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from judges import JUDGE_TIMEOUT_S, foam_environment, make_foam_case, unavailable

from mesher.export import write_mesh
from mesher.settings import CfdSettings
from mesher.stack import mesh_cfd
from mesher.surface_io import read_surface

HEADER = "FoamFile {{ version 2.0; format ascii; class {cls}; location \"{loc}\"; object {obj}; }}\n"

FV_SCHEMES = HEADER.format(cls="dictionary", loc="system", obj="fvSchemes") + """\
ddtSchemes           { default steadyState; }
gradSchemes          { default Gauss linear; }
divSchemes           { default none; div(phi,U) bounded Gauss linearUpwind grad(U); div(div(phi,U)) Gauss linear; }
laplacianSchemes     { default Gauss linear limited corrected 0.5; }
interpolationSchemes { default linear; }
snGradSchemes        { default limited corrected 0.5; }
"""

FV_SOLUTION = HEADER.format(cls="dictionary", loc="system", obj="fvSolution") + """\
solvers
{
    Phi { solver GAMG; smoother DIC; tolerance 1e-06; relTol 0.01; }
    p   { solver GAMG; smoother DIC; tolerance 1e-06; relTol 0.01; }
}
potentialFlow { nNonOrthogonalCorrectors 3; }
"""

CONTROL_DICT = HEADER.format(cls="dictionary", loc="system", obj="controlDict") + """\
application potentialFoam; startFrom startTime; startTime 0; stopAt endTime; endTime 1; deltaT 1;
writeControl timeStep; writeInterval 1; writeFormat ascii; writePrecision 8;
"""

#: Boundary conditions per patch: (U, p).
BOUNDARY = {
    "headform": ("type noSlip;", "type zeroGradient;"),
    "cut": ("type noSlip;", "type zeroGradient;"),
    "exterior": ("type fixedValue; value uniform (0 0 -1);", "type zeroGradient;"),
    "lateral": ("type zeroGradient;", "type fixedValue; value uniform 0;"),
}


def _field(name: str, cls: str, dims: str, internal: str, patches) -> str:
    index = 0 if name == "U" else 1
    body = "".join(f"    {patch} {{ {BOUNDARY[patch][index]} }}\n" for patch in patches)
    return (HEADER.format(cls=cls, loc="0", obj=name) + f"dimensions {dims};\ninternalField uniform {internal};\n"
            + "boundaryField\n{\n" + body + "}\n")


def _run(args, case):
    done = subprocess.run(args, cwd=case, env=foam_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          stdin=subprocess.DEVNULL, text=True, errors="replace", timeout=JUDGE_TIMEOUT_S)
    return done.returncode, done.stdout


def _patch_names(case) -> list[str]:
    text = (case / "constant" / "polyMesh" / "boundary").read_text()
    body = text[text.index("(", text.index("FoamFile") + 10):]
    return re.findall(r"^\s*([A-Za-z_][\w.\-]*)\s*\n\s*\{", body, re.M)


@pytest.fixture(scope="module")
def converted_case(shared_data, tmp_path_factory):
    for program in ("fluent3DMeshToFoam", "potentialFoam"):
        if shutil.which(program) is None:
            unavailable(f"{program} is not installed; run scripts/install.sh")
    head = read_surface(shared_data / "headforms" / "niosh_medium_20k.stl")
    mask = read_surface(shared_data / "respirators" / "invert_m_on_niosh_medium.stl")
    mesh = mesh_cfd(head, mask, CfdSettings(grid_mm=8.0, refine_mm=4.0)).mesh
    case = make_foam_case(tmp_path_factory.mktemp("cfd_case"))
    msh = case / "mesh.msh"
    write_mesh(mesh, msh, "fluent")
    status, text = _run(["fluent3DMeshToFoam", str(msh), "-case", str(case)], case)
    assert status == 0, text[-3000:]
    return case, mesh, text


def test_fluent_zones_reach_openfoam(converted_case):
    case, mesh, text = converted_case
    patches = _patch_names(case)
    assert {"headform", "exterior", "lateral"} <= set(patches)
    zones = (case / "constant" / "polyMesh" / "cellZones").read_text()
    for name in ("deadspace", "medium", "outside"):
        assert name in zones
    # The respirator's interior face zones arrive as face zones, not as patches.
    face_zones = (case / "constant" / "polyMesh" / "faceZones").read_text()
    assert "respirator_inner" in face_zones and "respirator_outer" in face_zones
    assert "respirator_inner" not in patches


def test_potential_foam_runs(converted_case):
    case, mesh, _ = converted_case
    patches = _patch_names(case)
    (case / "system" / "fvSchemes").write_text(FV_SCHEMES)
    (case / "system" / "fvSolution").write_text(FV_SOLUTION)
    (case / "system" / "controlDict").write_text(CONTROL_DICT)
    zero = case / "0"
    zero.mkdir(exist_ok=True)
    (zero / "U").write_text(_field("U", "volVectorField", "[0 1 -1 0 0 0 0]", "(0 0 0)", patches))
    (zero / "p").write_text(_field("p", "volScalarField", "[0 2 -2 0 0 0 0]", "0", patches))
    status, text = _run(["potentialFoam", "-case", str(case), "-writep"], case)
    assert status == 0 and "FOAM FATAL" not in text, text[-4000:]
    assert "End" in text
    # potentialFoam writes the potential-flow velocity over the initial time.
    u_text = (case / "0" / "U").read_text()
    values = re.search(r"internalField\s+nonuniform\s+List<vector>\s*\n?(\d+)\s*\n?\(", u_text)
    assert values is not None and int(values.group(1)) == mesh.n_cells
    rows = re.findall(r"\(([-+0-9.eE]+) ([-+0-9.eE]+) ([-+0-9.eE]+)\)", u_text[values.end():values.end() + 80 * mesh.n_cells])
    u = np.array(rows[:mesh.n_cells], dtype=float)
    assert len(u) == mesh.n_cells and np.isfinite(u).all()
    # Air comes in along -z: the mean vertical velocity is negative and of the inlet's order.
    assert -5.0 < u[:, 2].mean() < 0.0
