"""One Newton/Newmark driver for drained, quasi-static and dynamic u-p problems on any spaces.

Total Lagrangian on Omega_0 (thesis §3.5): the operators of the displacement space and of the
pressure space (FE or meshfree, equal order or Taylor-Hood) are built once per run at the cell
quadrature points; every Newton iteration evaluates the pointwise forms of
:mod:`dolfinx_meshfree.physics.biot` (momentum (3.115), fluid mass (3.117)) after the
stress update of :mod:`dolfinx_meshfree.physics.stress_update`, and the one assembler of
:mod:`dolfinx_meshfree.assembly` turns them into the residual and the consistent tangent

    [ K_uu  K_up ] [dU]     [R_u]
    [ K_pu  K_pp ] [dP] = - [R_p]          (3.146), mass equation not rescaled

(``scipy.sparse.block_array``). Modes (:class:`Options.mode`) switch terms off, the code is the
same: ``dynamic`` (inertia, GN22 for u), ``quasi-static`` (no inertia; the solid velocity of
dJ/dt from GN11 on u with the same theta) and ``static`` (no time derivative at all; drained
only). A problem without a pressure space is drained / single-phase.

Newton (3.146)-(3.152): ``full`` re-assembles the tangent every iteration; ``modified`` (the
thesis's choice, L10467) assembles and factorises it once per step. Convergence needs both

* increments (3.151): ||dU|| <= tol_increment ||U_{n+1} - U_n|| + atol * U_scale and the same
  for P (the thesis's ||U|| is replaced by the step change, as the digest advises, because U is
  total in TL), and
* residuals (3.152): ||R_u|| <= tol_residual ||R_u^0|| + atol * R_scale, same for R_p,

with Euclidean norms over the free DOFs; the scales are the largest step change / first
residual met so far in the run (so a step that changes nothing converges at once). Defaults:
tol_increment = tol_residual = 1e-8, atol = 1e-12. A step that does not converge in
``max_iterations`` (or produces NaN) is halved and retried from the committed state, up to
``max_halvings`` times; then :class:`~dolfinx_meshfree.errors.NewtonDivergence`.

Cell integrals come from the one assembler (``backend="custom"``) or, for FE spaces, from the
UFL forms of :mod:`dolfinx_meshfree.solvers.dynamic_fem` assembled by dolfinx
(``backend="dolfinx"``, same stress update through quadrature functions); everything else
(boundary terms, Newton, Newmark) is shared, and both give the same trajectory to round-off
(tests/test_dynamic_backends.py).

Quadrature-point arrays (effective Cauchy stress, law state, Grad u) are committed only when a
step converges. The initial acceleration comes from equilibrium at t = 0, a_0 = -M^-1 R(u_0)
(prescribed DOFs: zero).

Boundary terms (:mod:`dolfinx_meshfree.solvers.boundary`): displacement and pressure (strong
for interpolating spaces, Nitsche/penalty otherwise with the terms of
:mod:`dolfinx_meshfree.solvers.static`, linearised about the reference state), total traction
and inflow on facet quadratures, Lysmer-Kuhlemeyer dashpots, Rayleigh damping
C = alpha M + beta K_0 (K_0: tangent at the initial state), and an imposed base acceleration
a_b(t) entering the momentum balance as the body force -rho a_b of the relative motion (rigid
base, displacements relative to it; Darcy keeps gravity only, as the thesis drops fluid inertia).

Inf-sup (documented here, tested in tests/test_dynamic_undrained.py): in the undrained /
incompressible limit (K^ dt -> 0, beta_w -> 0) the u-p system is a saddle point. Taylor-Hood
(fem-p2/fem-p1, fem-q2/fem-q1) is stable. Equal order (P1/P1, Q1/Q1, every meshfree space with
the same nodes and basis for u and p, the thesis's choice) is not, and shows pressure
oscillations near drained boundaries at early times; ``stabilization="projection"`` adds the
polynomial-pressure-projection term of Bochev-Dohrmann / White-Borja (2008) to the mass
equation, tau int (pdot - Pi pdot)(q - Pi q), Pi the L2 projection onto constants per
integration cell, tau = stab_factor / (2 mu) (mu: shear modulus), which restores stability for
linear equal-order bases and vanishes for a cell-wise constant pressure rate.
"""

from __future__ import annotations

import dataclasses
import logging
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import MPI, PETSc
from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector, sparsity
from dolfinx_meshfree.errors import InputError, NewtonDivergence
from dolfinx_meshfree.physics.biot import BiotParameters, mass_forms, momentum_forms
from dolfinx_meshfree.physics.stress_update import RATES, update_stress
from dolfinx_meshfree.quadrature import cell_quadrature, facet_quadrature
from dolfinx_meshfree.solvers.boundary import (
    Absorbing,
    Displacement,
    Flux,
    Pressure,
    Traction,
    absorbing_matrix,
    facet_load,
)
from dolfinx_meshfree.solvers.linear import to_petsc
from dolfinx_meshfree.solvers.newmark import (
    Newmark,
    gn11_correct,
    gn11_predict,
    gn22_correct,
    gn22_predict,
    tangent_coefficients,
)
from dolfinx_meshfree.spaces import is_interpolating

__all__ = ["Model", "Options", "Result", "Setup", "State", "initial_state", "setup", "simulate"]

log = logging.getLogger(__name__)
Array = npt.NDArray[np.float64]
MODES = ("dynamic", "quasi-static", "static")


@dataclass(frozen=True)
class Model:
    """What is solved: mesh, spaces, material and boundary data.

    Attributes:
        tm: Tagged integration mesh (Omega_0).
        u_space: Scalar space of each displacement component (FE or meshfree).
        law: Constitutive law (``update``, ``initial_state``; ``C`` for Nitsche and Rayleigh).
        params: :class:`~dolfinx_meshfree.physics.biot.BiotParameters` (SI).
        p_space: Scalar pressure space; None: drained / single phase.
        displacements, tractions, pressures, fluxes, absorbing: boundary data.
        sigma0: Initial effective Cauchy stress at the points, (nq, 3, 3) or None (zero).
        p0: Initial pore-pressure coefficients (N_p,) or None (zero).
    """

    tm: Any
    u_space: Any
    law: Any
    params: BiotParameters
    p_space: Any = None
    displacements: Sequence[Displacement] = ()
    tractions: Sequence[Traction] = ()
    pressures: Sequence[Pressure] = ()
    fluxes: Sequence[Flux] = ()
    absorbing: Sequence[Absorbing] = ()
    sigma0: Array | None = None
    p0: Array | None = None


@dataclass(frozen=True)
class Options:
    """How it is solved (defaults documented in the module docstring)."""

    mode: str = "dynamic"  # dynamic | quasi-static | static
    rate: str = "small"  # one of stress_update.RATES; "small" = small-strain model
    scheme: Newmark = Newmark()
    newton: str = "full"  # full | modified
    tol_increment: float = 1e-8
    tol_residual: float = 1e-8
    atol: float = 1e-12
    max_iterations: int = 25
    max_halvings: int = 6
    quad_degree: int = 2
    dirichlet: str = "auto"  # auto | strong | nitsche | penalty
    nitsche_alpha: float = 100.0
    rayleigh: tuple[float, float] = (0.0, 0.0)  # (alpha [1/s], beta [s])
    base_acceleration: Callable[[float], Array] | None = None  # t -> (d,) [m/s^2]
    stabilization: str = "none"  # none | projection
    stab_factor: float = 1.0
    backend: str = "custom"  # custom (the one assembler) | dolfinx (UFL cell integrals, FE)
    quiet: bool = False

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"mode={self.mode!r}: choose one of {', '.join(MODES)}")
        if self.rate not in RATES:
            raise InputError(f"rate={self.rate!r}: choose one of {', '.join(RATES)}")
        if self.newton not in ("full", "modified"):
            raise InputError(f"newton={self.newton!r}: choose full or modified")
        if self.dirichlet not in ("auto", "strong", "nitsche", "penalty"):
            raise InputError(f"dirichlet={self.dirichlet!r}: choose auto|strong|nitsche|penalty")
        if self.backend not in ("custom", "dolfinx"):
            raise InputError(f"backend={self.backend!r}: choose custom or dolfinx")
        if self.stabilization not in ("none", "projection"):
            raise InputError(f"stabilization={self.stabilization!r}: choose none or projection")

    @property
    def finite(self) -> bool:
        """Finite-strain geometric terms (every rate but ``small``)."""
        return self.rate != "small"


@dataclass
class State:
    """Committed state at time t (coefficients and quadrature-point arrays)."""

    t: float
    U: Array  # (N_u, d)
    V: Array
    A: Array
    P: Array  # (N_p,) (empty when drained)
    Pd: Array
    sigma: Array  # (nq, 3, 3) effective Cauchy stress
    law_state: dict[str, Array]
    grad_u: Array  # (nq, d, d)


@dataclass
class Setup:
    """Operators and constant matrices of a run (built once: total Lagrangian)."""

    model: Model
    options: Options
    quad: Any
    opu: Any
    opp: Any
    patterns: dict[str, sp.csr_array]
    mass: sp.csr_array  # (N_u d)^2 consistent mass
    damping: sp.csr_array | None  # Rayleigh + dashpots
    nitsche_u: list  # [(fop, a, bc, fq)]
    nitsche_p: list
    strong_u: list  # [(dofs, node coords, comps, bc)]
    strong_p: list
    facet_tr: list  # [(fop, fq, bc)]
    facet_fx: list
    stab: sp.csr_array | None
    nu_dofs: int
    np_dofs: int
    timings: dict[str, float] = field(default_factory=dict)
    cells: Any = None  # cell-integral backend; None: the one assembler (see Options.backend)

    @property
    def coupled(self) -> bool:
        """True when a pressure field is solved for."""
        return self.opp is not None


@dataclass
class Result:
    """History of a run: output times, recorded quantities, Newton statistics."""

    times: list[float]
    records: list[Any]
    iterations: list[int]  # Newton iterations (solves) per accepted step
    residuals: list[list[tuple[float, float]]]  # per step: (||R_u||, ||R_p||) per iteration
    state: State
    setup: Setup
    timings: dict[str, float]

    @property
    def newton_iterations(self) -> int:
        """Total Newton iterations."""
        return int(sum(self.iterations))


def _boundary_nodes(tm: Any, space: Any, group: str) -> npt.NDArray[np.int64]:
    """Nodes of ``space`` on the facets of ``group`` (FE: DOFs; meshfree: nodes on the facets).

    Meshfree clouds need not be the mesh vertices, so nodes are found geometrically (distance
    to the facet segments below 1e-9 of the mesh size; 2D meshes), not by vertex numbers.
    """
    from dolfinx_meshfree._host import dolfinx
    from dolfinx_meshfree.spaces import FESpace

    mesh = tm.mesh
    fdim = mesh.topology.dim - 1
    facets = tm.facets(group)
    if isinstance(space, FESpace):
        return dolfinx.fem.locate_dofs_topological(space.V, fdim, facets).astype(np.int64)
    d = mesh.geometry.dim
    if d != 2:
        raise NotImplementedError("meshfree strong boundary nodes: 2D meshes only")
    ends = mesh.geometry.x[dolfinx.mesh.entities_to_geometry(mesh, fdim, facets)][:, :, :d]
    a, b = ends[:, 0], ends[:, -1]  # (nf, 2): straight facets
    X = space.node_coordinates()
    ab = b - a
    s = np.einsum("nfk,fk->nf", X[:, None, :] - a[None], ab) / np.einsum("fk,fk->f", ab, ab)
    s = np.clip(s, 0.0, 1.0)
    closest = a[None] + s[..., None] * ab[None]
    dist = np.linalg.norm(X[:, None, :] - closest, axis=2).min(axis=1)
    scale = np.ptp(mesh.geometry.x[:, :d], axis=0).max()
    return np.flatnonzero(dist <= 1e-9 * scale).astype(np.int64)


def _cell_projection(op: Any, quad: Any) -> sp.csr_array:
    """tau-free projection-stabilisation matrix Phi^T W Phi - B^T |c|^-1 B (constants per cell)."""
    phi = op.phi
    nq = quad.size
    cells, inv = np.unique(quad.cell, return_inverse=True)
    Cc = sp.csr_array((np.ones(nq), (inv, np.arange(nq))), shape=(len(cells), nq))
    W = sp.diags_array(quad.w)
    B = Cc @ W @ phi
    vol = Cc @ quad.w
    return sp.csr_array(phi.T @ W @ phi - B.T @ sp.diags_array(1.0 / vol) @ B)


def setup(model: Model, options: Options) -> Setup:
    """Build the operators, patterns and constant matrices of a run."""
    t0 = time.perf_counter()
    mesh = model.tm.mesh
    d = mesh.geometry.dim
    if len(model.params.gravity) != d:
        raise InputError(f"gravity has {len(model.params.gravity)} components; the mesh is {d}D")
    if options.mode == "static" and model.p_space is not None:
        raise InputError("mode=static is drained only; use mode=quasi-static for u-p")
    quad = cell_quadrature(mesh, options.quad_degree)
    opu = model.u_space.operators(quad)
    opp = model.p_space.operators(quad) if model.p_space is not None else None
    timings = {"shape_functions": time.perf_counter() - t0}
    t0 = time.perf_counter()
    patterns = {"uu": sparsity(opu, opu)}
    if opp is not None:
        patterns.update(up=sparsity(opu, opp), pu=sparsity(opp, opu), pp=sparsity(opp, opp))
    nq = quad.size
    a = np.zeros((nq, d, 1 + d, d, 1 + d))
    for i in range(d):
        a[:, i, 0, i, 0] = model.params.rho
    mass = assemble_matrix(opu, opu, a, patterns["uu"])
    damping = None
    alpha, beta_r = options.rayleigh
    if alpha or beta_r:
        st = update_stress(
            np.zeros((nq, d, d)), np.zeros((nq, d, d)), _sigma0(model, nq), {}, model.law, "small"
        )
        a = np.zeros((nq, d, 1 + d, d, 1 + d))
        a[:, :, 1:, :, 1:] = st.A[:, :d, :d, :d, :d]
        K0 = assemble_matrix(opu, opu, a, patterns["uu"])
        damping = sp.csr_array(alpha * mass + beta_r * K0)
    qf = options.quad_degree + 1
    for bc in model.absorbing:
        fq = facet_quadrature(mesh, model.tm.facets(bc.group), qf)
        C = absorbing_matrix(model.u_space.operators(fq), fq.normal, bc)
        damping = C if damping is None else sp.csr_array(damping + C)
    facet_tr = []
    for bc in model.tractions:
        fq = facet_quadrature(mesh, model.tm.facets(bc.group), qf)
        facet_tr.append((model.u_space.operators(fq), fq, bc))
    facet_fx = []
    for bc in model.fluxes:
        fq = facet_quadrature(mesh, model.tm.facets(bc.group), qf)
        facet_fx.append((model.p_space.operators(fq), fq, bc))
    technique_u = options.dirichlet
    if technique_u == "auto":
        technique_u = "strong" if is_interpolating(model.u_space) else "nitsche"
    technique_p = options.dirichlet
    if technique_p == "auto" and model.p_space is not None:
        technique_p = "strong" if is_interpolating(model.p_space) else "nitsche"
    ncells = mesh.topology.index_map(mesh.topology.dim).size_local
    h = (quad.w.sum() / ncells) ** (1.0 / d)
    strong_u, strong_p, nitsche_u, nitsche_p = [], [], [], []
    from dolfinx_meshfree.solvers.static import _nitsche_terms

    for bc in model.displacements:
        if technique_u == "strong":
            nodes = _boundary_nodes(model.tm, model.u_space, bc.group)
            coords = model.u_space.node_coordinates()[nodes]
            strong_u.append((nodes, coords, bc))
        else:
            fq = facet_quadrature(mesh, model.tm.facets(bc.group), qf)
            fop = model.u_space.operators(fq)
            D = _elastic_tensor(model, quad.size)[:d, :d, :d, :d]
            E_scale = float(np.max(np.abs(D)))
            beta_n = options.nitsche_alpha * E_scale / h
            a, _ = _nitsche_terms(
                fop, fq.normal, D, bc.components, np.zeros((fq.size, d)), beta_n,
                technique_u == "penalty",
            )
            nitsche_u.append(
                (fop, fq, bc, D, beta_n, assemble_matrix(fop, fop, a), technique_u == "penalty")
            )
    for bc in model.pressures:
        if technique_p == "strong":
            nodes = _boundary_nodes(model.tm, model.p_space, bc.group)
            coords = model.p_space.node_coordinates()[nodes]
            strong_p.append((nodes, coords, bc))
        else:
            fq = facet_quadrature(mesh, model.tm.facets(bc.group), qf)
            fop = model.p_space.operators(fq)
            D = model.params.mobility * np.eye(d)[None, :, None, :]
            beta_n = options.nitsche_alpha * model.params.mobility / h
            a, _ = _nitsche_terms(
                fop, fq.normal, D, (0,), np.zeros((fq.size, 1)), beta_n,
                technique_p == "penalty",
            )
            nitsche_p.append(
                (fop, fq, bc, D, beta_n, assemble_matrix(fop, fop, a), technique_p == "penalty")
            )
    stab = None
    if options.stabilization == "projection" and opp is not None:
        mu = float(_elastic_tensor(model, quad.size)[0, 1, 0, 1])
        stab = sp.csr_array(options.stab_factor / (2.0 * mu) * _cell_projection(opp, quad))
    s = Setup(
        model, options, quad, opu, opp, patterns, mass, damping, nitsche_u, nitsche_p,
        strong_u, strong_p, facet_tr, facet_fx, stab, opu.n * d,
        0 if opp is None else opp.n, timings,
    )
    if options.backend == "dolfinx":
        from dolfinx_meshfree.solvers.dynamic_fem import DolfinxCells

        try:
            s.cells = DolfinxCells(s)
        except ValueError as err:
            raise InputError(f"{err} (got {type(model.u_space).__name__})") from None
    timings["assembly_setup"] = time.perf_counter() - t0
    return s


def _elastic_tensor(model: Model, nq: int) -> Array:
    """The law's elastic tensor C (3, 3, 3, 3): ``law.C`` or the mean initial tangent.

    Used only for scales (Nitsche parameter and flux, stabilisation tau), not in the physics.
    """
    C = getattr(model.law, "C", None)
    if C is not None:
        return np.asarray(C)
    sigma0 = _sigma0(model, nq)
    _, T, _ = model.law.update(sigma0, model.law.initial_state(sigma0), np.zeros((nq, 3, 3)))
    return np.asarray(T).mean(axis=0)


def _sigma0(model: Model, nq: int) -> Array:
    return np.zeros((nq, 3, 3)) if model.sigma0 is None else np.asarray(model.sigma0, float)


def initial_state(s: Setup) -> State:
    """State at t = 0: zero motion, sigma0, p0 (no acceleration yet, see :func:`simulate`)."""
    d = s.opu.gdim
    nq = s.quad.size
    z = np.zeros((s.opu.n, d))
    P = np.zeros(s.np_dofs) if s.model.p0 is None else np.asarray(s.model.p0, float).copy()
    sigma0 = _sigma0(s.model, nq)
    return State(
        0.0, z.copy(), z.copy(), z.copy(), P, np.zeros(s.np_dofs), sigma0,
        s.model.law.initial_state(sigma0), np.zeros((nq, d, d)),
    )


def _strong_values(s: Setup, t: float) -> tuple[npt.NDArray[np.int64], Array]:
    """Prescribed global DOFs (u blocked, then p offset by N_u d) and their values at t."""
    d = s.opu.gdim
    dofs, vals = [], []
    for nodes, coords, bc in s.strong_u:
        g = np.asarray(bc.value(coords, t), float).reshape(len(nodes), d)
        for i in bc.components:
            dofs.append(nodes * d + i)
            vals.append(g[:, i])
    for nodes, coords, bc in s.strong_p:
        dofs.append(s.nu_dofs + nodes)
        vals.append(np.asarray(bc.value(coords, t), float).reshape(len(nodes)))
    if not dofs:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    dofs_a, idx = np.unique(np.concatenate(dofs), return_index=True)
    return dofs_a, np.concatenate(vals)[idx]


def _nitsche_rhs(entries: list, t: float, c: int) -> Array | None:
    from dolfinx_meshfree.solvers.static import _nitsche_terms

    out = None
    for fop, fq, bc, D, beta_n, _, penalty in entries:
        if c == 1:
            g = np.asarray(bc.value(fq.x, t), float).reshape(fq.size, 1)
            comps = (0,)
        else:
            g = np.asarray(bc.value(fq.x, t), float).reshape(fq.size, c)
            comps = bc.components
        _, f = _nitsche_terms(fop, fq.normal, D, comps, g, beta_n, penalty)
        b = assemble_vector(fop, f)
        out = b if out is None else out + b
    return out


@dataclass
class Evaluation:
    """Residual, tangent and the pointwise stress update at one iterate."""

    R: Array
    K: sp.csr_array | None
    stress: Any
    grad_u: Array  # (nq, d, d) at the iterate


def _cells_custom(
    s: Setup, state: State, fields: tuple, predictor: dict, coefficients: tuple,
    params_m: BiotParameters, tangent: bool,
) -> tuple[Array, Array | None, dict | None, Any, Array]:
    """Cell integrals through the one assembler: (R_u, R_p, tangent blocks, stress, Grad u).

    ``fields`` = (U, V, A, P, Pdot) coefficients; ``coefficients`` = (c_mass, c_damping,
    c_storage) of the time scheme.
    """
    m, o = s.model, s.options
    d = s.opu.gdim
    U, V, A, P, Pd = fields
    c_mass, c_damp, c_store = coefficients
    # one interpolation for u, v and a: values (nq, 3d), gradients (nq, 3d, d)
    vals_u, grads_u = s.opu.interpolate(np.concatenate([U, V, A], axis=1))
    gu, gv = grads_u[:, :d], grads_u[:, d : 2 * d]
    st = update_stress(state.grad_u, gu, state.sigma, state.law_state, m.law, o.rate)
    p_q = gp_q = pd_q = None
    if s.coupled:
        vals_p, grads_p = s.opp.interpolate(np.stack([P, Pd], axis=1))
        p_q, gp_q, pd_q = vals_p[:, 0], grads_p[:, 0], vals_p[:, 1]
    accel = vals_u[:, 2 * d :] if o.mode == "dynamic" else None
    mom = momentum_forms(st, params_m, p=p_q, accel=accel, c_mass=c_mass, finite=o.finite)
    Ru = assemble_vector(s.opu, mom.packed())
    Rp = None
    if s.coupled:
        mass = mass_forms(
            gu, gv, p_q, pd_q, gp_q, m.params, c_damping=c_damp, c_storage=c_store,
            finite=o.finite,
        )
        Rp = assemble_vector(s.opp, mass.packed())
    blocks = None
    if tangent:
        blocks = {"uu": assemble_matrix(s.opu, s.opu, mom.packed_tangent("u"), s.patterns["uu"])}
        if s.coupled:
            blocks["up"] = assemble_matrix(s.opu, s.opp, mom.packed_tangent("p"), s.patterns["up"])
            blocks["pu"] = assemble_matrix(s.opp, s.opu, mass.packed_tangent("u"), s.patterns["pu"])
            blocks["pp"] = assemble_matrix(s.opp, s.opp, mass.packed_tangent("p"), s.patterns["pp"])
    return Ru, Rp, blocks, st, gu


def evaluate(
    s: Setup, state: State, U: Array, P: Array, dt: float, t: float, predictor: dict,
    tangent: bool = True,
) -> Evaluation:
    """Residual (N_u d + N_p,) and block tangent at the iterate (U, P) of the step to t.

    ``predictor`` holds the GN22/GN11 predictors of the step (``Ut``, ``Vt``, ``Pt``).
    """
    m, o = s.model, s.options
    d = s.opu.gdim
    co = tangent_coefficients(dt, o.scheme)
    if o.mode == "dynamic":
        V, A = gn22_correct(U, predictor["Ut"], predictor["Vt"], state.A, dt, o.scheme)
        c_damp = co.damping
    elif o.mode == "quasi-static":
        V = gn11_correct(U, predictor["Ut"], state.V, dt, o.scheme)
        A = np.zeros_like(U)
        c_damp = co.storage
    else:
        V, A, c_damp = np.zeros_like(U), np.zeros_like(U), 0.0
    params_m = m.params
    if o.base_acceleration is not None:
        ab = np.asarray(o.base_acceleration(t), float)
        params_m = dataclasses.replace(m.params, gravity=tuple(np.asarray(m.params.gravity) - ab))
    Pd = None
    if s.coupled:
        Pd = gn11_correct(P, predictor["Pt"], state.Pd, dt, o.scheme) if predictor else state.Pd
    c_store = co.storage if o.mode != "static" else 0.0
    cells = _cells_custom if s.cells is None else s.cells
    Ru, Rp, blocks, st, gu = cells(
        s, state, (U, V, A, P, Pd), predictor, (co.mass, c_damp, c_store), params_m, tangent
    )
    for fop, fq, bc in s.facet_tr:
        Ru -= facet_load(fop, np.asarray(bc.value(fq.x, fq.normal, t), float).reshape(fq.size, d))
    if s.damping is not None and o.mode != "static":
        Ru += s.damping @ V.ravel()
    for entry in s.nitsche_u:
        Ru += entry[5] @ U.ravel()
    if s.nitsche_u:
        Ru -= _nitsche_rhs(s.nitsche_u, t, d)
    R = Ru
    if s.coupled:
        for fop, fq, bc in s.facet_fx:
            Rp -= facet_load(fop, np.asarray(bc.value(fq.x, fq.normal, t), float).reshape(-1, 1))
        for entry in s.nitsche_p:
            Rp += entry[5] @ P
        if s.nitsche_p:
            Rp -= _nitsche_rhs(s.nitsche_p, t, 1)
        if s.stab is not None:
            Rp += s.stab @ Pd
        R = np.concatenate([Ru, Rp])
    K = None
    if tangent:
        Kuu = blocks["uu"]
        if s.damping is not None and o.mode != "static":
            Kuu = Kuu + c_damp * s.damping
        for entry in s.nitsche_u:
            Kuu = Kuu + entry[5]
        if s.coupled:
            Kpp = blocks["pp"]
            for entry in s.nitsche_p:
                Kpp = Kpp + entry[5]
            if s.stab is not None:
                Kpp = Kpp + co.storage * s.stab
            K = sp.csr_array(
                sp.block_array([[Kuu, blocks["up"]], [blocks["pu"], Kpp]], format="csr")
            )
        else:
            K = sp.csr_array(Kuu)
    return Evaluation(R, K, st, gu)


class _Factor:
    """LU factorisation (PETSc MUMPS) of the free-free tangent, reusable across iterations."""

    def __init__(self, K: sp.csr_array) -> None:
        self.M = to_petsc(K)
        self.ksp = PETSc.KSP().create(MPI.COMM_SELF)
        self.ksp.setOperators(self.M)
        self.ksp.setType("preonly")
        pc = self.ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType("mumps")
        self.x, self.b = self.M.createVecs()

    def solve(self, rhs: Array) -> Array:
        self.b.array[:] = rhs
        self.ksp.solve(self.b, self.x)
        if self.ksp.getConvergedReason() < 0:
            raise NewtonDivergence(
                "the tangent is singular (check boundary conditions, supports, or dt)"
            )
        return self.x.array.copy()

    def destroy(self) -> None:
        self.ksp.destroy()
        self.M.destroy()


def _restrict(K: sp.csr_array, free: npt.NDArray[np.int64]) -> sp.csr_array:
    return sp.csr_array(K[free][:, free])


class _Scales:
    """Run-wide scales of the absolute tolerances (largest first residual / step change)."""

    def __init__(self) -> None:
        self.r = np.zeros(2)
        self.x = np.zeros(2)


def _norms(v_free: Array, is_u: npt.NDArray[np.bool_]) -> Array:
    """Euclidean norms of the u and p parts of a free-DOF vector."""
    return np.array([np.linalg.norm(v_free[is_u]), np.linalg.norm(v_free[~is_u])])


def _step(
    s: Setup, state: State, dt: float, scales: _Scales
) -> tuple[State, int, list[tuple[float, float]]]:
    """One Newton-Newmark step from ``state``; raises _NoConvergence on failure."""
    o = s.options
    t = state.t + dt
    d = s.opu.gdim
    nu = s.nu_dofs
    if o.mode == "dynamic":
        Ut, Vt = gn22_predict(state.U, state.V, state.A, dt)
    elif o.mode == "quasi-static":
        Ut, Vt = gn11_predict(state.U, state.V, dt), None
    else:
        Ut, Vt = state.U.copy(), None
    Pt = gn11_predict(state.P, state.Pd, dt)
    predictor = {"Ut": Ut, "Vt": Vt, "Pt": Pt}
    x = np.concatenate([Ut.ravel(), Pt])
    fixed, vals = _strong_values(s, t)
    x[fixed] = vals
    free = np.setdiff1d(np.arange(x.size), fixed)
    is_u = free < nu
    x_n = np.concatenate([state.U.ravel(), state.P])
    factor = None
    history: list[tuple[float, float]] = []
    r0 = None
    dx_norm = None
    try:
        for it in range(o.max_iterations + 1):
            U, P = x[:nu].reshape(-1, d), x[nu:]
            need_K = o.newton == "full" or factor is None
            ev = evaluate(s, state, U, P, dt, t, predictor, tangent=need_K)
            r = _norms(ev.R[free], is_u)
            if not np.all(np.isfinite(r)):
                raise _NoConvergence(f"non-finite residual at iteration {it}")
            history.append((float(r[0]), float(r[1])))
            step_change = _norms((x - x_n)[free], is_u)
            scales.x = np.maximum(scales.x, step_change)
            if r0 is None:
                r0 = r
                scales.r = np.maximum(scales.r, r0)
                if not np.any(scales.r > 0):
                    break  # nothing to solve: zero residual since the start of the run
                if np.all(r <= o.atol * scales.r):
                    break  # the predictor is already the solution
            else:
                res_ok = np.all(r <= o.tol_residual * r0 + o.atol * scales.r)
                inc_ok = np.all(dx_norm <= o.tol_increment * step_change + o.atol * scales.x)
                if res_ok and inc_ok:
                    break
            if it == o.max_iterations:
                raise _NoConvergence(f"no convergence in {o.max_iterations} iterations")
            if need_K:
                if factor is not None:
                    factor.destroy()
                Kf = _restrict(ev.K, free)
                factor = _Factor(Kf)
            dx = factor.solve(-ev.R[free])
            if not np.all(np.isfinite(dx)):
                raise _NoConvergence("non-finite Newton increment")
            if it == 0:
                # residual references (3.152): the first residual, or the size of the linear
                # change the first increment makes in each equation (a field whose own residual
                # starts at zero, e.g. the mass equation under a mechanical load)
                for part in (is_u, ~is_u):
                    r0 = np.maximum(r0, _norms(Kf[:, part] @ dx[part], is_u))
                scales.r = np.maximum(scales.r, r0)
            x[free] += dx
            dx_norm = _norms(dx, is_u)
    except (np.linalg.LinAlgError, FloatingPointError) as err:
        raise _NoConvergence(str(err)) from err
    finally:
        if factor is not None:
            factor.destroy()
    U, P = x[:nu].reshape(-1, d), x[nu:]
    if o.mode == "dynamic":
        V, A = gn22_correct(U, Ut, Vt, state.A, dt, o.scheme)
    elif o.mode == "quasi-static":
        V, A = gn11_correct(U, Ut, state.V, dt, o.scheme), state.A
    else:
        V, A = state.V, state.A
    Pd = gn11_correct(P, Pt, state.Pd, dt, o.scheme) if s.coupled else state.Pd
    new = State(t, U, V, A, P, Pd, ev.stress.sigma, ev.stress.state, ev.grad_u)
    return new, it, history


class _NoConvergence(Exception):
    pass


def _initial_acceleration(s: Setup, state: State) -> Array:
    """a_0 = -M^-1 R(u_0, p_0, t = 0) on the free DOFs, zero on prescribed ones (3.20)."""
    nu = s.nu_dofs
    o = dataclasses.replace(s.options, mode="static")
    s0 = dataclasses.replace(s, options=o, damping=None)
    ev = evaluate(s0, state, state.U, state.P, 1.0, 0.0, {}, tangent=False)
    Ru = ev.R[:nu]
    if s.damping is not None:
        Ru = Ru + s.damping @ state.V.ravel()
    fixed, _ = _strong_values(s, 0.0)
    free = np.setdiff1d(np.arange(nu), fixed[fixed < nu])
    A = np.zeros(nu)
    if np.any(Ru[free]):
        f = _Factor(_restrict(s.mass, free))
        try:
            A[free] = f.solve(-Ru[free])
        finally:
            f.destroy()
    return A.reshape(-1, s.opu.gdim)


def simulate(
    model: Model,
    options: Options,
    times: Sequence[float] | Array,
    record: Callable[[State, Setup], Any] | None = None,
    state: State | None = None,
    prepared: Setup | None = None,
) -> Result:
    """Run the steps t_0 = 0 -> times[0] -> times[1] ... (variable steps allowed).

    Args:
        model: Mesh, spaces, material, boundary data.
        options: Mode, rate, scheme, Newton and boundary-technique choices.
        times: Increasing end times of the steps [s].
        record: Called with each accepted output state; its results are in ``records``
            (also called once at t = 0).
        state: Start state (default :func:`initial_state`, with a_0 from equilibrium).
        prepared: A :func:`setup` of the same model and options to reuse.

    Raises:
        NewtonDivergence: a step failed even after ``max_halvings`` halvings.
    """
    t_start = time.perf_counter()
    s = prepared or setup(model, options)
    if state is None:
        state = initial_state(s)
        if options.mode == "dynamic":
            state.A = _initial_acceleration(s, state)
    times = np.asarray(times, dtype=float)
    if times.size and (times[0] <= state.t or np.any(np.diff(times) <= 0)):
        raise InputError("simulate: times must increase and start after the initial time")
    records = [record(state, s)] if record else []
    out_times, iterations, residuals = [state.t], [], []
    scales = _Scales()
    bar = _progress(len(times), options.quiet)
    t_solve = 0.0
    try:
        for t_target in times:
            pending = [t_target - state.t]
            depth = [0]
            while pending:
                dt = pending.pop(0)
                lvl = depth.pop(0)
                t0 = time.perf_counter()
                try:
                    new, its, hist = _step(s, state, dt, scales)
                except _NoConvergence as err:
                    if lvl >= options.max_halvings:
                        raise NewtonDivergence(
                            f"Newton did not converge at t = {state.t + dt:.6g} s ({err}) after "
                            f"{lvl} step halvings (dt = {dt:.3g} s); reduce dt, use "
                            "newton=full, or check the loads and boundary conditions"
                        ) from None
                    log.info("halving dt = %g at t = %g: %s", dt, state.t, err)
                    pending[:0] = [dt / 2, dt / 2]
                    depth[:0] = [lvl + 1, lvl + 1]
                    continue
                finally:
                    t_solve += time.perf_counter() - t0
                state = new
                iterations.append(its)
                residuals.append(hist)
            state.t = float(t_target)
            out_times.append(state.t)
            if record:
                records.append(record(state, s))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    timings = dict(s.timings)
    timings["steps"] = t_solve
    timings["total"] = time.perf_counter() - t_start
    return Result(out_times, records, iterations, residuals, state, s, timings)


def _progress(n: int, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=n, unit="step", leave=False)
