"""Quadrature stage: physical points and weights on the integration mesh Omega_0.

Cell rules use basix's default Gauss-Jacobi / Gauss-Legendre schemes, so that a UFL form with
``dx(metadata={"quadrature_degree": q})`` integrates at exactly the same points: that is what
lets the custom assembler equal dolfinx to round-off. Points are ordered cell-major
(``q = local_cell * n_ref + k``) over the cells *owned* by this process.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree._host import basix, dolfinx
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.parallel import require_serial

__all__ = ["Quadrature", "cell_quadrature", "facet_quadrature", "geometry_jacobian"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Quadrature:
    """Quadrature points of Omega_0 (or of part of its boundary).

    Attributes:
        x: Physical points, shape (nq, gdim) [m].
        w: Reference weight times |det J| (cells) or times the facet Jacobian (facets),
            shape (nq,) [m^d or m^(d-1)].
        cell: Owning cell (local index), shape (nq,).
        X: Reference coordinates of the point in its owning cell, shape (nq, tdim).
        degree: Polynomial degree integrated exactly on affine cells.
        normal: Outward unit normal, shape (nq, gdim), for facet rules; None for cells.
    """

    x: Array
    w: Array
    cell: npt.NDArray[np.int32]
    X: Array
    degree: int
    normal: Array | None = None

    @property
    def size(self) -> int:
        """Number of points nq."""
        return len(self.w)


def _coordinate_element(mesh: dolfinx.mesh.Mesh) -> basix.finite_element.FiniteElement:
    cmap = mesh.geometry.cmaps[0]
    return basix.create_element(
        basix.ElementFamily.P, mesh.basix_cell(), cmap.degree, basix.LagrangeVariant(cmap.variant)
    )


def geometry_jacobian(
    mesh: dolfinx.mesh.Mesh, cells: npt.NDArray[np.int32], X: Array
) -> tuple[Array, Array]:
    """Physical points and Jacobians dx/dX at reference points ``X`` (nq, tdim) of ``cells``.

    Returns:
        x (nq, gdim) and J (nq, gdim, tdim).
    """
    tab = _coordinate_element(mesh).tabulate(1, X)  # (1 + tdim, nq, nnodes, 1)
    xg = mesh.geometry.x[mesh.geometry.dofmaps[0][cells]][:, :, : mesh.geometry.dim]
    x = np.einsum("qa,qai->qi", tab[0, :, :, 0], xg)
    J = np.einsum("jqa,qai->qij", tab[1:, :, :, 0], xg)
    return x, J


def cell_quadrature(
    mesh: dolfinx.mesh.Mesh,
    degree: int,
    cells: npt.NDArray[np.int32] | None = None,
    distributed: bool = False,
) -> Quadrature:
    """Gauss points of the owned cells (or of ``cells``), thesis §2.2.2.1 on the "maillage".

    Args:
        mesh: Integration mesh (affine triangles or bilinear quadrilaterals, any gdim >= tdim).
        degree: Quadrature degree (basix default scheme), >= 1.
        cells: Local cell indices; default all owned cells.
        distributed: The caller is parallel-aware (it assembles by global DOF numbers and
            reduces point sums over ranks, :mod:`dolfinx_meshfree.distributed`); without it a
            mesh on more than one rank is refused.
    """
    if degree < 1:
        raise InputError(f"quad_degree={degree}: must be an integer >= 1")
    if not distributed:  # every assembly path starts here: the net for API users under MPI
        require_serial("the custom assembler (quadrature of a distributed mesh)", mesh.comm)
    tdim = mesh.topology.dim
    if cells is None:
        cells = np.arange(mesh.topology.index_map(tdim).size_local, dtype=np.int32)
    Xr, wr = basix.make_quadrature(mesh.basix_cell(), degree)
    nr = len(wr)
    cell = np.repeat(np.asarray(cells, dtype=np.int32), nr)
    X = np.tile(Xr, (len(cells), 1))
    x, J = geometry_jacobian(mesh, cell, X)
    if J.shape[1] == J.shape[2]:
        detJ = np.abs(np.linalg.det(J))
    else:  # manifold: sqrt(det(J^T J))
        detJ = np.sqrt(np.abs(np.linalg.det(np.einsum("qki,qkj->qij", J, J))))
    return Quadrature(x=x, w=np.tile(wr, len(cells)) * detJ, cell=cell, X=X, degree=degree)


def facet_quadrature(
    mesh: dolfinx.mesh.Mesh, facets: npt.NDArray[np.int32], degree: int
) -> Quadrature:
    """Gauss points on boundary ``facets`` (local indices) with outward unit normals.

    Each facet is integrated from its (unique) owning cell; the reference facet rule of basix is
    mapped into that cell's reference coordinates, so FE bases can be tabulated at ``X``.
    Only exterior facets of owned cells are kept (each facet counted once in parallel).
    """
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    f2c = mesh.topology.connectivity(tdim - 1, tdim)
    c2f = mesh.topology.connectivity(tdim, tdim - 1)
    if c2f is None:
        mesh.topology.create_connectivity(tdim, tdim - 1)
        c2f = mesh.topology.connectivity(tdim, tdim - 1)
    n_owned = mesh.topology.index_map(tdim).size_local
    facets = np.asarray(facets, dtype=np.int32)
    cells = f2c.array[f2c.offsets[facets]].astype(np.int32)  # first (exterior: only) cell
    keep = cells < n_owned
    facets, cells = facets[keep], cells[keep]
    c2f_table = c2f.array.reshape(-1, c2f.offsets[1] - c2f.offsets[0])  # one cell type
    local = np.argmax(c2f_table[cells] == facets[:, None], axis=1).astype(np.int32)
    cell_type = mesh.basix_cell()
    ref_vertices = basix.geometry(cell_type)
    facet_vertices = basix.topology(cell_type)[tdim - 1]
    ref_normals = basix.cell.facet_outward_normals(cell_type)
    facet_type = basix.cell.sub_entity_type(cell_type, tdim - 1, 0)
    sr, wr = basix.make_quadrature(facet_type, degree)
    fv = ref_vertices[np.array(facet_vertices)]  # (nfacets, nv_f, tdim)
    # reference point of each (facet, k): v0 + sum_j s_j (v_{j+1} - v0)
    Xf = fv[:, None, 0, :] + np.einsum("kj,fjd->fkd", sr, fv[:, 1:, :] - fv[:, None, 0, :])
    nr = len(wr)
    X = Xf[local].reshape(-1, tdim)
    cell = np.repeat(cells, nr)
    x, J = geometry_jacobian(mesh, cell, X)
    # reference facet Jacobian (tdim, tdim-1) and physical tangent(s) -> facet measure
    dref = np.transpose(fv[:, 1:, :] - fv[:, :1, :], (0, 2, 1))[np.repeat(local, nr)]
    t = np.einsum("qij,qjk->qik", J, dref)  # (nq, gdim, tdim-1)
    if tdim == 2:
        jac = np.linalg.norm(t[:, :, 0], axis=1)
    else:
        jac = np.linalg.norm(np.cross(t[:, :, 0], t[:, :, 1]), axis=1)
    nref = ref_normals[np.repeat(local, nr)]
    n = np.einsum("qji,qj->qi", np.linalg.pinv(J), nref)  # J^{-T} n_ref
    n /= np.linalg.norm(n, axis=1)[:, None]
    return Quadrature(
        x=x, w=np.tile(wr, len(cells)) * jac, cell=cell, X=X, degree=degree, normal=n
    )
