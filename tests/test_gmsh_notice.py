"""A ``.msh`` written without ``--format`` is Gmsh 4.1, which OpenFOAM v1912's
``gmshToFoam`` turns into negative cells: the commands say so in their summary."""

from __future__ import annotations

import argparse

import pytest

from synthetic import block_wedge_mesh, plane_surface

from mesher.cli import main
from mesher.commands._common import export_with_report
from mesher.surface_io import write_surface

NOTICE = "for OpenFOAM's gmshToFoam write --format gmsh22"


@pytest.fixture
def planes(tmp_path):
    """Two parallel 20 mm squares 3 mm apart."""
    s1, s2 = tmp_path / "low.obj", tmp_path / "high.obj"
    write_surface(plane_surface(0.0, size=20.0, n=4), s1)
    write_surface(plane_surface(3.0, size=20.0, n=4), s2)
    return s1, s2


def notice_lines(out: str) -> list[str]:
    return [line for line in out.splitlines() if NOTICE in line]


def test_mesh_to_msh_without_format_names_gmsh41_and_gmsh22(tmp_path, capsys, planes):
    def run(name, *extra):
        argv = ["mesh", str(planes[0]), str(planes[1]), "-o", str(tmp_path / name), "--grid", "2", *extra]
        assert main(argv) == 0
        return capsys.readouterr().out

    out = run("m.msh")
    lines = notice_lines(out)
    assert len(lines) == 1, out
    assert "Gmsh MSH 4.1" in lines[0]
    assert (tmp_path / "m.msh").read_text().startswith("$MeshFormat\n4.1 ")
    # Not when the user named the format, nor for other extensions.
    for name, extra in (("a.msh", ["--format", "gmsh"]), ("b.msh", ["--format", "gmsh22"]), ("c.vtu", [])):
        assert notice_lines(run(name, *extra)) == [], (name, extra)


def test_every_command_that_exports_through_export_with_report_prints_it(tmp_path, capsys):
    """mesh, tissue and cfd all write through export_with_report: the one place of the notice."""
    args = argparse.Namespace(output=str(tmp_path / "b.msh"), format=None, force=False, report=None)
    written, _ = export_with_report(block_wedge_mesh(), {"seconds": {}}, args)
    assert written.name == "gmsh"
    assert len(notice_lines(capsys.readouterr().out)) == 1


def test_convert_to_msh_without_format_says_it_too(tmp_path, capsys, planes):
    assert main(["mesh", str(planes[0]), str(planes[1]), "-o", str(tmp_path / "m.vtu"), "--grid", "2"]) == 0
    capsys.readouterr()
    assert main(["convert", str(tmp_path / "m.vtu"), str(tmp_path / "m.msh")]) == 0
    assert len(notice_lines(capsys.readouterr().out)) == 1
    assert main(["convert", str(tmp_path / "m.vtu"), str(tmp_path / "m22.msh"), "--format", "gmsh22"]) == 0
    assert notice_lines(capsys.readouterr().out) == []
