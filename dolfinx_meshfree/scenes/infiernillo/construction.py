"""El Infiernillo construction: the built dam's stress and the law's state at it (thesis §4.4).

**Staged construction** (the GEFDYN construction run of the thesis is not available).
Sequential lifts by a soft-element activation scheme on the fixed mesh: the section is cut
into ``lifts`` horizontal layers by cell centroid; at lift k the cells of layers <= k are
active, the others keep a stiffness ``soft`` times smaller and no weight; the weight of layer k
is applied and one linear drained solve gives the increment, with the tangent of Hujeux's
nonlinear elasticity K = K_i (p/p_ref)^n, G = G_i (p/p_ref)^n (docs/hujeux.md) at the current
stress (|p| floored at ``p_floor``); stress increments are added at every point (soft ones
too), so the sum is in discrete equilibrium with the full weight to round-off (reported as
``construction_residual``). A coupled run adds a last stage with the reservoir traction and
int p0 div w (buoyancy and seepage forces): the construction is in effective stress. On more
than one MPI rank each lift is solved on the u-p driver's distributed algebra (MUMPS) and
each rank keeps the stresses of its own points (docs/parallel.md, "The dam under MPI").

**Start of the law.** Hujeux zones start over-consolidated at the construction stress
(:meth:`~dolfinx_meshfree.materials.hujeux.Hujeux.consolidated_state`); points in tension and
points the consistent start cannot hold keep the linear elastic rockfill stand-in (zone
``tension-cap``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse.linalg as spla

from dolfinx_meshfree.materials.hooke import isotropic_tensor
from dolfinx_meshfree.parallel import on_every_rank
from dolfinx_meshfree.scenes.infiernillo.case import (
    G_STD,
    ZONES,
    Parameters,
    water_traction,
    zone_laws,
)

__all__ = [
    "construct", "initial_law_state", "start_law", "static_base_reaction", "tension_points",
]

Array = npt.NDArray[np.float64]


def _elastic_parameters(laws: dict[str, Any], zq: npt.NDArray[np.int64]):
    """Per point K_ref, G_ref [Pa], exponent n, |p_ref| [Pa] of the construction tangent."""
    K, G, n, pref = (np.zeros(len(zq)) for _ in range(4))
    for z, name in enumerate(ZONES):
        law, sel = laws[name], zq == z
        if hasattr(law, "k"):  # Hujeux: K = k (p/pref)^n
            K[sel], G[sel], n[sel], pref[sel] = law.k, law.g, law.n, abs(law.pref)
        else:  # Hooke
            mu = law.E / (2 * (1 + law.nu))
            K[sel], G[sel], n[sel], pref[sel] = law.E / (3 * (1 - 2 * law.nu)), mu, 0.0, 1.0
    return K, G, n, pref


def construct(
    p: Parameters, tm: Any, space: Any, quad: Any, op: Any, laws: dict, zq: npt.NDArray[np.int64],
    rho: float | Array, p0: Array | None = None,
) -> tuple[Array, dict[str, float]]:
    """Initial effective stress (nq, 3, 3) [Pa] of the built dam and construction diagnostics.

    See the module text for the scheme. The base is fixed (strong: ``space`` must be
    interpolating, as all the thesis's methods are). ``rho``: mixture density [kg/m^3], one
    value or per point (nq,). ``p0``: initial pore pressure at the points (nq,) [Pa] of a
    coupled run (None: drained): the last stage ("impoundment", with the reservoir traction if
    ``reservoir``) adds the effective-stress load int p0 div w, so that sigma' - p0 1 is in
    discrete equilibrium with the weight and the water.
    """
    from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector, matrix_plan
    from dolfinx_meshfree.quadrature import facet_quadrature
    from dolfinx_meshfree.solvers.boundary import boundary_nodes, facet_load

    nq, d = quad.size, 2
    comm = tm.mesh.comm
    Kref, Gref, n, pref = _elastic_parameters(laws, zq)
    ncell = tm.mesh.topology.index_map(tm.mesh.topology.dim).size_local  # owned cells
    counts = np.bincount(quad.cell, minlength=ncell)
    y_cell = np.bincount(quad.cell, quad.x[:, 1], minlength=ncell) / np.maximum(counts, 1)
    height = comm.allreduce(float(tm.mesh.geometry.x[:, 1].max()), op=_mpi().MAX)
    layer = np.minimum((y_cell[quad.cell] / height * p.lifts).astype(int), p.lifts - 1)
    base = boundary_nodes(tm, space, "base")
    fixed = np.concatenate([base * d, base * d + 1])
    la = _algebra(space, comm)
    free = la.free_dofs(fixed, op.n * d)
    is_u = np.ones(free.size, dtype=bool)
    pattern = matrix_plan(op, op)
    sigma = np.zeros((nq, 3, 3))
    gvec = np.array([0.0, -G_STD])
    rho_col = np.reshape(rho, (-1, 1)) if np.ndim(rho) else rho
    pore = p0 is not None and bool(np.any(p0))
    stages = list(range(p.lifts)) + (["reservoir"] if p.reservoir or pore else [])
    for k in stages:
        active = np.ones(nq, bool) if k == "reservoir" else layer <= k
        pm = np.maximum(-np.trace(sigma, axis1=1, axis2=2) / 3.0, p.p_floor)
        fac = (pm / pref) ** n * np.where(active, 1.0, p.soft)
        K, G = Kref * fac, Gref * fac
        C = isotropic_tensor(K - 2.0 * G / 3.0, G)  # (nq, 3, 3, 3, 3)
        a = np.zeros((nq, d, 1 + d, d, 1 + d))
        a[:, :, 1:, :, 1:] = C[:, :d, :d, :d, :d]
        Kmat = assemble_matrix(op, op, a, pattern)
        if k == "reservoir":
            F = np.zeros(op.n * d)
            if p.reservoir:
                fq = facet_quadrature(tm.mesh, tm.facets("upstream_face"), 3)
                F += facet_load(space.operators(fq), water_traction(p)(fq.x, fq.normal))
            if pore:  # int p0 div w: buoyancy and seepage forces on the skeleton
                f = np.zeros((nq, d, 1 + d))
                f[:, :, 1:] = p0[:, None, None] * np.eye(d)
                F += assemble_vector(op, f)
        else:
            f = np.zeros((nq, d, 1 + d))
            f[:, :, 0] = rho_col * gvec[None, :] * (layer == k)[:, None]
            F = assemble_vector(op, f)
        du = np.zeros(op.n * d)
        du[free] = _solve(la, Kmat[free][:, free], la.accumulate(F)[free], free)
        _, gu = op.interpolate(du.reshape(-1, d))
        eps = np.zeros((nq, 3, 3))
        eps[:, :d, :d] = 0.5 * (gu + np.swapaxes(gu, 1, 2))
        sigma = sigma + np.einsum("qijkl,qkl->qij", C, eps)
    # equilibrium of the summed stresses with the weight (and water) on the free DOFs
    f = np.zeros((nq, d, 1 + d))
    f[:, :, 0] = -rho_col * gvec[None, :]
    f[:, :, 1:] = sigma[:, :d, :d]
    if pore:
        f[:, :, 1:] -= p0[:, None, None] * np.eye(d)
    R = assemble_vector(op, f)
    f_w = np.zeros((nq, d, 1 + d))
    f_w[:, :, 0] = -rho_col * gvec[None, :]
    weight = la.field_norms(la.accumulate(assemble_vector(op, f_w))[free], is_u, free)[0]
    if p.reservoir:
        fq = facet_quadrature(tm.mesh, tm.facets("upstream_face"), 3)
        R -= facet_load(space.operators(fq), water_traction(p)(fq.x, fq.normal))
    residual = float(la.field_norms(la.accumulate(R)[free], is_u, free)[0] / weight)
    sigma_yy_min = float(sigma[:, 1, 1].min()) if nq else np.inf
    info = {
        "construction_residual": residual,
        "base_sigma_yy_min": float(comm.allreduce(sigma_yy_min, op=_mpi().MIN)),
    }
    return sigma, info


def _mpi() -> Any:
    from dolfinx_meshfree._host import MPI

    return MPI


def _algebra(space: Any, comm: Any) -> Any:
    """The u-p driver's algebra (``solvers.algebra``) of the displacement DOFs of ``space``.

    One rank: the serial one (scipy); more: :class:`~dolfinx_meshfree.solvers.algebra.
    DistributedAlgebra` on the space's index map (docs/parallel.md, the dam).
    """
    from dolfinx_meshfree.solvers.algebra import SERIAL, DistributedAlgebra

    if comm.size == 1:
        return SERIAL
    from dolfinx_meshfree.distributed import dof_layout

    return DistributedAlgebra(dof_layout(space, 2))


def _solve(la: Any, K: Any, F: Array, free: npt.NDArray[np.int64]) -> Array:
    """K^-1 F on the free DOFs: SuperLU in serial (as before), MUMPS on an MPIAIJ on more ranks.

    Distributed: K holds this rank's partial sums of the free-free rows and columns of its
    local DOFs, F the whole (accumulated) load; the solution's ghost entries are their
    owners' (``DistributedFactor.solve``).
    """
    if not la.distributed:
        return spla.spsolve(K.tocsc(), F)
    factor = la.factor(K, free)
    try:
        return factor.solve(F)
    finally:
        factor.destroy()


def tension_points(sigma: Array, threshold: float = -1.0e3) -> npt.NDArray[np.bool_]:
    """Points whose largest principal stress is above ``threshold`` [Pa] (tension or ~zero).

    The elastic construction leaves such points near the crest (the cap over the softer core
    hangs on the shells; a coarse-mesh arching artefact: 59 of 1324 points for FEM Q1 on the
    default mesh). Hujeux cannot start there (its tension cut would return the stress at t = 0
    and its switch makes Newton stall), so they keep the linear elastic rockfill stand-in
    (zone ``tension-cap`` of the zoned law).
    """
    return np.linalg.eigvalsh(sigma)[:, -1] > threshold


def initial_law_state(law: Any, sigma0: Array, ocr: float = 1.0, comm: Any = None
                      ) -> tuple[dict[str, Array], dict[str, float]]:
    """Zoned law state at the construction stress (``consolidated_state`` for Hujeux zones).

    ``ocr``: over-consolidation ratio of the Hujeux zones (their elastic range at the start).
    ``comm``: the mesh's communicator of a distributed run (``sigma0``: this rank's points).

    Also reports how far one update with a zero strain increment moves the stress (0 for a
    consistent start) as ``initial_return`` [Pa] (the largest over the ranks).
    """
    def local() -> tuple[dict[str, Array], Array]:
        out: dict[str, Array] = {}
        for z, (name, zl) in enumerate(law.laws.items()):
            idx = law.points(z)
            if hasattr(zl, "consolidated_state"):  # Hujeux: over-consolidated
                st = zl.consolidated_state(sigma0[idx], ocr=ocr)
            else:
                st = zl.initial_state(sigma0[idx])
            out.update({f"{name}/{k}": v for k, v in st.items()})
        s1, _, _ = law.update(sigma0, out, np.zeros_like(sigma0))
        return out, s1

    out, s1 = on_every_rank(comm, local)
    moved = float(np.max(np.abs(s1 - sigma0))) if len(sigma0) else 0.0
    if comm is not None and comm.size > 1:
        moved = float(comm.allreduce(moved, op=_mpi().MAX))
    return out, {"initial_return": moved}


def start_law(p: Parameters, laws: dict[str, Any], zq: npt.NDArray[np.int64], sigma0: Array,
              comm: Any = None) -> tuple[Any, dict[str, Array], dict[str, Any]]:
    """The zoned law of the run and its state at the construction stress.

    Hujeux: points in tension (:func:`tension_points`) and points the consistent start cannot
    hold (one zero-increment update moves their stress by more than 1e-6 of max |sigma0|:
    effective stresses beyond the failure surfaces, e.g. the upstream core under the seepage
    force of a full reservoir in a coupled run) keep the linear elastic rockfill stand-in
    (zone ``tension-cap``); their counts are ``tension_points`` and ``inadmissible_points``.
    The drained default start has none of the second kind. A restart rebuilds the zones the
    same way from the checkpoint's sigma0 (the state at t = 0 is also what the compliant base's
    static reaction needs).

    ``comm``: a distributed run's communicator (``zq``, ``sigma0``: this rank's points): each
    point is decided on its rank, against the largest |sigma0| of the whole dam; the counts
    are summed over the ranks.
    """
    from dolfinx_meshfree.materials.zoned import Zoned

    def total(n: int) -> int:
        return int(comm.allreduce(int(n), op=_mpi().SUM)) if distributed else int(n)

    distributed = comm is not None and comm.size > 1
    zq = zq.copy()
    info: dict[str, Any] = {}
    if p.law != "hujeux":
        law = Zoned(laws, zq)
        st, inf = initial_law_state(law, sigma0, comm=comm)
        return law, st, {**info, **inf}
    tens = tension_points(sigma0)
    zq[tens] = len(ZONES)
    info["tension_points"] = total(tens.sum())
    laws = {**laws, "tension-cap": zone_laws(dataclasses.replace(p, law="elastic"))["rockfill"]}
    law = Zoned(laws, zq)
    st, inf = initial_law_state(law, sigma0, p.ocr, comm)
    s1, _, _ = law.update(sigma0, st, np.zeros_like(sigma0))
    scale = float(np.abs(sigma0).max()) if len(sigma0) else 0.0
    if distributed:
        scale = float(comm.allreduce(scale, op=_mpi().MAX))
    moved = np.abs(s1 - sigma0).max(axis=(1, 2), initial=0.0) > 1e-6 * scale
    info["inadmissible_points"] = total(moved.sum())
    if info["inadmissible_points"]:  # every rank alike (a collective follows)
        zq[moved] = len(ZONES)
        law = Zoned(laws, zq)
        st, inf = initial_law_state(law, sigma0, p.ocr, comm)
    return law, st, {**info, **inf}


def static_base_reaction(s: Any, state: Any) -> Array:
    """Constant nodal loads (N_u d,): the static residual of the built dam ``state``.

    The driver's own residual (static: no inertia, damping or time terms) at U = 0, sigma0,
    p0, weight and water. On the base DOFs it is minus the reaction of the fixed construction
    base; elsewhere it is round-off (1e-14 of the weight, the construction being in discrete
    equilibrium). Applied as a constant load (``Model.nodal_loads`` is subtracted from R_u) it
    keeps the dam exactly at rest on the dashpots without input: the residual is then exactly
    zero, not round-off.
    """
    from dolfinx_meshfree.solvers import dynamic as dyn

    s0 = dataclasses.replace(s, options=dataclasses.replace(s.options, mode="static"),
                             damping=None)
    ev = dyn.evaluate(s0, state, state.U, state.P, 1.0, 0.0, {}, tangent=False)
    return np.array(ev.R[:s.nu_dofs])
