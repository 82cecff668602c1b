"""Material interfaces by duplicated interface nodes, thesis §2.2.3.

Each sub-domain (a cell group of the integration mesh) gets its own meshfree space on the
vertices of its cells, so every interface node exists twice: the "principal" node in the first
sub-domain and a coinciding "fictitious" node in the second, each with its own DOFs (the
thesis's choice: a later jump of the field could be handled). Shape functions of one
sub-domain are evaluated only at that sub-domain's points (they do not see across the
interface), so a kink of the field at the interface is representable.

Continuity is restored by ``tie``:

* ``lagrange``: multipliers piecewise constant on the interface facets, int_f (u1 - u2) = 0
  (the thesis's weak continuity, L6716-6717);
* ``nodes``: d_fictitious = d_principal by elimination (exact for interpolating spaces at the
  nodes only; between nodes the two traces may differ).

``integration="vci"`` applies the linear VCI correction per sub-domain, with the sub-domain's
own boundary (outer facets minus the strongly constrained ones, plus the interface), so that
piecewise-linear fields are reproduced exactly (bi-material bar test).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import dolfinx
from dolfinx_meshfree.assembly import apply_dirichlet, assemble_matrix, assemble_vector, sparsity
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.integration import point_quadrature, vci_correct
from dolfinx_meshfree.materials.hooke import isotropic_tensor, lame_parameters
from dolfinx_meshfree.quadrature import cell_quadrature, facet_quadrature
from dolfinx_meshfree.solvers.linear import solve

__all__ = ["InterfaceSolution", "bimaterial_bar_builder", "solve_duplicated"]

Array = npt.NDArray[np.float64]


def bimaterial_bar_builder(
    gmsh, length: float, height: float, split: float, nx: int, ny: int, cell: str = "triangle"
) -> None:
    """[0, L] x [0, H] split at x = ``split``, structured, nx cells along x in total.

    Physical groups: zone1, zone2 (2D), left, right, bottom, top, interface (1D).
    """
    geo = gmsh.model.geo
    pts = [
        geo.addPoint(*xy, 0.0)
        for xy in [(0, 0), (split, 0), (length, 0), (length, height), (split, height), (0, height)]
    ]
    b1, b2 = geo.addLine(pts[0], pts[1]), geo.addLine(pts[1], pts[2])
    r = geo.addLine(pts[2], pts[3])
    t2, t1 = geo.addLine(pts[3], pts[4]), geo.addLine(pts[4], pts[5])
    left, itf = geo.addLine(pts[5], pts[0]), geo.addLine(pts[1], pts[4])
    s1 = geo.addPlaneSurface([geo.addCurveLoop([b1, itf, t1, left])])
    s2 = geo.addPlaneSurface([geo.addCurveLoop([b2, r, t2, -itf])])
    geo.synchronize()
    n1 = max(1, round(nx * split / length))
    for c, n in [(b1, n1), (t1, n1), (b2, nx - n1), (t2, nx - n1), (left, ny), (itf, ny), (r, ny)]:
        gmsh.model.mesh.setTransfiniteCurve(c, n + 1)
    for s in (s1, s2):
        gmsh.model.mesh.setTransfiniteSurface(s)
        if cell == "quadrilateral":
            gmsh.model.mesh.setRecombine(2, s)
    for name, dim, tags in [
        ("zone1", 2, [s1]),
        ("zone2", 2, [s2]),
        ("left", 1, [left]),
        ("right", 1, [r]),
        ("bottom", 1, [b1, b2]),
        ("top", 1, [t1, t2]),
        ("interface", 1, [itf]),
    ]:
        gmsh.model.addPhysicalGroup(dim, tags, name=name)
    gmsh.model.mesh.generate(2)


@dataclass(frozen=True)
class InterfaceSolution:
    """Coefficients (N_z, 2) per sub-domain, spaces, and cell operators per sub-domain."""

    coefficients: list[Array]
    spaces: list[Any]
    operators: list[Any]
    cells: list[npt.NDArray[np.int32]]


def _zone_boundary_facets(mesh: Any, cells: npt.NDArray[np.int32]) -> npt.NDArray[np.int32]:
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim, tdim - 1)
    c2f = mesh.topology.connectivity(tdim, tdim - 1)
    f = np.concatenate([c2f.links(c) for c in cells])  # small: one pass over the zone's cells
    uniq, count = np.unique(f, return_counts=True)
    return uniq[count == 1].astype(np.int32)


def _outward(mesh: Any, q: Any, cells: npt.NDArray[np.int32], facets) -> Array:
    """Normals of ``q`` (on ``facets``) made outward for the sub-domain of ``cells``."""
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    f2c = mesh.topology.connectivity(tdim - 1, tdim)
    inzone = np.zeros(mesh.topology.index_map(tdim).size_local, dtype=bool)
    inzone[cells] = True
    owner = np.array([[c for c in f2c.links(f) if inzone[c]][0] for f in facets])
    xg = mesh.geometry.x[:, :2]
    centre = xg[mesh.geometry.dofmaps[0][owner]].mean(axis=1)
    nr = q.size // len(facets)
    c = np.repeat(centre, nr, axis=0)
    sign = np.sign(np.einsum("qi,qi->q", q.normal, q.x - c))
    return q.normal * sign[:, None]


def solve_duplicated(
    tm: Any,
    method: str,
    settings: Any,
    zones: Sequence[str],
    materials: Sequence[tuple[float, float]],
    dirichlet: Sequence[Any],
    tractions: Sequence[Any],
    interface: str,
    quad_degree: int = 4,
    tie: str = "lagrange",
    integration: str = "gauss",
) -> InterfaceSolution:
    """Plane-strain elastostatics with one meshfree space per sub-domain (module docstring).

    Args:
        tm: Tagged mesh with cell groups ``zones`` and the facet group ``interface``.
        method: Meshfree method (interpolating: Dirichlet is strong).
        settings: Meshfree settings of ``method``.
        zones: Two cell-group names.
        materials: The (E, nu) of each of the ``zones``.
        dirichlet: :class:`~dolfinx_meshfree.solvers.boundary.Displacement` data on facet groups.
        tractions: :class:`~dolfinx_meshfree.solvers.boundary.Traction` data on facet groups.
        interface: Facet group between the zones.
        quad_degree: Cell quadrature degree (facets: + 1).
        tie: ``lagrange`` or ``nodes``.
        integration: ``gauss`` or ``vci``.
    """
    from dolfinx_meshfree.spaces import is_interpolating, make_space

    if tie not in ("lagrange", "nodes") or integration not in ("gauss", "vci"):
        raise InputError("tie: lagrange|nodes; integration: gauss|vci")
    if len(zones) != 2 or len(materials) != 2:
        raise InputError("give two zones and two (E, nu) materials")
    mesh = tm.mesh
    xg = mesh.geometry.x[:, :2]
    dm = mesh.geometry.dofmaps[0]
    spaces, ops, cells_z, nodes_z, Ks, bs = [], [], [], [], [], []
    strong_facets = np.concatenate([tm.facets(bc.group) for bc in dirichlet]) if dirichlet else []
    for zone, (E, nu) in zip(zones, materials, strict=True):
        cells = tm.cells(zone)
        nodes = np.unique(dm[cells])
        space = make_space(method, mesh, settings, nodes=xg[nodes])
        if not is_interpolating(space):
            raise InputError(
                "duplicated-node interfaces impose Dirichlet data strongly: use an "
                "interpolating space (--set interpolating=true, rpim, fem ...)"
            )
        q = cell_quadrature(mesh, quad_degree, cells)
        op = space.operators(q)
        test = op
        if integration == "vci":
            bf = np.setdiff1d(_zone_boundary_facets(mesh, cells), strong_facets).astype(np.int32)
            bq = facet_quadrature(mesh, bf, quad_degree + 1)
            bq = dataclasses.replace(bq, normal=_outward(mesh, bq, cells, bf))
            bop = space.operators(point_quadrature(bq.x, bq.w))
            test = vci_correct(op, bop, bq.normal)
        C = isotropic_tensor(*lame_parameters(E, nu))[:2, :2, :2, :2]
        a = np.zeros((q.size, 2, 3, 2, 3))
        a[:, :, 1:, :, 1:] = C
        Ks.append(assemble_matrix(test, op, a, sparsity(test, op)))
        b = np.zeros(space.n * 2)
        inzone = np.isin(np.arange(mesh.topology.index_map(2).size_local), cells)
        for tr in tractions:
            fq = facet_quadrature(mesh, tm.facets(tr.group), quad_degree + 1)
            keep = inzone[fq.cell]
            if keep.any():
                fop = space.operators(point_quadrature(fq.x[keep], fq.w[keep]))
                f = np.zeros((keep.sum(), 2, 3))
                f[:, :, 0] = tr.value(fq.x[keep], fq.normal[keep], 0.0)
                b += assemble_vector(fop, f)
        spaces.append(space)
        ops.append(op)
        cells_z.append(cells)
        nodes_z.append(nodes)
        bs.append(b)
    off = np.cumsum([0] + [2 * s.n for s in spaces])
    K = sp.csr_array(sp.block_diag(Ks, format="csr"))
    b = np.concatenate(bs)
    # strong Dirichlet data on every copy of a constrained node
    dofs, vals = [], []
    for bc in dirichlet:
        gnodes = np.unique(dolfinx.mesh.entities_to_geometry(mesh, 1, tm.facets(bc.group)))
        for z, nodes in enumerate(nodes_z):
            loc = np.flatnonzero(np.isin(nodes, gnodes))
            v = bc.value(xg[nodes[loc]], 0.0)
            for i in bc.components:
                dofs.append(off[z] + 2 * loc + i)
                vals.append(v[:, i])
    itf_nodes = np.unique(dolfinx.mesh.entities_to_geometry(mesh, 1, tm.facets(interface)))
    if tie == "nodes":  # fictitious DOFs = principal DOFs: K <- T^T K T
        n = K.shape[0]
        target = np.arange(n)
        l0 = np.flatnonzero(np.isin(nodes_z[0], itf_nodes))
        l1 = np.searchsorted(nodes_z[1], nodes_z[0][l0])
        for i in range(2):
            target[off[1] + 2 * l1 + i] = off[0] + 2 * l0 + i
        keep = np.unique(target)
        col = np.searchsorted(keep, target)
        T = sp.csr_array((np.ones(n), (np.arange(n), col)), shape=(n, len(keep)))
        Kr, br = sp.csr_array(T.T @ K @ T), T.T @ b
        if dofs:
            d = np.searchsorted(keep, target[np.concatenate(dofs)])
            Kr, br = apply_dirichlet(Kr, br, d, np.concatenate(vals))
        x = T @ solve(Kr, br)
    else:
        if dofs:
            K, b = apply_dirichlet(K, b, np.concatenate(dofs), np.concatenate(vals))
        itf = tm.facets(interface)
        fq = facet_quadrature(mesh, itf, quad_degree + 1)
        nr = fq.size // len(itf)
        Pf = sp.csr_array(
            (fq.w, (np.repeat(np.arange(len(itf)), nr), np.arange(fq.size))),
            shape=(len(itf), fq.size),
        )
        rows = []
        for z, sgn in ((0, 1.0), (1, -1.0)):
            phi = spaces[z].operators(point_quadrature(fq.x, fq.w)).phi
            rows.append(sgn * sp.csr_array(Pf @ phi))
        G = []
        for i in range(2):  # components
            blocks = []
            for z in range(2):
                n = spaces[z].n
                E_i = sp.csr_array(
                    (np.ones(n), (np.arange(n), 2 * np.arange(n) + i)), shape=(n, 2 * n)
                )
                blocks.append(rows[z] @ E_i)
            G.append(sp.hstack(blocks, format="csr"))
        G = sp.csr_array(sp.vstack(G, format="csr"))
        # multipliers act on free DOFs only (rows of constrained DOFs stay identities)
        if dofs:
            free = np.ones(K.shape[0])
            free[np.concatenate(dofs)] = 0.0
            Gfree = sp.csr_array(G @ sp.diags_array(free))
            q = -(G @ (b * (1 - free)))  # constrained values sit in b
        else:
            Gfree, q = G, np.zeros(G.shape[0])
        A = sp.block_array([[K, Gfree.T], [Gfree, None]], format="csr")
        x = solve(sp.csr_array(A), np.concatenate([b, q]))[: K.shape[0]]
    coefs = [x[off[z] : off[z + 1]].reshape(-1, 2) for z in range(2)]
    return InterfaceSolution(coefs, spaces, ops, cells_z)
