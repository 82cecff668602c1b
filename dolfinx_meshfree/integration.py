"""Integration techniques of thesis §2.2.2 (and VCI), all as :class:`PointOperators`.

Every technique hands the one assembler a *test* and a *trial* operator set at some points
with some weights (the assembler does not care where they come from):

* ``gauss``: Gauss points of the integration mesh (the thesis's "maillage"), any degree;
* ``grid``: Gauss points of an independent background grid of rectangles (cells not tied to
  the nodes, [BEL 94]); points outside Omega are dropped, cells cut by a curved boundary are
  therefore integrated inexactly (that is the technique's known defect);
* ``nodal``: the nodes, weights of Beissel & Belytschko (2.6); f_{Omega,I} h_I^2 is computed as
  the area of the support inside Omega, so ``dV_I = A_Omega * a_I / sum_J a_J`` (equivalent
  to (2.6), exact for the fractions 1, 1/2, 1/4 the thesis quotes); Neumann terms at the
  boundary nodes with the boundary weights (2.7) (:func:`nodal_boundary_quadrature`);
* ``stress-points``: the nodes plus one stress point at each cell centre; weights of the
  vertex + centre rule, A/12 per vertex and 3A/4 at the centre of a triangle (A/12 and 2A/3
  for a quadrilateral), exact for quadratics on affine cells. This is the "slave node" idea of
  (2.8) on the integration mesh, not Belytschko's Voronoi/hexagonal lattice;
* ``scni``: stabilised conforming nodal integration, strain smoothing (2.15)-(2.16) on the
  median-dual cells of the integration mesh (centroid-edge-midpoint cells; a Voronoi diagram
  is the thesis's choice, any partition whose cell boundaries are integrated exactly keeps
  the integration constraint (2.17)-(2.18)). Points: the nodes; weights: the dual-cell areas;
  gradient slots: the smoothed gradients; value slots: phi_J(x_I);
* ``vci``: variationally consistent integration, linear order (Chen, Hillman & Rueter 2013;
  not in the thesis): the *test* gradients get a constant correction xi_I on their support so
  that the discrete divergence theorem sum_q w_q grad(phi_I)(x_q) = int_dOmega phi_I n holds
  for every I; the trial operators are unchanged (Petrov-Galerkin), which makes the linear
  patch test pass with any Gauss rule.

FE spaces support ``gauss`` only (their tabulation needs the owning cell of each point);
the other techniques are for meshfree spaces.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import basix, dolfinx
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.parallel import SerialOnlyError
from dolfinx_meshfree.quadrature import Quadrature, cell_quadrature, facet_quadrature
from dolfinx_meshfree.spaces.base import PointOperators, from_csr

__all__ = [
    "INTEGRATIONS",
    "boundary_quadrature",
    "cell_areas",
    "cell_vertices",
    "grid_quadrature",
    "integration_operators",
    "located_quadrature",
    "nodal_boundary_quadrature",
    "nodal_weights",
    "point_quadrature",
    "scni_operators",
    "scni_points",
    "split_facet_quadrature",
    "stress_point_quadrature",
    "vci_correct",
]

Array = npt.NDArray[np.float64]
INTEGRATIONS = ("gauss", "grid", "nodal", "stress-points", "scni", "vci")


def point_quadrature(x: Array, w: Array, degree: int = 0) -> Quadrature:
    """A quadrature at arbitrary points (no owning cell: meshfree spaces only)."""
    n = len(w)
    return Quadrature(
        x=np.ascontiguousarray(x, dtype=float),
        w=np.asarray(w, dtype=float),
        cell=np.full(n, -1, dtype=np.int32),
        X=np.zeros((n, x.shape[1])),
        degree=degree,
    )


def located_quadrature(mesh: Any, x: Array) -> Quadrature:
    """Unit-weight "quadrature" at physical points ``x`` (n, 2), located in their cells.

    Works for every space (FE tabulation needs the owning cell and reference point).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    p3 = np.c_[x, np.zeros((len(x), 3 - x.shape[1]))]
    tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    hit = dolfinx.geometry.compute_colliding_cells(
        mesh, dolfinx.geometry.compute_collisions_points(tree, p3), p3
    )
    if np.any(np.diff(hit.offsets) == 0):
        raise InputError(f"points {x[np.diff(hit.offsets) == 0]} are outside the mesh")
    cells = hit.array[hit.offsets[:-1]].astype(np.int32)
    cmap = mesh.geometry.cmaps[0]
    dm = mesh.geometry.dofmaps[0]
    X = np.vstack(
        [
            cmap.pull_back(p3[i : i + 1], mesh.geometry.x[dm[c]])  # a few points only
            for i, c in enumerate(cells)
        ]
    )
    return Quadrature(x=x, w=np.ones(len(x)), cell=cells, X=X[:, : mesh.topology.dim], degree=0)


def cell_vertices(mesh: Any) -> tuple[npt.NDArray[np.int64], Array]:
    """Geometry-node indices (nc, k) of the owned cells in cyclic order, and coordinates."""
    tdim = mesh.topology.dim
    nc = mesh.topology.index_map(tdim).size_local
    dm = mesh.geometry.dofmaps[0][:nc].astype(np.int64)
    if mesh.geometry.cmaps[0].degree != 1:
        raise InputError("nodal/SCNI/stress-point integration needs an affine/bilinear mesh")
    if dm.shape[1] == 4:  # dolfinx quadrilateral vertices are tensor-ordered: 0 1 3 2 is a cycle
        dm = dm[:, [0, 1, 3, 2]]
    return dm, mesh.geometry.x[:, : mesh.geometry.dim]


def cell_areas(mesh: Any) -> Array:
    """Areas of the owned cells (shoelace on the cyclic vertex order)."""
    dm, xg = cell_vertices(mesh)
    v = xg[dm]
    x, y = v[..., 0], v[..., 1]
    return 0.5 * np.abs(np.sum(x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y, axis=1))


def grid_quadrature(mesh: Any, degree: int, cells: tuple[int, ...] = ()) -> Quadrature:
    """Gauss points of a background grid of rectangles over the bounding box, inside Omega.

    Args:
        mesh: The integration mesh (only to bound and locate).
        degree: Gauss-Legendre degree per grid cell (degree 3: 2 x 2 points).
        cells: Grid cells per direction; ``()`` or ``(0,)``: about one per node spacing.
    """
    xg = mesh.geometry.x[:, :2]
    lo, hi = xg.min(axis=0), xg.max(axis=0)
    size = hi - lo
    if not cells or cells == (0,):
        spacing = np.sqrt(cell_areas(mesh).sum() / len(xg))
        n = np.maximum(1, np.round(size / spacing)).astype(int)
    else:
        n = np.array((cells * 2)[:2] if len(cells) == 1 else cells[:2], dtype=int)
        if np.any(n < 1):
            raise InputError(f"grid_cells={cells}: give positive cell counts per direction")
    Xr, wr = basix.make_quadrature(basix.CellType.quadrilateral, degree)
    ix, iy = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
    origin = lo + np.c_[ix.ravel(), iy.ravel()] * (size / n)  # (ncells, 2)
    h = size / n
    x = (origin[:, None, :] + Xr[None, :, :] * h).reshape(-1, 2)
    w = np.tile(wr * h[0] * h[1], len(origin))
    tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    p3 = np.c_[x, np.zeros(len(x))]
    cand = dolfinx.geometry.compute_collisions_points(tree, p3)
    hit = dolfinx.geometry.compute_colliding_cells(mesh, cand, p3)
    inside = np.diff(hit.offsets) > 0
    return point_quadrature(x[inside], w[inside], degree)


def stress_point_quadrature(mesh: Any) -> Quadrature:
    """Nodes + cell centres, weights A/12 per vertex and 3A/4 (tri) or 2A/3 (quad) per centre."""
    dm, xg = cell_vertices(mesh)
    area = cell_areas(mesh)
    k = dm.shape[1]
    vertex_w = np.bincount(dm.ravel(), weights=np.repeat(area / 12.0, k), minlength=len(xg))
    centre_w = area * (1.0 - k / 12.0)
    x = np.concatenate([xg, xg[dm].mean(axis=1)])
    return point_quadrature(x, np.concatenate([vertex_w, centre_w]), 2)


def nodal_weights(mesh: Any, nodes: Array, radii: Array, degree: int = 4) -> Array:
    """Beissel-Belytschko nodal volumes (2.6): dV_I = A * a_I / sum_J a_J.

    a_I = area of (support of I) inside Omega = f_{Omega,I} * |support|; computed with the
    cell quadrature of the integration mesh (``degree``), so any domain shape works.
    """
    from dolfinx_meshfree.meshfree import find_neighbors

    q = cell_quadrature(mesh, degree)
    nbr = find_neighbors(nodes, q.x, radii)
    idx = nbr.index[nbr.mask]
    wq = np.broadcast_to(q.w[:, None], nbr.mask.shape)[nbr.mask]
    a = np.bincount(idx, weights=wq, minlength=len(nodes))
    return q.w.sum() * a / a.sum()


def nodal_boundary_quadrature(
    mesh: Any, facets: Any, nodes: Array, radii: Array, degree: int = 4
) -> Quadrature:
    """Beissel-Belytschko boundary weights (2.7) at the nodes on ``facets``.

    dV_I = L_Gamma * b_I / sum_J b_J with b_I = f_{Gamma,I} h_I computed as the length of
    Gamma inside the support of node I (facet quadrature of ``degree``); the points are the
    nodes lying on the facets, with the facet normals averaged at each node.
    """
    from dolfinx_meshfree.meshfree import find_neighbors

    facets = np.asarray(facets, dtype=np.int32)
    fq = facet_quadrature(mesh, facets, degree)
    on = np.unique(dolfinx.mesh.entities_to_geometry(mesh, mesh.topology.dim - 1, facets))
    nbr = find_neighbors(nodes, fq.x, radii)
    idx = nbr.index[nbr.mask]
    wq = np.broadcast_to(fq.w[:, None], nbr.mask.shape)[nbr.mask]
    b = np.bincount(idx, weights=wq, minlength=len(nodes))[on]
    # normal at a node: mean of the normals of the facet points nearest to it
    nearest = np.argmin(np.linalg.norm(nodes[on][:, None, :] - fq.x[None], axis=2), axis=1)
    q = point_quadrature(nodes[on], fq.w.sum() * b / b.sum(), degree)
    return dataclasses.replace(q, normal=fq.normal[nearest])


def _median_dual_segments(
    mesh: Any, npts: int
) -> tuple[Array, Array, Array, npt.NDArray[np.int64], Array]:
    """Gauss points on the boundaries of the median-dual cells.

    Returns:
        x (ns, 2), weights (ns,) [m], outward normals (ns, 2), owner node (ns,), dual-cell
        areas (N,).
    """
    dm, xg = cell_vertices(mesh)
    v = xg[dm]  # (nc, k, 2)
    nc, k, _ = v.shape
    c = v.mean(axis=1)  # centroid (vertex average: the centroid for triangles, centre for quads)
    mid = 0.5 * (v + np.roll(v, -1, axis=1))  # m_i between v_i and v_{i+1}
    mprev = np.roll(mid, 1, axis=1)  # m_{i-1}
    C = np.broadcast_to(c[:, None, :], v.shape)
    poly = np.stack([v, mid, C, mprev], axis=2)  # subcell of vertex i: (nc, k, 4, 2)
    px, py = poly[..., 0], poly[..., 1]
    signed = 0.5 * np.sum(px * np.roll(py, -1, 2) - np.roll(px, -1, 2) * py, axis=2)  # (nc, k)
    a = poly
    b = np.roll(poly, -1, axis=2)
    t, wt = np.polynomial.legendre.leggauss(npts)
    t = 0.5 * (t + 1.0)
    wt = 0.5 * wt
    d = b - a  # (nc, k, 4, 2)
    length = np.linalg.norm(d, axis=-1)
    sign = np.sign(signed)[..., None]
    normal = sign[..., None] * np.stack([d[..., 1], -d[..., 0]], -1) / length[..., None]
    x = a[..., None, :] + t[:, None] * d[..., None, :]  # (nc, k, 4, npts, 2)
    w = length[..., None] * wt
    owner = np.broadcast_to(dm[:, :, None, None], w.shape)
    nrm = np.broadcast_to(normal[..., None, :], x.shape)
    areas = np.bincount(dm.ravel(), weights=np.abs(signed).ravel(), minlength=len(xg))
    return x.reshape(-1, 2), w.ravel(), nrm.reshape(-1, 2), owner.ravel(), areas


def scni_points(degree: int) -> int:
    """Gauss points per dual-cell edge of SCNI for a quadrature degree."""
    return max(2, (degree + 2) // 2)


def scni_operators(mesh: Any, space: Any, npts: int = 2) -> PointOperators:
    """SCNI operators (2.15)-(2.16) at the nodes: smoothed gradients, dual-cell weights.

    grad~ phi_J(x_I) = (1/A_I) oint_{dOmega_I} phi_J n dGamma, with ``npts`` Gauss points per
    dual-cell edge (exact for the linear field: the patch test is passed to round-off).
    """
    x, w, n, owner, areas = _median_dual_segments(mesh, npts)
    nodes = space.node_coordinates()
    if len(areas) != len(nodes):
        raise InputError("SCNI needs the meshfree nodes to be the mesh vertices (default nodes)")
    phi_s = space.operators(point_quadrature(x, w)).phi  # (ns, N)
    grads = []
    for k in range(2):  # d = 2
        S = sp.csr_array(
            (w * n[:, k] / areas[owner], (owner, np.arange(len(w)))), shape=(len(nodes), len(w))
        )
        grads.append(sp.csr_array(S @ phi_s))
    return from_csr(space.nodal_matrix(), tuple(grads), areas)


def split_facet_quadrature(mesh: Any, facets: Any, npts: int) -> Quadrature:
    """Gauss points on the two halves of each facet (``npts`` each): the boundary rule of SCNI.

    The boundary edges of the median-dual cells are facet halves; integrating the weak
    form's boundary terms (Nitsche, Lagrange, tractions) at the same points keeps the SCNI
    integration constraint (2.17)-(2.19) exact with respect to them.
    """
    facets = np.asarray(facets, dtype=np.int32)
    fq1 = facet_quadrature(mesh, facets, 1)  # one point per facet: its normal
    ends = mesh.geometry.x[dolfinx.mesh.entities_to_geometry(mesh, mesh.topology.dim - 1, facets)]
    a, b = ends[:, 0, :2], ends[:, 1, :2]
    m = 0.5 * (a + b)
    t, wt = np.polynomial.legendre.leggauss(npts)
    t, wt = 0.5 * (t + 1.0), 0.5 * wt
    x = np.concatenate(
        [a[:, None] + t[:, None] * (m - a)[:, None], m[:, None] + t[:, None] * (b - m)[:, None]],
        axis=1,
    )
    half = 0.5 * np.linalg.norm(b - a, axis=1)
    w = np.repeat(half, 2 * npts) * np.tile(np.concatenate([wt, wt]), len(facets))
    n = np.repeat(fq1.normal, 2 * npts, axis=0)
    q = point_quadrature(x.reshape(-1, 2), w, 2 * npts - 1)
    return dataclasses.replace(q, normal=n)


def boundary_quadrature(mesh: Any, degree: int, exclude: Any = ()) -> Quadrature:
    """Facet quadrature on the exterior facets of the mesh, minus the facets ``exclude``."""
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    facets = dolfinx.mesh.exterior_facet_indices(mesh.topology)
    facets = np.setdiff1d(facets, np.asarray(exclude, dtype=np.int32)).astype(np.int32)
    return facet_quadrature(mesh, facets, degree)


def vci_correct(
    op: PointOperators,
    boundary: PointOperators,
    normal: Array,
    reduce: Callable[[Array], Array] | None = None,
) -> PointOperators:
    """Linear VCI: test gradients + xi_I on supp(phi_I) so that sum_q w grad phi_I = oint phi_I n.

    xi_Ik = (oint phi_I n_k - sum_q w_q d_k phi_I(x_q)) / sum_{q in supp I} w_q.

    ``reduce`` (distributed runs): sums per-node columns (n, k) over the ranks (owners and
    ghosts alike, :func:`dolfinx_meshfree.distributed.node_sums`): the three integrals of
    node I are sums over the points of its support, which may lie on several ranks.
    """
    d = op.gdim
    mask = op.index >= 0
    idx = op.index[mask]
    wq = np.broadcast_to(op.w[:, None], mask.shape)[mask]
    bmask = boundary.index >= 0
    bidx = boundary.index[bmask]
    sums = [np.bincount(idx, weights=wq, minlength=op.n)]
    for k in range(d):  # d <= 3
        sums.append(np.bincount(
            idx, weights=(op.values[..., 1 + k] * op.w[:, None])[mask], minlength=op.n
        ))
        bterm = (boundary.values[..., 0] * (boundary.w * normal[:, k])[:, None])[bmask]
        sums.append(np.bincount(bidx, weights=bterm, minlength=op.n))
    sums = np.stack(sums, axis=1)
    if reduce is not None:
        sums = reduce(sums)
    cover = sums[:, 0]
    values = op.values.copy()
    for k in range(d):  # d <= 3
        domain, surface = sums[:, 1 + 2 * k], sums[:, 2 + 2 * k]
        with np.errstate(invalid="ignore", divide="ignore"):
            xi = np.where(cover > 0, (surface - domain) / cover, 0.0)
        values[..., 1 + k][mask] += xi[idx]
    return PointOperators(index=op.index, values=values, w=op.w, n=op.n)


def integration_operators(
    technique: str,
    mesh: Any,
    space: Any,
    degree: int,
    grid_cells: tuple[int, ...] = (),
    vci_exclude: Any = (),
    distributed: bool = False,
) -> tuple[PointOperators, PointOperators, Quadrature]:
    """Test and trial operators of an integration ``technique`` (module docstring).

    ``distributed``: the caller assembles across ranks (``gauss`` and ``vci`` on the owned
    cells are parallel in this version; :func:`quadrature.cell_quadrature`; VCI's per-node
    integrals are summed over the ranks).

    ``vci_exclude``: facets left out of the VCI boundary integral -- those where the test
    functions are taken to vanish (strongly imposed Dirichlet facets): the constraint is then
    the one of the discrete weak form, sum_q w grad phi_I = int_{Gamma_t} phi_I n.

    Returns:
        (test, trial, quadrature); test is trial except for VCI.
    """
    from dolfinx_meshfree.spaces import FESpace

    if technique not in INTEGRATIONS:
        raise InputError(f"integration={technique!r}: choose one of {', '.join(INTEGRATIONS)}")
    if technique not in ("gauss", "vci") and (
        isinstance(space, FESpace) or not hasattr(space, "settings")
    ):
        raise InputError(
            f"integration={technique} is for meshfree spaces; FE and coupled spaces use "
            "integration=gauss (or vci)"
        )
    if distributed and technique not in ("gauss", "vci"):
        raise SerialOnlyError(f"integration={technique} is serial-only in this version; use "
                              "integration=gauss or vci, or run without mpiexec")
    if technique in ("gauss", "vci"):
        quad = cell_quadrature(mesh, degree, distributed=distributed)
    elif technique == "grid":
        quad = grid_quadrature(mesh, degree, grid_cells)
    elif technique == "stress-points":
        quad = stress_point_quadrature(mesh)
    elif technique == "nodal":
        from dolfinx_meshfree.meshfree import settings_radii

        nodes = space.node_coordinates()
        quad = point_quadrature(
            nodes, nodal_weights(mesh, nodes, settings_radii(nodes, nodes, space.settings))
        )
    else:  # scni
        op = scni_operators(mesh, space, scni_points(degree))
        return op, op, point_quadrature(space.node_coordinates(), op.w)
    op = space.operators(quad)
    if technique == "vci":
        bq = boundary_quadrature(mesh, degree + 1, vci_exclude)
        reduce = None
        if distributed:  # per-node sums over the ranks; a rank may have no boundary point
            from dolfinx_meshfree.distributed import dof_layout, node_sums

            index_map = dof_layout(space, 1).index_map
            reduce = lambda v: node_sums(index_map, v)  # noqa: E731
        elif bq.size == 0:  # every facet strongly constrained: sum_q w grad phi_I = 0
            bq = point_quadrature(quad.x[:1], np.zeros(1))
            bq = dataclasses.replace(bq, normal=np.zeros((1, quad.x.shape[1])))
        return vci_correct(op, space.operators(bq), bq.normal, reduce), op, quad
    return op, op, quad
