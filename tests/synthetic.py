"""Small synthetic surfaces and wedge meshes with analytic answers, for any test.

Plain functions (not fixtures) so that tests, benchmarks and judges can import
them: ``from synthetic import plane_surface`` (``tests/`` is on ``sys.path``
through ``conftest.py``).
"""

from __future__ import annotations

import numpy as np

from mesher.surface import Surface
from mesher.volume import VolumeMesh


def grid_triangles(nx: int, ny: int) -> np.ndarray:
    """Triangles of an ``nx`` by ``ny`` grid of squares, two per square.

    Vertex ``j * (nx + 1) + i`` is at column ``i``, row ``j``. Triangles are
    counter-clockwise seen from +z (normals along +z for a flat grid).

    Returns
    -------
    (2 * nx * ny, 3) int64
    """
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    v00 = (j * (nx + 1) + i).ravel()
    v10 = v00 + 1
    v01 = v00 + nx + 1
    v11 = v01 + 1
    lower = np.stack([v00, v10, v11], axis=1)
    upper = np.stack([v00, v11, v01], axis=1)
    return np.concatenate([lower, upper]).astype(np.int64)


def grid_points(size, n: int, z=0.0, center=(0.0, 0.0)) -> np.ndarray:
    """Vertices of a square ``size`` x ``size`` mm grid of ``n`` x ``n`` squares.

    Parameters
    ----------
    size : float
        Side length (mm).
    n : int
        Squares per side.
    z : float or callable
        Height (mm), or ``z(x, y)`` returning heights for arrays of x and y.
    center : (2,) float
        Centre of the square in xy (mm).

    Returns
    -------
    ((n + 1) ** 2, 3) float64
    """
    t = np.linspace(-0.5 * size, 0.5 * size, n + 1)
    x, y = np.meshgrid(t + center[0], t + center[1], indexing="xy")
    x, y = x.ravel(), y.ravel()
    height = z(x, y) if callable(z) else np.full(x.shape, float(z))
    return np.column_stack([x, y, height])


def plane_surface(z=0.0, size=100.0, n=10, center=(0.0, 0.0), name="plane") -> Surface:
    """A flat square at height ``z`` (mm), ``n`` x ``n`` squares, normals +z.

    Returns
    -------
    Surface
        ``(n + 1) ** 2`` vertices and ``2 n^2`` triangles; area ``size ** 2``.
    """
    return Surface(grid_points(size, n, z, center), grid_triangles(n, n), name=name)


def height_field_surface(height, size=100.0, n=20, name="height field") -> Surface:
    """A square grid surface lifted by ``height(x, y)`` (mm), normals roughly +z."""
    return Surface(grid_points(size, n, height), grid_triangles(n, n), name=name)


def closed_box_surface(lo=(0.0, 0.0, 0.0), hi=(10.0, 10.0, 10.0), name="box") -> Surface:
    """An axis-aligned box as 12 outward triangles (closed, 8 vertices)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)])
    # Corner k has bit a set when its coordinate a is the high one.
    quads = np.array([
        [0, 2, 3, 1],  # z low, outward -z
        [4, 5, 7, 6],  # z high
        [0, 1, 5, 4],  # y low
        [2, 6, 7, 3],  # y high
        [0, 4, 6, 2],  # x low
        [1, 3, 7, 5],  # x high
    ])
    triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return Surface(corners, triangles, name=name)


def _ring(inner: float, outer: float, z: float) -> list:
    """Triangles (as corner triples) of the flat ring between two centred squares at height z."""
    def corner(h, k):
        return [(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z)][k % 4]

    out = []
    for k in range(4):
        a, b = corner(inner, k), corner(inner, k + 1)
        c, d = corner(outer, k + 1), corner(outer, k)
        out += [(a, b, c), (a, c, d)]
    return out


def _square_walls(half: float, z0: float, z1: float) -> list:
    """Triangles of the four vertical sides of a centred square prism from z0 to z1."""
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    out = []
    for k in range(4):
        (x0, y0), (x1, y1) = corners[k], corners[(k + 1) % 4]
        out += [((x0, y0, z0), (x1, y1, z0), (x1, y1, z1)), ((x0, y0, z0), (x1, y1, z1), (x0, y0, z1))]
    return out


def cup_surface(outer=20.3, wall=3.0, bottom=-1.0, ceiling=10.3, port=5.3, name="cup", lip=None) -> Surface:
    """A square cup with wall thickness over z = 0, open below, with a square port in its top.

    A closed shell (the material's outside, normals pointing out of it): outer
    sides at ``|x|, |y| = outer`` from ``bottom`` to ``ceiling + wall``, inner
    sides at ``outer - wall`` up to the ceiling, the rim ring at ``bottom``
    (below z = 0: pressed into a head at z = 0), the top ring and the ceiling
    ring around the port (half width ``port``) and the port's four sides. The
    air it seals on the plane z = 0 is the inner box, ``(2 (outer - wall))^2 *
    ceiling``, and its port is a ``2 port`` square (the default sizes keep
    every wall off a 1 mm lattice).

    ``lip = (z_low, z_high, width)`` adds an inward-turned lip: a flange on
    the inner sides from ``z_low`` to ``z_high``, reaching ``width`` inward.
    A ray from the skin under it meets the lip first, and the sealed air
    goes on above it; the sealed volume is the inner box less the flange,
    ``((2 inner)^2 - (2 (inner - width))^2) (z_high - z_low)``.
    """
    inner, top = outer - wall, ceiling + wall
    parts = [
        (_square_walls(outer, bottom, top), "out"),
        (_square_walls(port, ceiling, top), "in"),
        (_ring(inner, outer, bottom), (0, 0, -1)),
        (_ring(port, outer, top), (0, 0, 1)),
        (_ring(port, inner, ceiling), (0, 0, -1)),
    ]
    if lip is None:
        parts.append((_square_walls(inner, bottom, ceiling), "in"))
    else:
        z_low, z_high, width = lip
        parts += [
            (_square_walls(inner, bottom, z_low), "in"),
            (_ring(inner - width, inner, z_low), (0, 0, -1)),
            (_square_walls(inner - width, z_low, z_high), "in"),
            (_ring(inner - width, inner, z_high), (0, 0, 1)),
            (_square_walls(inner, z_high, ceiling), "in"),
        ]
    corners = []
    for triangles, facing in parts:
        for tri in triangles:
            p = np.array(tri, dtype=float)
            normal = np.cross(p[1] - p[0], p[2] - p[0])
            centre = p.mean(axis=0)
            want = np.asarray(facing, float) if not isinstance(facing, str) else (
                np.array([centre[0], centre[1], 0.0]) * (1 if facing == "out" else -1))
            corners.append(p if normal @ want > 0 else p[[0, 2, 1]])
    corners = np.array(corners).reshape(-1, 3)
    points, index = np.unique(np.round(corners, 9), axis=0, return_inverse=True)
    return Surface(points, index.reshape(-1, 3).astype(np.int64), name=name)


def block_wedge_mesh(nx=2, ny=2, nz=2, size=(2.0, 2.0, 2.0), origin=(0.0, 0.0, 0.0)) -> VolumeMesh:
    """A box of wedges: an ``nx`` x ``ny`` triangle grid extruded in ``nz`` layers.

    Node ``column * (nz + 1) + level``; wedges positive (bottom triangle
    counter-clockwise from +z). Face sets ``surface1`` (bottom, z = origin),
    ``surface2`` (top) and ``lateral`` (the four sides), as the mesher names
    them.

    Returns
    -------
    VolumeMesh
        ``2 nx ny nz`` wedges, total volume ``size[0] * size[1] * size[2]`` mm^3.
    """
    n_levels = nz + 1
    base = np.column_stack([
        np.repeat(np.linspace(0, size[0], nx + 1)[None, :], ny + 1, axis=0).ravel(),
        np.repeat(np.linspace(0, size[1], ny + 1)[:, None], nx + 1, axis=1).ravel(),
    ])
    levels = np.linspace(0, size[2], n_levels)
    points = np.column_stack([
        np.repeat(base, n_levels, axis=0),
        np.tile(levels, len(base)),
    ]) + np.asarray(origin, float)
    tris = grid_triangles(nx, ny)
    layer = np.arange(nz)
    bottom = tris[:, None, :] * n_levels + layer[None, :, None]
    wedges = np.concatenate([bottom, bottom + 1], axis=2).reshape(-1, 6)
    k = len(wedges)
    cell_layer = np.tile(layer, len(tris))
    cell_column = np.repeat(np.arange(len(tris)), nz)

    cells = np.arange(k)
    face_sets = {
        "surface1": np.column_stack([cells[cell_layer == 0], np.zeros((cell_layer == 0).sum(), int)]),
        "surface2": np.column_stack([cells[cell_layer == nz - 1], np.ones((cell_layer == nz - 1).sum(), int)]),
    }
    # A side face (local 2, 3, 4) is lateral when both its bottom nodes lie on the box edge.
    xy = points[wedges[:, :3], :2] - np.asarray(origin[:2], float)
    on_edge = (
        np.isclose(xy[..., 0], 0) | np.isclose(xy[..., 0], size[0])
        | np.isclose(xy[..., 1], 0) | np.isclose(xy[..., 1], size[1])
    )
    same_side = np.stack([
        _same_box_side(xy[:, 0], xy[:, 1], size),
        _same_box_side(xy[:, 1], xy[:, 2], size),
        _same_box_side(xy[:, 2], xy[:, 0], size),
    ], axis=1) & np.stack([on_edge[:, 0] & on_edge[:, 1], on_edge[:, 1] & on_edge[:, 2],
                           on_edge[:, 2] & on_edge[:, 0]], axis=1)
    cell, side = np.nonzero(same_side)
    face_sets["lateral"] = np.column_stack([cell, side + 2]).astype(np.int64)
    return VolumeMesh(
        points=points,
        wedges=wedges,
        cell_zone=np.zeros(k, np.int32),
        cell_layer=cell_layer,
        cell_column=cell_column,
        zone_names=("volume",),
        face_sets=face_sets,
        face_set_kinds={"surface1": "wall", "surface2": "wall", "lateral": "patch"},
    )


def _same_box_side(a: np.ndarray, b: np.ndarray, size) -> np.ndarray:
    """(k,) bool: xy points ``a`` and ``b`` (k, 2) lie on one common side of the box."""
    sides = []
    for axis in (0, 1):
        for value in (0.0, size[axis]):
            sides.append(np.isclose(a[:, axis], value) & np.isclose(b[:, axis], value))
    return np.any(sides, axis=0)


def inverted(mesh: VolumeMesh, cells=(0,)) -> VolumeMesh:
    """A copy of ``mesh`` whose given wedges have their bottom and top swapped.

    Swapping the two triangles turns the wedge inside out (negative volume)
    while every face is still shared, so only a volume / Jacobian check sees it.
    """
    import dataclasses

    wedges = np.array(mesh.wedges)
    cells = list(cells)
    wedges[cells] = wedges[cells][:, [3, 4, 5, 0, 1, 2]]
    return dataclasses.replace(mesh, wedges=wedges)


def z_ray_hits(surface: Surface, xy: np.ndarray, chunk: int = 256) -> list[tuple[np.ndarray, np.ndarray]]:
    """Where vertical rays (along +z) cross a surface: brute force over all triangles.

    Independent of the mesher's own ray casting, for tests only. A ray exactly
    through an edge or vertex may be counted for each triangle there; use
    points in general position.

    Parameters
    ----------
    surface : Surface
    xy : (p, 2) float64
        Ray positions (mm).

    Returns
    -------
    list of (z, normal_z) pairs
        Per ray: hit heights sorted upward, (h,) float64, and the z component
        of the unit normal of each hit triangle, (h,) float64.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    p = surface.points[surface.triangles]
    normals = surface.triangle_normals()
    length = np.linalg.norm(normals, axis=1)
    nz = normals[:, 2] / np.where(length > 0, length, 1.0)
    a, b, c = p[:, 0, :2], p[:, 1, :2], p[:, 2, :2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    usable = np.abs(det) > 1e-14
    safe = np.where(usable, det, 1.0)
    out = []
    for start in range(0, len(xy), chunk):
        q = xy[start:start + chunk, None, :]
        d = q - a[None]
        s = (d[..., 0] * (c[:, 1] - a[:, 1]) - d[..., 1] * (c[:, 0] - a[:, 0])) / safe
        t = (d[..., 1] * (b[:, 0] - a[:, 0]) - d[..., 0] * (b[:, 1] - a[:, 1])) / safe
        inside = usable & (s >= 0) & (t >= 0) & (s + t <= 1)
        z = p[:, 0, 2] + s * (p[:, 1, 2] - p[:, 0, 2]) + t * (p[:, 2, 2] - p[:, 0, 2])
        for row in range(len(q)):
            hit = np.flatnonzero(inside[row])
            order = np.argsort(z[row, hit])
            out.append((z[row, hit][order], nz[hit][order]))
    return out
