"""Gmsh model builders for the scenes, each with named physical groups.

A builder adds geometry, physical groups and a mesh to the *current* gmsh model and returns
nothing; :func:`dolfinx_meshfree.meshing.build_model` initialises gmsh, calls it and hands the
model to the loader. Group names are the contract with the scenes: the material zone(s) of
dimension 2 (``domain`` unless the scene has several materials) and boundary curves ``bottom``,
``top``, ``left``, ``right``, ``hole``, ... of dimension 1.

Element size is ``mesh_size`` [m]; ``cell`` is ``triangle`` or ``quadrilateral`` (quadrilaterals
by transfinite meshing where the geometry allows it, else by recombination).
"""

from __future__ import annotations

import math
import os

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError

__all__ = [
    "check_node_count", "column", "footing", "node_cap", "patch_from_nodes", "plate_hole",
    "rectangle",
]

CELLS = ("triangle", "quadrilateral")


def _check_cell(cell: str) -> None:
    if cell not in CELLS:
        raise InputError(f"cell={cell!r}: choose one of {', '.join(CELLS)}")


#: Memory one mesh node costs a run, measured order of magnitude (meshfree u-p with its
#: quadrature points, neighbour lists and the sparse factorisation): the node guard's unit.
BYTES_PER_NODE = 20_000
#: Absolute cap on the nodes of one mesh (the guard also stays below the free memory).
MAX_NODES = 2_000_000


def node_cap() -> int:
    """Largest node count a mesh may have here: MAX_NODES or what half the memory holds."""
    try:
        avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        avail = 8 * 2**30
    return int(min(MAX_NODES, 0.5 * avail / BYTES_PER_NODE))


def check_node_count(area: float, mesh_size: float, factor: float = 1.0) -> int:
    """Estimate the nodes of a mesh of ``area`` at ``mesh_size`` before gmsh meshes it.

    ``factor`` accounts for local refinement (e.g. the plate's finer hole). Raises InputError
    above :func:`node_cap`, naming the smallest admissible mesh_size, so that a tiny
    mesh_size fails at once instead of meshing for minutes.
    """
    estimate = factor * area / mesh_size**2
    cap = node_cap()
    if not estimate <= cap:
        smallest = 1.2 * mesh_size * (estimate / cap) ** 0.5  # margin: free memory moves
        raise InputError(
            f"mesh_size={mesh_size:g} m would make about {estimate:.3g} nodes; the cap here is "
            f"{cap:,} (~{BYTES_PER_NODE // 1000} kB per node in memory): use mesh_size >= "
            f"{smallest:.3g} m"
        )
    return int(estimate)


def _check_size(mesh_size: float, area: float | None = None, factor: float = 1.0) -> None:
    if not (mesh_size > 0 and math.isfinite(mesh_size)):
        raise InputError(f"mesh_size={mesh_size}: must be a positive length in metres")
    if area is not None:
        check_node_count(area, mesh_size, factor)


def rectangle(
    gmsh, lx: float, ly: float, nx: int, ny: int, cell: str, origin: tuple[float, float] = (0, 0)
) -> None:
    """Structured rectangle [x0, x0+lx] x [y0, y0+ly] with nx x ny cells (or 2 nx ny triangles).

    Physical groups: ``domain`` (2), ``bottom``, ``right``, ``top``, ``left`` (1).
    """
    _check_cell(cell)
    if nx < 1 or ny < 1:
        raise InputError(f"rectangle needs at least one cell per side, got nx={nx}, ny={ny}")
    occ = gmsh.model.occ
    x0, y0 = origin
    tag = occ.addRectangle(x0, y0, 0.0, lx, ly)
    occ.synchronize()
    curves = [c for _, c in gmsh.model.getBoundary([(2, tag)], oriented=False)]
    named = {}
    for c in curves:
        xc, yc, _ = occ.getCenterOfMass(1, c)
        if abs(yc - y0) < 1e-9 * ly or abs(yc - y0 - ly) < 1e-9 * ly:
            named["bottom" if abs(yc - y0) < 1e-9 * ly else "top"] = c
            gmsh.model.mesh.setTransfiniteCurve(c, nx + 1)
        else:
            named["left" if abs(xc - x0) < 1e-9 * lx else "right"] = c
            gmsh.model.mesh.setTransfiniteCurve(c, ny + 1)
    gmsh.model.mesh.setTransfiniteSurface(tag)
    if cell == "quadrilateral":
        gmsh.model.mesh.setRecombine(2, tag)
    gmsh.model.addPhysicalGroup(2, [tag], name="domain")
    for name in ("bottom", "right", "top", "left"):
        gmsh.model.addPhysicalGroup(1, [named[name]], name=name)
    gmsh.model.mesh.generate(2)


def column(gmsh, height: float, width: float, mesh_size: float, cell: str) -> None:
    """Soil column [0, width] x [0, height]: base ``bottom``, loaded surface ``top``."""
    _check_size(mesh_size, width * height)
    nx = max(1, round(width / mesh_size))
    ny = max(1, round(height / mesh_size))
    rectangle(gmsh, width, height, nx, ny, cell)


def plate_hole(gmsh, radius: float, length: float, mesh_size: float, cell: str) -> None:
    """Quarter plate [0, L]^2 minus the disc of radius a centred at the origin (Kirsch).

    Physical groups: ``domain`` (2); ``bottom`` (y = 0), ``left`` (x = 0), ``right`` (x = L),
    ``top`` (y = L), ``hole`` (r = a) (1). The mesh is graded towards the hole (size
    mesh_size/3 at r = a, mesh_size at the outer edges).
    """
    _check_cell(cell)
    if not 0 < radius < length:
        raise InputError(f"plate-hole needs 0 < radius < length, got a={radius}, L={length}")
    # graded to mesh_size/3 within 2 radii of the hole: 9x the node density there
    band = min(np.pi * (3 * radius) ** 2 / 4, length**2) - np.pi * radius**2 / 4
    _check_size(mesh_size, length**2 - np.pi * radius**2 / 4 + 8 * max(band, 0.0))
    occ = gmsh.model.occ
    square = occ.addRectangle(0, 0, 0, length, length)
    disc = occ.addDisk(0, 0, 0, radius, radius)
    (surface,), _ = occ.cut([(2, square)], [(2, disc)])
    occ.synchronize()
    named: dict[str, list[int]] = {k: [] for k in ("bottom", "left", "right", "top", "hole")}
    tol = 1e-9 * length
    for _, c in gmsh.model.getBoundary([surface], oriented=False):
        xc, yc, _ = occ.getCenterOfMass(1, c)
        if abs(yc) < tol:
            named["bottom"].append(c)
        elif abs(yc - length) < tol:
            named["top"].append(c)
        elif abs(xc) < tol:
            named["left"].append(c)
        elif abs(xc - length) < tol:
            named["right"].append(c)
        else:
            named["hole"].append(c)
    gmsh.model.addPhysicalGroup(2, [surface[1]], name="domain")
    for name, cs in named.items():
        gmsh.model.addPhysicalGroup(1, cs, name=name)
    fine = mesh_size / 3.0
    field = gmsh.model.mesh.field
    dist = field.add("Distance")
    field.setNumbers(dist, "CurvesList", named["hole"])
    thr = field.add("Threshold")
    field.setNumber(thr, "InField", dist)
    field.setNumber(thr, "SizeMin", fine)
    field.setNumber(thr, "SizeMax", mesh_size)
    field.setNumber(thr, "DistMin", 0.0)
    field.setNumber(thr, "DistMax", 2.0 * radius)
    field.setAsBackgroundMesh(thr)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    if cell == "quadrilateral":
        gmsh.option.setNumber("Mesh.RecombineAll", 1)
        gmsh.option.setNumber("Mesh.Algorithm", 8)  # frontal-Delaunay for quads
        gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 2)  # simple full-quad
    gmsh.model.mesh.generate(2)


def patch_from_nodes(gmsh, nodes: npt.NDArray[np.float64]) -> None:
    """Rectangular patch whose mesh vertices are exactly ``nodes`` (N, 2) (Delaunay triangles).

    The rectangle is the bounding box of the nodes; its four corners must be among them.
    Physical groups: ``domain`` (2), ``bottom``, ``right``, ``top``, ``left`` (1). Used for
    the patch tests, whose node layouts are data (``meshes/``).
    """
    from scipy.spatial import Delaunay

    nodes = np.asarray(nodes, dtype=float)
    (x0, y0), (x1, y1) = nodes.min(axis=0), nodes.max(axis=0)
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    for c in corners:
        if not np.any(np.all(np.isclose(nodes, c), axis=1)):
            raise InputError(f"patch node layout lacks the corner {tuple(c)}; add it to the file")
    tri = Delaunay(nodes).simplices
    # orient counter-clockwise
    p = nodes[tri]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    tri[area < 0] = tri[area < 0][:, [0, 2, 1]]
    surface = gmsh.model.addDiscreteEntity(2)
    tags = np.arange(1, len(nodes) + 1)
    xyz = np.c_[nodes, np.zeros(len(nodes))].ravel()
    gmsh.model.mesh.addNodes(2, surface, tags, xyz)
    gmsh.model.mesh.addElementsByType(surface, 2, [], (tags[tri]).ravel())
    gmsh.model.addPhysicalGroup(2, [surface], name="domain")
    # boundary edges as discrete curves, one per side
    edges = np.sort(np.r_[tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[count == 1]
    mid = nodes[boundary].mean(axis=1)
    sides = {
        "bottom": np.isclose(mid[:, 1], y0),
        "right": np.isclose(mid[:, 0], x1),
        "top": np.isclose(mid[:, 1], y1),
        "left": np.isclose(mid[:, 0], x0),
    }
    for name, sel in sides.items():
        curve = gmsh.model.addDiscreteEntity(1)
        gmsh.model.mesh.addElementsByType(curve, 1, [], tags[boundary[sel]].ravel())
        gmsh.model.addPhysicalGroup(1, [curve], name=name)


def footing(
    gmsh, width: float, depth: float, footing_width: float, mesh_size: float, cell: str
) -> None:
    """Soil mass [-W/2, W/2] x [0, D] under a centred strip footing of width B on its surface.

    Four structured blocks split at x = -B/2, 0, B/2, fragmented so the mesh is conforming.
    Physical groups: ``domain`` (2); ``bottom``, ``left``, ``right``, ``footing`` (|x| <= B/2 on
    y = D), ``surface`` (the rest of y = D) (1); points ``A`` (0, D) and ``B`` (B/2, D) (0).
    """
    _check_cell(cell)
    _check_size(mesh_size, width * depth)
    if not 0 < footing_width < width:
        raise InputError(f"footing needs 0 < footing_width < width, got {footing_width}, {width}")
    occ = gmsh.model.occ
    xs = [-width / 2, -footing_width / 2, 0.0, footing_width / 2, width / 2]
    blocks = [
        occ.addRectangle(x0, 0, 0, x1 - x0, depth)
        for x0, x1 in zip(xs[:-1], xs[1:], strict=True)
    ]
    occ.fragment([(2, b) for b in blocks[:1]], [(2, b) for b in blocks[1:]])
    occ.synchronize()
    surfaces = [t for _, t in gmsh.model.getEntities(2)]
    named: dict[str, list[int]] = {k: [] for k in ("bottom", "left", "right", "footing", "surface")}
    tol = 1e-9 * width
    ny = max(1, round(depth / mesh_size))
    for _, c in gmsh.model.getEntities(1):
        xc, yc, _ = occ.getCenterOfMass(1, c)
        xmin, _, _, xmax, _, _ = gmsh.model.getBoundingBox(1, c)
        horizontal = abs(yc) < tol or abs(yc - depth) < tol
        if horizontal:
            length = abs(xmax - xmin)
            gmsh.model.mesh.setTransfiniteCurve(c, max(1, round(length / mesh_size)) + 1)
        else:
            gmsh.model.mesh.setTransfiniteCurve(c, ny + 1)
        if abs(yc) < tol:
            named["bottom"].append(c)
        elif abs(yc - depth) < tol:
            named["footing" if abs(xc) < footing_width / 2 else "surface"].append(c)
        elif abs(xc + width / 2) < tol:
            named["left"].append(c)
        elif abs(xc - width / 2) < tol:
            named["right"].append(c)
    for s in surfaces:
        gmsh.model.mesh.setTransfiniteSurface(s)
        if cell == "quadrilateral":
            gmsh.model.mesh.setRecombine(2, s)
    gmsh.model.addPhysicalGroup(2, surfaces, name="domain")
    for name, cs in named.items():
        gmsh.model.addPhysicalGroup(1, cs, name=name)
    for name, x in (("A", 0.0), ("B", footing_width / 2)):
        pts = [t for _, t in gmsh.model.getEntities(0)
               if np.allclose(gmsh.model.getValue(0, t, []), [x, depth, 0.0])]
        gmsh.model.addPhysicalGroup(0, pts, name=name)
    gmsh.model.mesh.generate(2)
