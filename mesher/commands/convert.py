"""``pentamesh convert IN OUT [--format F] [--force]``: rewrite a wedge mesh in another format.

The input is anything meshio reads that holds 6-node wedges, or a Fluent
``.msh`` (ASCII, as pentamesh writes it; :mod:`mesher.fluent_reader`). Zones
and face sets are recovered where the file has them:

- Gmsh physical groups: a physical volume is a zone, a physical surface (its
  triangles and quads) a face set, both named from ``$PhysicalNames``;
- cell data ``zone``, ``layer`` and ``column`` (pentamesh's own VTU);
- Fluent cell zones and boundary / interface face zones, with their names.

Face-set kinds (used by Fluent's boundary types): a set of interior faces is an
``"interface"``, ``lateral`` is a ``"patch"`` (as pentamesh names it), any
other boundary set a ``"wall"``.

If every wedge is inside out (a file in the other wedge convention, e.g. a
``vtu-linear`` file in VTK 9.7's order, which meshio reads in the old one), the
wedges are reordered and a note is printed;
if only some are, the mesh is written only with ``--force``.
"""

from __future__ import annotations

import io
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

NAME = "convert"
HELP = "convert a wedge volume mesh between formats (Gmsh, VTU, Fluent, Abaqus, FEBio, ...)"
ORDER = 40

#: Face-set kinds by name for sets read from a file (pentamesh's own names).
KNOWN_KINDS = {"lateral": "patch"}


def add_arguments(parser) -> None:
    from ._catalogue import FORMATS  # the registry's formats, without importing the writers

    parser.add_argument("input", metavar="IN",
                        help="volume mesh with wedges (any format meshio reads, or a Fluent .msh)")
    parser.add_argument("output", metavar="OUT", help="file to write; the extension picks the format")
    parser.add_argument("--format", choices=[row[0] for row in FORMATS], help="output format (needed for Fluent .msh)")
    parser.add_argument("--force", action="store_true", help="write even if some wedges have non-positive volume")


def read_volume_mesh(path):
    """Read a wedge mesh into a :class:`~mesher.volume.VolumeMesh`.

    A ``.msh`` that starts like a Fluent mesh (its first non-blank byte is
    ``(``, where Gmsh files start with ``$``) goes to
    :func:`mesher.fluent_reader.read_fluent`; every other file to meshio.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    mesh : VolumeMesh
    reordered : bool
        True if every wedge was inside out and was put into Gmsh order (never
        for Fluent files, whose faces fix each wedge's orientation).

    Raises
    ------
    InputFileError
        The file is missing or unreadable, holds no wedges, or holds other
        volume cells.
    """
    import numpy as np

    from ..errors import InputFileError
    from ..volume import VolumeMesh, wedge_volumes

    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise InputFileError(f"{path}: the file is empty; expected a volume mesh")
    if path.suffix.lower() == ".msh":
        from ..fluent_reader import looks_like_fluent, read_fluent

        if looks_like_fluent(path):
            return read_fluent(path), False
    raw = _meshio_read(path)
    points, wedges, blocks = _checked_wedges(raw, path)
    reordered = False
    volumes = wedge_volumes(points, wedges)
    if len(volumes) and (volumes < 0).all():
        wedges = wedges[:, [0, 2, 1, 3, 5, 4]]
        reordered = True
    names = {int(tag): name for name, (tag, dim) in
             ((n, (v[0], v[1])) for n, v in raw.field_data.items() if len(v) >= 2)}
    zone, zone_names = _zones(raw, blocks, names)
    k = len(wedges)
    layer, column = _per_cell(raw, blocks, "layer"), _per_cell(raw, blocks, "column")
    face_sets, kinds = {}, {}
    if raw.cell_data.get("gmsh:physical") is not None:
        face_sets, kinds = _face_sets_from_physical(raw, wedges, zone, names, path)
    mesh = VolumeMesh(
        points=points,
        wedges=wedges,
        cell_zone=zone,
        cell_layer=np.zeros(k, np.int32) if layer is None else layer,
        cell_column=np.arange(k) if column is None else column,
        zone_names=zone_names,
        face_sets=face_sets,
        face_set_kinds=kinds,
    )
    return mesh, reordered


def _meshio_read(path: Path):
    """meshio's reading of a file, its many failures as one InputFileError naming the file."""
    import meshio

    from ..errors import InputFileError

    said = io.StringIO()
    try:
        with warnings.catch_warnings(), redirect_stdout(said), redirect_stderr(said):
            warnings.simplefilter("ignore")
            return meshio.read(path)
    except (Exception, SystemExit) as exc:
        # meshio raises many kinds, all meaning "cannot read"; for some formats
        # (VTU, VTK) it prints its ReadError and calls sys.exit(1) instead.
        printed = [line.strip() for line in said.getvalue().splitlines() if line.strip()]
        detail = (printed[0] if printed else "meshio gave up on it") if isinstance(exc, SystemExit) \
            else f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
        raise InputFileError(f"{path}: cannot read it as a mesh ({detail[:200]})") from None


#: meshio's cell types of volume cells other than 6-node wedges.
_OTHER_VOLUME_CELLS = {"tetra", "hexahedron", "pyramid", "wedge15", "wedge18", "tetra10", "hexahedron20",
                       "hexahedron27"}

#: meshio's names of 6-node wedges: its own, and the 6-node Lagrange wedge of a vtu-lagrange file
#: (meshio reads it in Gmsh order).
_SIX_NODE_WEDGES = {"wedge", "VTK_LAGRANGE_WEDGE"}


def _checked_wedges(raw, path):
    """The nodes (n, 3) float64, wedges (k, 6) int64 and wedge blocks of a meshio mesh, or an InputFileError."""
    import numpy as np

    from ..errors import InputFileError

    others = sorted({block.type for block in raw.cells if block.type in _OTHER_VOLUME_CELLS
                     or (block.type in _SIX_NODE_WEDGES and np.shape(block.data)[1] != 6)})
    if others:
        raise InputFileError(f"{path}: holds {', '.join(others)} cells; expected 6-node wedges only")
    blocks = [i for i, block in enumerate(raw.cells) if block.type in _SIX_NODE_WEDGES]
    if not blocks:
        found = ", ".join(sorted({b.type for b in raw.cells})) or "no cells"
        raise InputFileError(f"{path}: holds no wedges (found {found}); expected a wedge volume mesh")
    points = np.asarray(raw.points, dtype=np.float64)
    if points.shape[1] != 3:
        raise InputFileError(f"{path}: points have {points.shape[1]} coordinates; expected 3")
    wedges = np.concatenate([raw.cells[i].data for i in blocks]).astype(np.int64)
    if wedges.min() < 0 or wedges.max() >= len(points):
        raise InputFileError(
            f"{path}: wedge node numbers range over [{wedges.min()}, {wedges.max()}] but the file has "
            f"{len(points)} nodes; expected numbers in [0, {len(points) - 1}]"
        )
    bad = ~np.isfinite(points[np.unique(wedges)]).all(axis=1)
    if bad.any():
        raise InputFileError(f"{path}: {int(bad.sum())} wedge nodes have NaN or infinite coordinates; "
                             "expected finite numbers")
    return points, wedges, blocks


def _per_cell(raw, blocks, key):
    """(k,) array: a cell data array over the wedge blocks, or None if the file has none."""
    import numpy as np

    data = raw.cell_data.get(key)
    if data is None:
        return None
    return np.concatenate([np.asarray(data[i]) for i in blocks])


def _zones(raw, blocks, names) -> tuple:
    """Zone of each wedge ((k,) int32) and the zone names: Gmsh physical volumes, else the ``zone`` cell data."""
    import numpy as np

    physical = raw.cell_data.get("gmsh:physical")
    if physical is not None:
        tags = np.concatenate([np.asarray(physical[i]) for i in blocks]).astype(np.int64)
        unique_tags = np.unique(tags)
        zone = np.searchsorted(unique_tags, tags).astype(np.int32)
        return zone, tuple(names.get(int(t), f"zone{int(t)}") for t in unique_tags)
    zone = _per_cell(raw, blocks, "zone")
    if zone is not None:
        zone = zone.astype(np.int32)
        return zone, tuple(f"zone{z}" for z in range(int(zone.max()) + 1))
    return np.zeros(sum(len(raw.cells[i].data) for i in blocks), np.int32), ("volume",)


def _face_sets_from_physical(raw, wedges, zone, names, path):
    """Face sets ``(cell, local_face)`` from the physical surfaces of a Gmsh file."""
    import numpy as np

    from ..errors import InputFileError
    from ..volume import WEDGE_FACES

    def keys(nodes):
        nodes = np.ascontiguousarray(np.sort(nodes, axis=1))
        return nodes.view([("", nodes.dtype)] * nodes.shape[1]).ravel()

    n_cells = len(wedges)
    tables = {}
    for size, locals_ in ((3, (0, 1)), (4, (2, 3, 4))):
        nodes = np.concatenate([wedges[:, list(WEDGE_FACES[f])] for f in locals_])
        cells = np.tile(np.arange(n_cells), len(locals_))
        local = np.repeat(np.asarray(locals_), n_cells)
        # Sorted by face, and within one face by zone, so that a face shared by
        # two zones is found from the lower zone (interfaces are given from there).
        by_zone = np.argsort(zone[cells], kind="stable")
        face_keys = keys(nodes)
        order = by_zone[np.argsort(face_keys[by_zone], kind="stable")]
        tables[size] = (face_keys[order], cells[order], local[order])

    gathered, interior = {}, {}
    physical = raw.cell_data["gmsh:physical"]
    for i, block in enumerate(raw.cells):
        if block.type not in ("triangle", "quad"):
            continue
        sorted_keys, cells, local = tables[3 if block.type == "triangle" else 4]
        wanted = keys(np.asarray(block.data, dtype=np.int64))
        first = np.minimum(np.searchsorted(sorted_keys, wanted, side="left"), len(sorted_keys) - 1)
        shared = np.searchsorted(sorted_keys, wanted, side="right") - first >= 2
        found = sorted_keys[first] == wanted
        if not found.all():
            raise InputFileError(
                f"{path}: {int((~found).sum())} {block.type}s of a physical surface are not faces of the wedges"
            )
        tags = np.asarray(physical[i]).astype(np.int64)
        for tag in np.unique(tags):
            pick = tags == tag
            gathered.setdefault(int(tag), []).append(np.column_stack([cells[first[pick]], local[first[pick]]]))
            interior[int(tag)] = interior.get(int(tag), False) or bool(shared[pick].any())

    face_sets, kinds = {}, {}
    for tag, parts in gathered.items():
        name = names.get(tag, f"surface{tag}")
        face_sets[name] = np.concatenate(parts).astype(np.int64)
        kinds[name] = "interface" if interior[tag] else KNOWN_KINDS.get(name, "wall")
    return face_sets, kinds


def run(args) -> int:
    from ..export import write_mesh
    from ._common import format_notice

    mesh, reordered = read_volume_mesh(args.input)
    if reordered:
        print(f"{args.input}: every wedge was inside out (the other wedge node convention); reordered them")
    written = write_mesh(mesh, args.output, fmt=args.format, force=args.force)
    sets = ", ".join(f"{name} ({len(rows)})" for name, rows in mesh.face_sets.items()) or "none"
    print(
        f"wrote {args.output} ({written.name}): {mesh.n_points} nodes, {mesh.n_cells} wedges, "
        f"zones {', '.join(mesh.zone_names)}; face sets {sets}"
    )
    notice = format_notice(written, args.format)
    if notice:
        print(notice)
    return 0
