"""FEBio ``.feb`` (XML, ``febio_spec`` version 4.0): a complete model skeleton.

Written after FEBio's own reader of the 4.0 format (FEBioXML/FEBioMeshSection4
and FEBioMeshDomainsSection4 in febiosoftware/FEBio) and the FEBio user manual:

.. code-block:: xml

    <febio_spec version="4.0">
      <Module type="solid"/>
      <Control> analysis, time_steps, step_size, solver </Control>
      <Material> one neo-Hookean placeholder material per zone, named "<zone>_material" </Material>
      <Mesh>
        <Nodes name="pentamesh"> <node id="1">x,y,z</node> ... </Nodes>
        <Elements type="penta6" name="<zone>"> <elem id="1">n1,...,n6</elem> ... </Elements>
        <NodeSet name="<set>">1,2,3,...</NodeSet>
        <Surface name="<set>"> <tri3 id="1">a,b,c</tri3> <quad4 id="2">a,b,c,d</quad4> </Surface>
      </Mesh>
      <MeshDomains> <SolidDomain name="<zone>" mat="<zone>_material"/> </MeshDomains>
    </febio_spec>

Facts from FEBio's reader that shape the file:

- ``penta6`` node order is the Gmsh prism order pentamesh uses (shape functions
  ``H0 = (1 - t)(1 - r - s) / 2`` ... ``H3 = (1 + t)(1 - r - s) / 2``: nodes 0-2
  at ``t = -1``, node ``k + 3`` above node ``k``), so wedges are written as they
  are, positive Jacobian where pentamesh's volume is positive.
- Every ``Elements`` block needs a name, and FEBio makes an element set of that
  name from it. A zone's element set therefore *is* its ``Elements`` block; a
  separate ``<ElementSet>`` of the same name would be refused as repeated, so
  the only ``ElementSet`` written is ``all_elements`` (every wedge), and only when
  there are several zones.
- ``NodeSet`` in 4.0 is a leaf holding a comma-separated id list.
- ``Surface`` facets are ``tri3`` / ``quad4`` with their nodes counter-clockwise
  seen from outside, i.e. the right-hand normal points out of the element the
  face belongs to (out of the lower zone for interface sets).
- Material and domain names are looked up by name (``mat`` attribute).

Units: pentamesh works in mm; with mm, N and MPa the placeholder material
(E = 1 MPa, v = 0.45, density 1e-9 t/mm^3) is soft-tissue-like. It is a
placeholder: set real properties, boundary conditions and loads in FEBio Studio.
Ids are 1-based, elements numbered zone by zone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..volume import VolumeMesh
from . import register_format
from .xml_text import quoted

#: The FEBio input format version written.
FEBIO_SPEC_VERSION = "4.0"

_CONTROL = """\
  <Control>
    <analysis>STATIC</analysis>
    <time_steps>10</time_steps>
    <step_size>0.1</step_size>
    <solver type="solid">
      <symmetric_stiffness>symmetric</symmetric_stiffness>
    </solver>
  </Control>
"""


def _material_name(zone: str) -> str:
    return f"{zone}_material"


def _id_rows(tag: str, ids: np.ndarray, nodes: np.ndarray) -> str:
    """``<tag id="i">a,b,c</tag>`` lines, built with one format string (no row loop)."""
    if len(ids) == 0:
        return ""
    width = nodes.shape[1]
    line = f'      <{tag} id="%d">' + ",".join(["%d"] * width) + f"</{tag}>\n"
    flat = np.column_stack([ids, nodes]).astype(np.int64).ravel().tolist()
    return (line * len(ids)) % tuple(flat)


def _id_list(ids: np.ndarray, per_line: int = 20) -> str:
    ids = np.asarray(ids, dtype=np.int64)
    lines = [",".join(map(str, ids[i:i + per_line].tolist())) for i in range(0, len(ids), per_line)]
    return ",\n".join(lines)


def febio_text(mesh: VolumeMesh) -> str:
    """The whole ``.feb`` document as a string (see the module docstring)."""
    parts = ['<?xml version="1.0" encoding="ISO-8859-1"?>\n',
             f'<febio_spec version="{FEBIO_SPEC_VERSION}">\n',
             '  <Module type="solid"/>\n', _CONTROL, "  <Material>\n"]
    zones = [(z, name) for z, name in enumerate(mesh.zone_names) if (mesh.cell_zone == z).any()]
    for number, (_, name) in enumerate(zones, start=1):
        parts.append(
            f'    <material id="{number}" name={quoted(_material_name(name))} type="neo-Hookean">\n'
            "      <density>1e-09</density>\n      <E>1</E>\n      <v>0.45</v>\n    </material>\n"
        )
    parts.append("  </Material>\n  <Mesh>\n")
    points = np.asarray(mesh.points)
    parts.append('    <Nodes name="pentamesh">\n')
    line = '      <node id="%d">%.17g,%.17g,%.17g</node>\n'
    flat = np.column_stack([np.arange(1, len(points) + 1), points]).tolist()
    parts.append((line * len(points)) % tuple(v for row in flat for v in row))
    parts.append("    </Nodes>\n")
    element_id = _element_ids(mesh)
    for zone, name in zones:
        members = np.flatnonzero(mesh.cell_zone == zone)
        parts.append(f'    <Elements type="penta6" name={quoted(name)}>\n')
        parts.append(_id_rows("elem", element_id[members], mesh.wedges[members] + 1))
        parts.append("    </Elements>\n")
    for name in mesh.face_sets:
        if len(mesh.face_sets[name]) == 0:
            continue
        parts.append(f"    <NodeSet name={quoted(name)}>\n{_id_list(mesh.node_set(name) + 1)}\n    </NodeSet>\n")
    for name in mesh.face_sets:
        tris, quads = mesh.face_nodes(name)
        if len(tris) + len(quads) == 0:
            continue
        parts.append(f"    <Surface name={quoted(name)}>\n")
        parts.append(_id_rows("tri3", np.arange(1, len(tris) + 1), tris + 1))
        parts.append(_id_rows("quad4", np.arange(len(tris) + 1, len(tris) + len(quads) + 1), quads + 1))
        parts.append("    </Surface>\n")
    if len(zones) > 1:
        parts.append(f'    <ElementSet name="all_elements">\n{_id_list(np.arange(1, mesh.n_cells + 1))}\n    </ElementSet>\n')
    parts.append("  </Mesh>\n  <MeshDomains>\n")
    for _, name in zones:
        parts.append(f"    <SolidDomain name={quoted(name)} mat={quoted(_material_name(name))}/>\n")
    parts.append("  </MeshDomains>\n</febio_spec>\n")
    return "".join(parts)


def _element_ids(mesh: VolumeMesh) -> np.ndarray:
    """(k,) int64: 1-based FEBio element id of each wedge, numbered zone by zone."""
    order = np.argsort(mesh.cell_zone, kind="stable")
    ids = np.empty(mesh.n_cells, dtype=np.int64)
    ids[order] = np.arange(1, mesh.n_cells + 1)
    return ids


def write_febio(mesh: VolumeMesh, path: Path) -> None:
    """Write a :class:`VolumeMesh` as an FEBio 4.0 model skeleton."""
    Path(path).write_text(febio_text(mesh), encoding="latin-1", errors="replace")


register_format("febio", (".feb",), write_febio, "FEBio 4.0 XML model skeleton, penta6 with node sets and surfaces")
