"""Boundary data of the static solves and the dynamic u-p driver: what is prescribed where.

Mechanical (Gamma_u | Gamma_sigma) and hydraulic (Gamma_p | Gamma_phi) partitions are
independent, thesis (3.24)-(3.28). Values are functions of the reference point X (n, d) and the
time t [s]; multiply by a :mod:`~dolfinx_meshfree.solvers.time_curves` curve inside ``value``
for a load history. The static solves (:mod:`dolfinx_meshfree.solvers.static`, also Poisson:
the field and its flux) take the same classes and evaluate them at t = 0.

* :class:`Displacement` u_i = g_i(X, t) on a group (strong for interpolating spaces, Nitsche or
  penalty otherwise, :mod:`dolfinx_meshfree.solvers.nitsche`).
* :class:`Traction` total nominal traction T(X, N, t) per unit reference area (3.26) [Pa].
* :class:`Pressure` p = p^(X, t) (drained boundary) [Pa].
* :class:`Flux` inflow Phi = -Q.N per unit reference area (3.27) [m/s]; impermeable = omit it.
* :class:`Absorbing` Lysmer-Kuhlemeyer dashpots t = -rho (c_p (v.N) N + c_s (v - (v.N) N))
  (beyond the thesis; reference configuration, exact for small strain).
* :func:`incident_wave` the equivalent traction 2 rho (c_p (v_inc.N) N + c_s (v_inc - (v_inc.N)
  N)) of a plane wave arriving through an :class:`Absorbing` boundary with particle velocity
  v_inc(t) (Joyner-Chen / Lysmer): with the dashpot, the boundary traction is
  rho c (2 v_inc - v), exact for a plane wave at normal incidence. For an outcrop record
  a_out(t) (free-surface motion = twice the incident one) v_inc = (1/2) int a_out dt.

:func:`boundary_nodes` is the one finder of the nodes (FE: DOFs) of a space on a facet group,
for strong imposition by the static solver, the dynamic driver and the scenes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import dolfinx
from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector
from dolfinx_meshfree.spaces.base import PointOperators

__all__ = [
    "Absorbing",
    "Displacement",
    "Flux",
    "Pressure",
    "Traction",
    "absorbing_matrix",
    "boundary_nodes",
    "incident_wave",
]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Displacement:
    """u_i = value(X, t)[:, i] for i in ``components`` on boundary group ``group`` [m]."""

    group: str
    components: tuple[int, ...]
    value: Callable[[Array, float], Array]  # (n, d), t -> (n, d)


@dataclass(frozen=True)
class Traction:
    """Total nominal traction value(X, N, t) (n, d) [Pa] on ``group`` (3.26)."""

    group: str
    value: Callable[[Array, Array, float], Array]


@dataclass(frozen=True)
class Pressure:
    """Pore pressure p = value(X, t) (n,) [Pa] on ``group`` (3.25): a drained boundary."""

    group: str
    value: Callable[[Array, float], Array]


@dataclass(frozen=True)
class Flux:
    """Inflow value(X, N, t) (n,) [m/s] per unit reference area on ``group`` (3.27)."""

    group: str
    value: Callable[[Array, Array, float], Array]


@dataclass(frozen=True)
class Absorbing:
    """Lysmer-Kuhlemeyer viscous boundary on ``group``: density [kg/m^3], wave speeds [m/s]."""

    group: str
    rho: float
    cp: float
    cs: float


def absorbing_matrix(op: PointOperators, normal: Array, bc: Absorbing) -> sp.csr_array:
    """Dashpot matrix C_ab = int rho (c_p N N + c_s (1 - N N)) phi_a phi_b dGamma_0 (blocked)."""
    nq, d = normal.shape
    nn = np.einsum("qi,qj->qij", normal, normal)
    a = np.zeros((nq, d, 1 + d, d, 1 + d))
    a[:, :, 0, :, 0] = bc.rho * (bc.cp * nn + bc.cs * (np.eye(d) - nn))
    return assemble_matrix(op, op, a)


def incident_wave(bc: Absorbing, v_inc: Callable[[float], Array]) -> Traction:
    """Traction on ``bc.group`` of an incident plane wave of particle velocity v_inc(t) (d,).

    t = 2 rho (c_p (v_inc.N) N + c_s (v_inc - (v_inc.N) N)) [Pa], N the outward reference
    normal: together with the dashpots of ``bc`` the boundary transmits the incident wave and
    absorbs everything going out (the displacements are then total, not relative to a base).
    """

    def value(X: Array, N: Array, t: float) -> Array:
        v = np.asarray(v_inc(t), dtype=np.float64)
        vn = N @ v
        return 2.0 * bc.rho * (bc.cp * vn[:, None] * N + bc.cs * (v[None, :] - vn[:, None] * N))

    return Traction(bc.group, value)


def facet_load(op: PointOperators, values: Array) -> Array:
    """Vector int phi_a value dGamma_0 of pointwise values (nq, c) (tractions, inflow)."""
    nq, c = values.shape
    f = np.zeros((nq, c, op.values.shape[2]))
    f[:, :, 0] = values
    return assemble_vector(op, f)


def boundary_nodes(tm: Any, space: Any, group: str) -> npt.NDArray[np.int64]:
    """Sorted nodes of ``space`` (FE: DOFs) on the facets of the physical group ``group``.

    FE spaces: the DOFs located topologically on the facets. Meshfree spaces whose nodes are
    the mesh geometry nodes (the clouds of every scene): the geometry nodes of the facets.
    Other clouds (nodes not numbered like the mesh): the nodes within 1e-9 of the mesh size of
    a facet segment, found geometrically (2D meshes with straight facets). For a cloud of the
    mesh vertices both rules give the same set (tests/solvers/test_boundary_nodes.py).
    """
    from dolfinx_meshfree.spaces import FESpace

    mesh = tm.mesh
    fdim = mesh.topology.dim - 1
    facets = tm.facets(group)
    if isinstance(space, FESpace):
        return dolfinx.fem.locate_dofs_topological(space.V, fdim, facets).astype(np.int64)
    if getattr(space, "index_map", None) is not None:
        return _distributed_boundary_nodes(mesh, space, facets)
    X = space.node_coordinates()
    if _is_geometry_cloud(mesh, X):
        return np.unique(dolfinx.mesh.entities_to_geometry(mesh, fdim, facets)).astype(np.int64)
    return nodes_on_facets(mesh, facets, X)


def _distributed_boundary_nodes(
    mesh: Any, space: Any, facets: npt.NDArray[np.int32]
) -> npt.NDArray[np.int64]:
    """Local nodes of a distributed meshfree space on the facets of this rank (collective).

    The geometry nodes of the local facets, in the space's local numbering (a user cloud:
    its local nodes on the local facets, :func:`nodes_on_facets`); a node owned by a
    rank that does not hold one of its facets (its cells touch the group at that node only)
    is flagged to its owner by a reverse scatter of the index map, so every owner finds all
    its constrained nodes, as ``locate_dofs_topological`` does for FE; a forward scatter
    then gives each halo node its owner's answer (a halo node on the group whose facets
    are on other ranks only is constrained here too: the u-p driver needs owners and ghosts
    to agree, ``DistributedAlgebra.free_dofs``).
    """
    fdim = mesh.topology.dim - 1
    found = np.zeros(0, np.int64)
    if space.geometry_nodes is None:  # a user cloud: the local nodes on the local facets
        if len(facets):
            found = nodes_on_facets(mesh, facets, space.nodes)
    else:
        geo = np.unique(dolfinx.mesh.entities_to_geometry(mesh, fdim, facets))
        found = space.geometry_nodes[geo] if geo.size else found
    flags = dolfinx.la.vector(space.index_map, 1, dtype=np.float64)
    flags.array[:] = 0.0
    flags.array[found] = 1.0
    flags.scatter_reverse(dolfinx.la.InsertMode.add)
    flags.scatter_forward()  # and the owners' answer to the halo: every rank agrees
    return np.flatnonzero(flags.array > 0).astype(np.int64)


def _is_geometry_cloud(mesh: Any, X: Array) -> bool:
    """True if the cloud X (N, d) is the mesh geometry nodes, in the same order."""
    G = mesh.geometry.x[:, : X.shape[1]]
    return X.shape[0] == G.shape[0] and np.array_equal(X, G)


def nodes_on_facets(mesh: Any, facets: npt.NDArray[np.int32], X: Array) -> npt.NDArray[np.int64]:
    """Indices of the nodes X (N, 2) within 1e-9 of the mesh size of a (straight) facet."""
    d = mesh.geometry.dim
    if d != 2:
        raise NotImplementedError(
            "meshfree strong boundary nodes of a cloud that is not the mesh: 2D meshes only"
        )
    fdim = mesh.topology.dim - 1
    ends = mesh.geometry.x[dolfinx.mesh.entities_to_geometry(mesh, fdim, facets)][:, :, :d]
    a, b = ends[:, 0], ends[:, -1]  # (nf, 2): straight facets
    ab = b - a
    s = np.einsum("nfk,fk->nf", X[:, None, :] - a[None], ab) / np.einsum("fk,fk->f", ab, ab)
    s = np.clip(s, 0.0, 1.0)
    closest = a[None] + s[..., None] * ab[None]
    dist = np.linalg.norm(X[:, None, :] - closest, axis=2).min(axis=1)
    scale = np.ptp(mesh.geometry.x[:, :d], axis=0).max()
    return np.flatnonzero(dist <= 1e-9 * scale).astype(np.int64)
