"""What the dynamic driver solves and how (Model, Options, State) and its once-per-run Setup.

Split from :mod:`dolfinx_meshfree.solvers.dynamic` (which re-exports these names): the
operators, sparsity patterns and constant matrices (mass, Rayleigh and dashpot damping,
Nitsche/penalty, projection stabilisation) are built here once per run (total Lagrangian).

Per-point material fields (:class:`~dolfinx_meshfree.physics.biot.BiotParameters` arrays of
shape (nq,) at the cell quadrature points of ``quad_degree``): the mass matrix uses rho per
point; the pressure Nitsche terms of a facet point use the values of its cell (quadrature-
weighted cell means of mobility and of the storage n0 beta_w + 1/M), so the Darcy consistency
terms and the penalty alpha (K^/h + h S/(theta dt)) follow the zones point by point. The
projection stabilisation tau = stab_factor / (2 mu) involves none of the fields; with a law that
has no constant ``C`` (zoned or nonlinear laws) mu is the cell mean of the shear modulus of the
initial tangent, so tau follows the zones too (a law with ``C``: one tau, as before).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.assembly import MatrixPlan, assemble_matrix, assemble_vector, matrix_plan
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.physics.stress_update import RATES, update_stress
from dolfinx_meshfree.quadrature import cell_quadrature, facet_quadrature
from dolfinx_meshfree.solvers.algebra import algebra as algebra_of
from dolfinx_meshfree.solvers.boundary import (
    Absorbing,
    Displacement,
    Flux,
    Pressure,
    Traction,
    absorbing_matrix,
    boundary_nodes,
)
from dolfinx_meshfree.solvers.mass import MASSES, blocked_diagonal, lumped_mass, lumping_rule
from dolfinx_meshfree.solvers.newmark import Newmark
from dolfinx_meshfree.solvers.nitsche import NitscheEntry, PressureNitsche, nitsche_terms
from dolfinx_meshfree.spaces import is_interpolating

__all__ = [
    "MODES", "Model", "Options", "Setup", "State", "check_distributed", "distributed_algebra",
    "initial_state", "setup", "strong_values",
]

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
        nodal_loads: Constant external force on the displacement DOFs, (N_u d,) blocked like U
            [N], e.g. the static base reaction of a compliant base; None: none.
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
    nodal_loads: Array | None = None


@dataclass(frozen=True)
class Options:
    """How it is solved (defaults documented in the module docstring)."""

    mode: str = "dynamic"  # dynamic | quasi-static | static
    rate: str = "small"  # one of stress_update.RATES; "small" = small-strain model
    scheme: Newmark = Newmark()
    newton: str = "full"  # full | modified
    solver: str = "auto"  # auto | linear | newton (solvers.linear_step: one solve per step)
    mass: str = "consistent"  # consistent | lumped | lumped-hrz (solvers.mass)
    # adaptive steps (quasi-static; dynamic.simulate): local error tolerance (0: off), the
    # first step and the largest step [s]
    adapt_tol: float = 0.0
    adapt_first: float = 1.0e-3
    adapt_max: float = float("inf")
    tol_increment: float = 1e-8
    tol_residual: float = 1e-8
    atol: float = 1e-12
    max_iterations: int = 25
    max_halvings: int = 6
    line_search: int = 3  # backtracking halvings of a Newton step that raises the residual
    start_steps: int = 2  # quasi-static alpha schemes: backward-Euler steps at the start
    quad_degree: int = 2
    dirichlet: str = "auto"  # auto | strong | nitsche | penalty
    nitsche_alpha: float = 100.0
    rayleigh: tuple[float, float] = (0.0, 0.0)  # (alpha [1/s], beta [s])
    base_acceleration: Callable[[float], Array] | None = None  # t -> (d,) [m/s^2]
    stabilization: str = "none"  # none | projection
    stab_factor: float = 1.0
    backend: str = "custom"  # custom (the one assembler) | dolfinx (UFL cell integrals, FE)
    quiet: bool = False
    # the distributed linear algebra (solvers.algebra) also on one rank; on a mesh of more
    # than one rank it is always used
    distributed: bool = False

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"mode={self.mode!r}: choose one of {', '.join(MODES)}")
        if self.rate not in RATES:
            raise InputError(f"rate={self.rate!r}: choose one of {', '.join(RATES)}")
        if self.start_steps < 0:
            raise InputError(f"start_steps={self.start_steps}: give 0 (none) or a positive count")
        if self.line_search < 0:
            raise InputError(f"line_search={self.line_search}: give 0 (off) or a positive count")
        if self.mass not in MASSES:
            raise InputError(f"mass={self.mass!r}: choose {' or '.join(MASSES)}")
        if self.mass != "consistent" and self.backend == "dolfinx":
            raise InputError("mass=lumped needs the custom assembler (assembler=custom)")
        if self.adapt_tol < 0 or (self.adapt_tol > 0 and not (
                0 < self.adapt_first <= self.adapt_max and self.mode == "quasi-static")):
            raise InputError(
                "adaptive steps: need adapt_tol > 0, 0 < first step <= largest step, and "
                "mode=quasi-static (u-p consolidation)"
            )
        if self.solver not in ("auto", "linear", "newton"):
            raise InputError(f"solver={self.solver!r}: choose auto, linear or newton")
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
    # alpha schemes: G(x_n), the averaged group of the residual at this state (None: not yet
    # computed; dynamic.committed_forces), (N_u d + N_p,)
    forces: Array | None = None
    dt: float = 0.0  # size of the step that produced this state [s] (0: an initial state)
    # (V, Pd) of the state before, for the variable-step shift of the alpha schemes' rates
    # (None: unknown or not smooth, e.g. right after the step load)
    rates_prev: tuple[Array, Array] | None = None


@dataclass(kw_only=True)
class Setup:
    """Operators and constant matrices of a run (built once: total Lagrangian; keywords only)."""

    model: Model
    options: Options
    quad: Any
    opu: Any
    opp: Any
    patterns: dict[str, MatrixPlan]  # "uu", "up", "pu", "pp": scatter plans of the blocks
    mass: sp.csr_array  # (N_u d)^2 mass: consistent, or diagonal with Options.mass = "lumped"
    damping: sp.csr_array | None  # Rayleigh + dashpots
    nitsche_u: list  # [NitscheEntry]
    nitsche_p: list  # [PressureNitsche]
    strong_u: list  # [(nodes, node coords, bc)]
    strong_p: list
    facet_tr: list  # [(fop, fq, bc)]
    facet_fx: list
    stab: sp.csr_array | None
    nu_dofs: int
    np_dofs: int
    timings: dict[str, float] = field(default_factory=dict)
    cells: Any = None  # cell-integral backend; None: the one assembler (see Options.backend)
    force_scale: float = 0.0  # ||M g||: the body load, a physical scale of R_u [N]
    flux_scale: float = 0.0  # ||gravity Darcy flux||: a physical scale of R_p [m^3/s]
    # residual.external_loads: the assembled tractions / inflow of the last two times
    load_cache: dict = field(default_factory=dict)
    strong_index: Any = None  # strong_values: (sorted prescribed DOFs, their first positions)
    # vectors, norms and factorisations (solvers.algebra): None is the serial algebra
    algebra: Any = None

    @property
    def coupled(self) -> bool:
        """True when a pressure field is solved for."""
        return self.opp is not None


def _cell_projection(op: Any, quad: Any, tau: Array | None = None) -> sp.csr_array:
    """Projection-stabilisation matrix Phi^T W Phi - B^T |c|^-1 B (constants per cell).

    ``tau``: None (tau-free, the caller scales) or a per-point scale (nq,) constant in each
    cell, giving sum_c tau_c (Phi_c^T W_c Phi_c - B_c^T B_c / |c|).
    """
    phi = op.phi
    nq = quad.size
    cells, inv = np.unique(quad.cell, return_inverse=True)
    Cc = sp.csr_array((np.ones(nq), (inv, np.arange(nq))), shape=(len(cells), nq))
    W = sp.diags_array(quad.w)
    B = Cc @ W @ phi
    vol = Cc @ quad.w
    if tau is None:
        return sp.csr_array(phi.T @ W @ phi - B.T @ sp.diags_array(1.0 / vol) @ B)
    tau_c = (Cc @ (quad.w * tau)) / vol
    Wt = sp.diags_array(quad.w * tau_c[inv])
    return sp.csr_array(phi.T @ Wt @ phi - B.T @ sp.diags_array(tau_c / vol) @ B)


def _cell_mean(values: Array, quad: Any) -> Array:
    """Quadrature-weighted mean of pointwise values over each point's cell, back at the points."""
    ncell = int(quad.cell.max()) + 1
    num = np.bincount(quad.cell, quad.w * values, minlength=ncell)
    den = np.bincount(quad.cell, quad.w, minlength=ncell)
    return (num / np.where(den > 0, den, 1.0))[quad.cell]


def _facet_values(values: Array, quad: Any, fq: Any) -> Array:
    """Per-point cell values (nq,) at facet points: the mean over the facet point's cell."""
    ncell = max(int(quad.cell.max()), int(fq.cell.max())) + 1
    num = np.bincount(quad.cell, quad.w * values, minlength=ncell)
    den = np.bincount(quad.cell, quad.w, minlength=ncell)
    if np.any(den[fq.cell] <= 0):
        raise InputError("a boundary facet's cell has no quadrature points")
    return (num / den)[fq.cell]


def setup(
    model: Model, options: Options, quad: Any = None, operators: tuple[Any, Any] | None = None
) -> Setup:
    """Build the operators, patterns and constant matrices of a run.

    Args:
        model: What is solved.
        options: How it is solved.
        quad: The cell quadrature of ``options.quad_degree`` if the caller has built it
            (default: built here); a scene that also needs it builds it once.
        operators: (u, p) PointOperators of ``model.u_space`` / ``model.p_space`` at ``quad``
            (p: None when drained), if the caller has built them; only with ``quad``.
    """
    t0 = time.perf_counter()
    mesh = model.tm.mesh
    d = mesh.geometry.dim
    if len(model.params.gravity) != d:
        raise InputError(f"gravity has {len(model.params.gravity)} components; the mesh is {d}D")
    if options.mode == "static" and model.p_space is not None:
        raise InputError("mode=static is drained only; use mode=quasi-static for u-p")
    if operators is not None and quad is None:
        raise InputError("setup: operators are given without their quadrature (pass quad)")
    distributed = options.distributed or mesh.comm.size > 1
    if distributed:  # before any collective: what the distributed algebra does not cover
        check_distributed(model, options)
    if quad is None:
        quad = cell_quadrature(mesh, options.quad_degree, distributed=distributed)
    model.params.check_points(
        quad.size, f"cell_quadrature(mesh, quad_degree={options.quad_degree}) has"
    )
    if operators is None:
        opu = model.u_space.operators(quad)
        opp = model.p_space.operators(quad) if model.p_space is not None else None
    else:
        opu, opp = operators
        if (opp is None) != (model.p_space is None) or opu.n != model.u_space.n:
            raise InputError("setup: the operators do not belong to the model's spaces")
    timings = {"shape_functions": time.perf_counter() - t0}
    t0 = time.perf_counter()
    la = distributed_algebra(model) if distributed else None
    patterns = {"uu": matrix_plan(opu, opu)}
    if opp is not None:
        patterns.update(
            up=matrix_plan(opu, opp), pu=matrix_plan(opp, opu), pp=matrix_plan(opp, opp)
        )
    nq = quad.size
    a = np.zeros((nq, d, 1 + d, d, 1 + d))
    for i in range(d):
        a[:, i, 0, i, 0] = model.params.rho
    mass = assemble_matrix(opu, opu, a, patterns["uu"])
    if options.mass != "consistent":  # the inertia then comes from it (residual.evaluate)
        rule = lumping_rule(model.u_space, options.mass)
        mass = blocked_diagonal(
            lumped_mass(opu, quad.cell, model.params.at_points("rho", nq), rule), d
        )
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
    if distributed:  # Nitsche's h: the mean cell size of the whole mesh, as in serial
        area = mesh.comm.allreduce(float(quad.w.sum()))
        h = (area / mesh.topology.index_map(mesh.topology.dim).size_global) ** (1.0 / d)
    strong_u, strong_p, nitsche_u, nitsche_p = [], [], [], []
    for bc in model.displacements:
        if technique_u == "strong":
            nodes = boundary_nodes(model.tm, model.u_space, bc.group)
            coords = model.u_space.node_coordinates()[nodes]
            strong_u.append((nodes, coords, bc))
        else:
            fq = facet_quadrature(mesh, model.tm.facets(bc.group), qf)
            fop = model.u_space.operators(fq)
            D = _elastic_tensor(model, quad.size)[:d, :d, :d, :d]
            E_scale = float(np.max(np.abs(D)))
            beta_n = options.nitsche_alpha * E_scale / h
            a, _ = nitsche_terms(
                fop, fq.normal, D, bc.components, np.zeros((fq.size, d)), beta_n,
                technique_u == "penalty",
            )
            nitsche_u.append(NitscheEntry(
                fop, fq, bc, D, beta_n, assemble_matrix(fop, fop, a), technique_u == "penalty"
            ))
    for bc in model.pressures:
        if technique_p == "strong":
            nodes = boundary_nodes(model.tm, model.p_space, bc.group)
            coords = model.p_space.node_coordinates()[nodes]
            strong_p.append((nodes, coords, bc))
        else:
            fq = facet_quadrature(mesh, model.tm.facets(bc.group), qf)
            fop = model.p_space.operators(fq)
            C = _elastic_tensor(model, quad.size)
            prm = model.params
            mobility, n0, beta_w = prm.mobility, prm.n0, prm.beta_w
            if prm.pointwise:  # the facet point takes its cell's values
                mobility, n0, beta_w = (
                    _facet_values(prm.at_points(k, quad.size), quad, fq)
                    for k in ("mobility", "n0", "beta_w")
                )
            storage = n0 * beta_w + 1.0 / float(C[0, 0, 0, 0])
            nitsche_p.append(
                PressureNitsche.build(
                    fop, fq, bc, mobility, technique_p == "penalty",
                    options.nitsche_alpha, h, storage,
                )
            )
    stab = None
    if options.stabilization == "projection" and opp is not None:
        if getattr(model.law, "C", None) is not None:
            mu = float(_elastic_tensor(model, quad.size)[0, 1, 0, 1])
            stab = sp.csr_array(options.stab_factor / (2.0 * mu) * _cell_projection(opp, quad))
        else:
            mu_q = _cell_mean(_initial_tangent(model, quad.size)[:, 0, 1, 0, 1], quad)
            if not np.all(mu_q > 0):
                raise InputError(
                    "stabilization=projection: the initial tangent has a non-positive shear "
                    "modulus in some cells; check sigma0 and the law"
                )
            stab = _cell_projection(opp, quad, options.stab_factor / (2.0 * mu_q))
    s = Setup(
        model=model, options=options, quad=quad, opu=opu, opp=opp, patterns=patterns,
        mass=mass, damping=damping, nitsche_u=nitsche_u, nitsche_p=nitsche_p,
        strong_u=strong_u, strong_p=strong_p, facet_tr=facet_tr, facet_fx=facet_fx, stab=stab,
        nu_dofs=opu.n * d, np_dofs=0 if opp is None else opp.n, timings=timings, algebra=la,
    )
    g = np.asarray(model.params.gravity, float)
    norm = algebra_of(s).assembled_norm  # over the whole problem (serial: np.linalg.norm)
    s.force_scale = norm(mass @ np.tile(g, opu.n), "u") if np.any(g) else 0.0
    if opp is not None and np.any(g):  # the Darcy flux gravity drives: int K^ rho_w g . grad q
        prm = model.params
        kr = np.broadcast_to(np.asarray(prm.mobility, float) * np.asarray(prm.rho_w, float),
                             (nq,))
        f1 = (kr[:, None] * g[None, :])[:, None, :]  # (nq, 1, d): the grad-q integrand
        f = np.concatenate([np.zeros((nq, 1, 1)), f1], axis=2)
        s.flux_scale = norm(assemble_vector(opp, f), "p")
    if options.backend == "dolfinx":
        from dolfinx_meshfree.solvers.dynamic_fem import DolfinxCells

        try:
            s.cells = DolfinxCells(s)
        except ValueError as err:
            raise InputError(f"{err} (got {type(model.u_space).__name__})") from None
    timings["assembly_setup"] = time.perf_counter() - t0
    return s


def check_distributed(model: Model, options: Options) -> None:
    """Refuse (SerialOnlyError, exit 2, on every rank alike) what the distributed driver lacks.

    Covered: FE spaces for u and p (dolfinx index maps) and distributed meshfree spaces
    (``make_space(..., distributed=True)``: owned nodes + halo on their own index map), strong
    Dirichlet data (FE, interpolating meshfree spaces) and Nitsche / penalty terms with a law
    of constant ``C`` (facet terms on the owned boundary facets; the mean cell size h of the
    whole mesh), the one assembler, any pointwise law, also one with per-step decisions (its state
    lives at the points of this rank's cells; the counts of ``check_step`` and
    ``step_stats`` that drive the driver's decisions and reports are summed over the ranks,
    ``algebra.counts``), the consistent and the lumped masses (cell-local sums), tractions,
    inflow, dashpots, Rayleigh damping, the projection stabilisation, a base acceleration.
    docs/parallel.md.
    """
    from dolfinx_meshfree.parallel import SerialOnlyError
    from dolfinx_meshfree.spaces import FESpace

    problems = []
    for name, space in (("u", model.u_space), ("p", model.p_space)):
        if space is not None and not isinstance(space, FESpace) and getattr(
                space, "index_map", None) is None:
            problems.append(f"a serial meshfree {name} space ({type(space).__name__}; build "
                            "it with make_space(..., distributed=True))")
    for name, space, data in (("u", model.u_space, model.displacements),
                              ("p", model.p_space, model.pressures)):
        technique = options.dirichlet
        if technique == "auto" and space is not None:
            technique = "strong" if is_interpolating(space) else "nitsche"
        # Nitsche's scales come from law.C: the mean initial tangent would be this rank's
        if data and technique != "strong" and getattr(model.law, "C", None) is None:
            problems.append(f"dirichlet={technique} on {name} with the law "
                            f"{type(model.law).__name__} (no constant C)")
    if options.backend != "custom":
        problems.append(f"backend={options.backend}")
    if model.nodal_loads is not None:
        problems.append("nodal loads")
    if problems:
        raise SerialOnlyError(
            "the distributed u-p driver (mpiexec -n > 1) does not cover "
            + ", ".join(problems) + " in this version; run it without mpiexec "
            "(docs/parallel.md lists what runs distributed)"
        )


def distributed_algebra(model: Model) -> Any:
    """The :class:`~dolfinx_meshfree.solvers.algebra.DistributedAlgebra` of the model's spaces."""
    from dolfinx_meshfree.distributed import dof_layout
    from dolfinx_meshfree.solvers.algebra import DistributedAlgebra

    d = model.tm.mesh.geometry.dim
    layout_p = None if model.p_space is None else dof_layout(model.p_space, 1)
    return DistributedAlgebra(dof_layout(model.u_space, d), layout_p)


def _elastic_tensor(model: Model, nq: int) -> Array:
    """The law's elastic tensor C (3, 3, 3, 3): ``law.C`` or the mean initial tangent.

    Used only for scales (Nitsche parameter and flux, stabilisation tau), not in the physics.
    """
    C = getattr(model.law, "C", None)
    if C is not None:
        return np.asarray(C)
    return _initial_tangent(model, nq).mean(axis=0)


def _initial_tangent(model: Model, nq: int) -> Array:
    """Per point tangent (nq, 3, 3, 3, 3) of the law at sigma0 and its initial state."""
    sigma0 = _sigma0(model, nq)
    _, T, _ = model.law.update(sigma0, model.law.initial_state(sigma0), np.zeros((nq, 3, 3)))
    return np.asarray(T)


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


def strong_values(s: Setup, t: float) -> tuple[npt.NDArray[np.int64], Array]:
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
    if s.strong_index is None:  # the prescribed DOFs are those of the set-up: sorted once
        s.strong_index = np.unique(np.concatenate(dofs), return_index=True)
    dofs_a, idx = s.strong_index
    return dofs_a, np.concatenate(vals)[idx]
