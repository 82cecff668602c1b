"""Meshfree spaces coupled with finite elements at the Dirichlet boundary (an essential-BC space).

**Coupling with finite elements at the boundary**, thesis (1.46)-(1.53) [BEL 95]. With the P1
(or Q1) hats N_I of the integration mesh and a set F of "FE nodes", the ramp is

    1 - R(x) = sum_{K in F} N_K(x)      (so R = 0 on the FE region, 1 outside its first row)

which is (1.48)-(1.49) with Gamma_M the nodes of the interface elements not in F, and the
coupled shape functions of every node I are (1.47), (1.50)-(1.51):

    Ntilde_I = (1 - R) N_I + R phi_I,
    dNtilde_I = -dR N_I + (1 - R) dN_I + dR phi_I + R dphi_I,

with the smoothed ramp Rtilde = R^2 (3 - 2R), dRtilde = 6 R (1 - R) dR (1.52)-(1.53) on
request. Sum_I Ntilde_I x_I = x, so linear consistency is kept; on the facets of the FE
region Ntilde_I = N_I, so essential data are imposed strongly at the FE nodes.

* ``fe-line`` (the thesis's technique, Fig. 1.14): F = the nodes on the Dirichlet boundary
  only, so the FE region is the boundary itself (Omega_F = Gamma_F: the 1D line elements)
  and the interface elements are the cells that touch it;
* ``fe-row`` (Belytschko): F = every vertex of the cells touching the Dirichlet boundary, so
  that row of 2D cells is pure FE and the next row is the interface.

``exclude=True`` removes the FE nodes from the meshfree neighbourhoods (supports truncated at
Gamma_F, thesis remark L2092-2114); meshfree functions are then evaluated only where R > 0,
with ``auto_enlarge`` on (points near Gamma_F may otherwise see too few meshfree nodes).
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
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.integration import point_quadrature
from dolfinx_meshfree.quadrature import Quadrature
from dolfinx_meshfree.spaces.base import PointOperators, from_csr

__all__ = ["COUPLINGS", "CoupledSpace", "coupled_space", "vertex_space"]

Array = npt.NDArray[np.float64]
COUPLINGS = ("fe-line", "fe-row")


def vertex_space(mesh: Any):
    """The P1 (triangles) or Q1 (quadrilaterals) scalar FE space and its DOF -> node map."""
    from dolfinx_meshfree.spaces import fe_space

    cell = mesh.topology.cell_type.name
    fe = fe_space(mesh, "fem-p1" if cell == "triangle" else "fem-q1")
    dof_to_node = np.empty(fe.n, dtype=np.int64)
    nc = mesh.topology.index_map(mesh.topology.dim).size_local
    dof_to_node[fe.V.dofmap.list[:nc].ravel()] = mesh.geometry.dofmaps[0][:nc].ravel()
    return fe, dof_to_node


@dataclass(frozen=True)
class CoupledSpace:
    """Meshfree space coupled with P1/Q1 elements near the Dirichlet boundary (module doc).

    Attributes:
        fe: The vertex FE space of the integration mesh.
        dof_to_node: FE DOF -> node index (N,).
        meshfree: The meshfree space (on ``mf_nodes`` of the full node set).
        mf_nodes: Node indices of the meshfree space's nodes (Nmf,).
        fe_nodes: Boolean mask (N,) of the FE nodes F.
        nodes: All node coordinates (N, d) (the mesh vertices).
        smooth: Use the smoothed ramp (1.52).
    """

    fe: Any
    dof_to_node: npt.NDArray[np.int64]
    meshfree: Any
    mf_nodes: npt.NDArray[np.int64]
    fe_nodes: npt.NDArray[np.bool_]
    nodes: Array
    smooth: bool

    @property
    def n(self) -> int:
        """Number of scalar basis functions (one per node)."""
        return len(self.nodes)

    def ramp(self, quad: Quadrature) -> tuple[sp.csr_array, tuple[sp.csr_array, ...], Array, Array]:
        """FE hats in node numbering, R (nq,) and grad R (nq, d) (smoothed if requested)."""
        fop = self.fe.operators(quad)
        P = sp.csr_array(
            (np.ones(self.fe.n), (np.arange(self.fe.n), self.dof_to_node)),
            shape=(self.fe.n, self.n),
        )
        phi = sp.csr_array(fop.phi @ P)
        dphi = tuple(sp.csr_array(g @ P) for g in fop.dphi)
        f = self.fe_nodes.astype(float)
        R = np.clip(1.0 - phi @ f, 0.0, 1.0)
        dR = -np.stack([g @ f for g in dphi], axis=1)
        if self.smooth:
            R, dR = R**2 * (3.0 - 2.0 * R), (6.0 * R * (1.0 - R))[:, None] * dR
        return phi, dphi, R, dR

    def operators(self, quad: Quadrature) -> PointOperators:
        """Coupled shape functions (1.47) and gradients (1.50)-(1.51) at the points."""
        phi_fe, dphi_fe, R, dR = self.ramp(quad)
        nq = quad.size
        active = np.flatnonzero(R > 1e-14)
        emb = sp.csr_array(
            (np.ones(len(self.mf_nodes)), (np.arange(len(self.mf_nodes)), self.mf_nodes)),
            shape=(len(self.mf_nodes), self.n),
        )
        rows = sp.csr_array(
            (np.ones(len(active)), (active, np.arange(len(active)))), shape=(nq, len(active))
        )
        if len(active):
            mop = self.meshfree.operators(point_quadrature(quad.x[active], quad.w[active]))
            phi_mf = sp.csr_array(rows @ mop.phi @ emb)
            dphi_mf = tuple(sp.csr_array(rows @ g @ emb) for g in mop.dphi)
        else:
            phi_mf = sp.csr_array((nq, self.n))
            dphi_mf = tuple(sp.csr_array((nq, self.n)) for _ in dphi_fe)
        D = sp.diags_array
        phi = D(1.0 - R) @ phi_fe + D(R) @ phi_mf
        dphi = tuple(
            D(-dR[:, k]) @ phi_fe
            + D(1.0 - R) @ dphi_fe[k]
            + D(dR[:, k]) @ phi_mf
            + D(R) @ dphi_mf[k]
            for k in range(len(dphi_fe))
        )
        return from_csr(sp.csr_array(phi), tuple(sp.csr_array(g) for g in dphi), quad.w)

    def node_coordinates(self) -> Array:
        """Node coordinates (N, d)."""
        return self.nodes

    def nodal_matrix(self) -> sp.csr_array:
        """Ntilde_J(x_I).

        Delta on FE nodes (R = 0), phi_J(x_I) elsewhere (R = 1 at non-F vertices).
        """
        emb = sp.csr_array(
            (np.ones(len(self.mf_nodes)), (np.arange(len(self.mf_nodes)), self.mf_nodes)),
            shape=(len(self.mf_nodes), self.n),
        )
        sel = sp.csr_array(
            (np.ones(len(self.mf_nodes)), (self.mf_nodes, np.arange(len(self.mf_nodes)))),
            shape=(self.n, len(self.mf_nodes)),
        )
        mf = sel @ self.meshfree.nodal_matrix() @ emb
        keep = (~self.fe_nodes).astype(float)
        return sp.csr_array(sp.diags_array(keep) @ mf + sp.diags_array(1.0 - keep))


def _dirichlet_nodes(tm: Any, groups: Sequence[str]) -> npt.NDArray[np.int64]:
    mesh = tm.mesh
    fdim = mesh.topology.dim - 1
    facets = np.concatenate([tm.facets(g) for g in groups]) if groups else np.zeros(0, np.int32)
    return np.unique(dolfinx.mesh.entities_to_geometry(mesh, fdim, facets.astype(np.int32)))


def coupled_space(
    tm: Any,
    space: Any,
    groups: Sequence[str],
    technique: str,
    smooth: bool = True,
    exclude: bool = False,
) -> CoupledSpace:
    """Couple meshfree ``space`` (nodes = mesh vertices) with FE at the Dirichlet ``groups``."""
    from dolfinx_meshfree.spaces.meshfree_space import meshfree_space

    if technique not in COUPLINGS:
        raise InputError(f"dirichlet={technique!r}: couplings are {', '.join(COUPLINGS)}")
    if not hasattr(space, "settings"):
        raise InputError(
            f"dirichlet={technique} couples a meshfree space with FE; FE spaces use strong"
        )
    mesh = tm.mesh
    nodes = space.node_coordinates()
    if len(nodes) != mesh.geometry.x.shape[0]:
        raise InputError(f"dirichlet={technique} needs the meshfree nodes to be the mesh vertices")
    fe, dof_to_node = vertex_space(mesh)
    b0 = _dirichlet_nodes(tm, groups)
    fe_nodes = np.zeros(len(nodes), dtype=bool)
    fe_nodes[b0] = True
    if technique == "fe-row":  # every vertex of the cells touching the Dirichlet boundary
        nc = mesh.topology.index_map(mesh.topology.dim).size_local
        cells = mesh.geometry.dofmaps[0][:nc]
        touch = fe_nodes[cells].any(axis=1)
        fe_nodes[np.unique(cells[touch])] = True
    if exclude:
        mf_nodes = np.flatnonzero(~fe_nodes)
        # truncated supports starve the points near Gamma_F: enlarge them there (logged)
        settings = dataclasses.replace(space.settings, auto_enlarge=True)
        mf = meshfree_space(nodes[mf_nodes], settings)
    else:
        mf_nodes = np.arange(len(nodes))
        mf = space
    return CoupledSpace(
        fe=fe,
        dof_to_node=dof_to_node,
        meshfree=mf,
        mf_nodes=mf_nodes,
        fe_nodes=fe_nodes,
        nodes=nodes,
        smooth=smooth,
    )
