"""One Newton/Newmark driver for drained, quasi-static and dynamic u-p problems on any spaces.

(:class:`Model`, :class:`Options`, :class:`State` and :func:`setup` live in
:mod:`dolfinx_meshfree.solvers.dynamic_model` and are re-exported here.)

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
thesis's choice, L10467) assembles and factorises it once per step. A step that raises the
relative residual is halved up to ``line_search`` times (backtracking; :func:`_line_search`:
it breaks the loading/unloading two-cycles of the Hujeux law). Convergence (:func:`_step`)
needs, after at least one solve, both

* residuals (3.152): ||R_f|| <= tol_residual F_f for f = u, p, the reference F_f being the
  largest of the step's first residual, the change its first increment makes in the equation,
  and the physical scale of the step (||M g||, the external load, the gravity Darcy flux), and
* increments (3.151): ||dx_f|| <= tol_increment max(||x_{n+1} - x_n||_f, response to F) (the
  thesis's ||U|| is replaced by the step change, as the digest advises, because U is total in
  TL; a step that changes nothing is measured against the response the reference force
  would produce),

or a residual at round-off (atol F_f). Euclidean norms over the free DOFs; nothing is taken
from earlier steps. Defaults: tol_increment = tol_residual = 1e-8, atol = 1e-12. A step that
does not converge in ``max_iterations`` (or produces NaN) is halved and retried from the
committed state, up to ``max_halvings`` times; then
:class:`~dolfinx_meshfree.errors.NewtonDivergence`. :meth:`Result.newton_metrics` reports the
iterations, halvings and the worst accepted ||R_f|| / F_f.

Time schemes (``Options.scheme``, :mod:`dolfinx_meshfree.solvers.newmark`): the thesis's GN22 /
GN11, or generalised-alpha / HHT. An alpha scheme evaluates the balance at the alpha points in
the generalised trapezoidal form (Kuhl & Crisfield 1999; Erlicher et al. 2002): forces
(1 - alpha_f) f(x_{n+1}) + alpha_f f(x_n), inertia and storage rates at their own alpha points
(:class:`_Weights`). The stress is updated from sigma_n to sigma_{n+1} only, as with Newmark,
and f_int(x_n) is the committed internal force (``State.forces``): for a path-dependent law
(Hujeux) no stress is ever integrated to an intermediate configuration, the history variables
committed at t_{n+1} are exactly those that enter the balance, and the consistent tangent is
(1 - alpha_f) times the law's. (The alternative f_int(u_{n+1-alpha_f}) would need a second
return mapping from sigma_n to the alpha point and one to t_{n+1} per step, whose mechanism
activations can differ.) In quasi-static mode the momentum balance, which has no rate, is
enforced at t_{n+1} (Arnold & Bruls 2007); the mass balance is averaged; a run from t = 0
starts with ``start_steps`` backward-Euler steps (a Rannacher start: the step load's jump
and the zero initial rates would otherwise make every scheme first order), and the committed
rates are shifted to each new step size (:func:`_shift_rates`). Finite strain: the
rate terms (storage (J - 1 + n0) beta_w pdot, and dJ/dt in quasi-static mode) use J of
t_{n+1} with the rates of their alpha points, a first-order O(dt dJ/dt) consistency term that is
zero in small strain.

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

Inf-sup (tests/test_scene_columns.py, tests/test_dynamic_driver.py): in the undrained /
incompressible limit (K^ dt -> 0, beta_w -> 0) the u-p system is a saddle point. Taylor-Hood
(fem-p2/fem-p1, fem-q2/fem-q1) is stable, and so, measured (not proven), is a meshfree pressure
on a cloud twice as coarse as the displacement's. Equal order (P1/P1, Q1/Q1, every meshfree
space with the same nodes and basis for u and p, the thesis's choice) is not: it shows pressure
oscillations near drained boundaries at early times (oscillation index 15-58 against < 1);
``stabilization="projection"`` adds the polynomial-pressure-projection term of
Bochev-Dohrmann / White-Borja (2008) to the mass equation, tau int (pdot - Pi pdot)(q - Pi q),
Pi the L2 projection onto constants per integration cell, tau = stab_factor / (2 mu) (mu: the
shear modulus of the law's C, or per cell from the initial tangent for laws without C), which
restores stability for linear equal-order bases and vanishes for a cell-wise constant pressure
rate.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import MPI, PETSc
from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector
from dolfinx_meshfree.errors import InputError, NewtonDivergence
from dolfinx_meshfree.physics.biot import BiotParameters, mass_forms, momentum_forms
from dolfinx_meshfree.physics.stress_update import update_stress
from dolfinx_meshfree.solvers.boundary import (
    facet_load,
)
from dolfinx_meshfree.solvers.dynamic_model import (  # noqa: F401 (re-exported)
    MODES,
    Model,
    Options,
    Setup,
    State,
    _boundary_nodes,
    _elastic_tensor,
    _nitsche_rhs,
    _strong_values,
    initial_state,
    setup,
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

__all__ = [
    "Model", "Options", "Result", "Setup", "State", "StepReport", "committed_forces",
    "initial_state", "setup", "simulate",
]

log = logging.getLogger(__name__)
Array = npt.NDArray[np.float64]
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
    relative: list[float] = dataclasses.field(default_factory=list)  # ||R|| / F at acceptance
    halvings: int = 0  # step halvings after a failed Newton step

    @property
    def newton_iterations(self) -> int:
        """Total Newton iterations."""
        return int(sum(self.iterations))

    def newton_metrics(self) -> dict[str, float | int]:
        """JSON ``metrics`` of the Newton solver.

        Iterations (total, mean per accepted step), step halvings, and the worst accepted
        relative residual max_f ||R_f|| / F_f (:func:`_step`).
        """
        n = len(self.iterations)
        return {
            "newton_iterations": self.newton_iterations,
            "newton_iterations_mean": self.newton_iterations / n if n else 0.0,
            "halvings": int(self.halvings),
            "worst_relative_residual": float(max(self.relative)) if self.relative else 0.0,
        }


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


@dataclass(frozen=True)
class _Weights:
    """How a step's residual is composed (the alpha points, :mod:`~.newmark`).

    R_f = s_f [G_f + B_f](x_{n+1}, rates at the alpha points / s_f) + (1 - s_f) [G_f + B_f](x_n)
    for each equation f (u, p): G the cell terms, loads, damping and projection stabilisation
    (G(x_n) committed in ``State.forces``), B the Nitsche / penalty terms (linear: B(x_n) from
    the state, with the step's penalty). rho_inf = 1 then reproduces Newmark exactly.
    """

    u: float  # s_u: weight of t_{n+1} in the momentum balance (1 in quasi-static mode)
    p: float  # s_p: weight of t_{n+1} in the mass balance
    m: float  # weight of a_{n+1} in the acceleration
    r: float  # weight of the end-of-step first-order rates (pdot; v in quasi-static)

    @property
    def trivial(self) -> bool:
        """True for the thesis's GN22/GN11: everything at t_{n+1}."""
        return self.u == self.p == self.m == self.r == 1.0


def _weights(o: Options) -> _Weights:
    wf, wm, wr = o.scheme.weights
    if o.mode == "static":
        return _Weights(1.0, 1.0, 1.0, 1.0)
    # quasi-static: the momentum balance has no rate, it is a constraint enforced at t_{n+1}
    # (Arnold & Bruls, Multibody Syst. Dyn. 18, 2007); the mass balance is averaged
    return _Weights(wf if o.mode == "dynamic" else 1.0, wf, wm, wr)


def evaluate(
    s: Setup, state: State, U: Array, P: Array, dt: float, t: float, predictor: dict,
    tangent: bool = True,
) -> Evaluation:
    """Residual (N_u d + N_p,) and block tangent at the iterate (U, P) of the step to t.

    ``predictor`` holds the GN22/GN11 predictors of the step (``Ut``, ``Vt``, ``Pt``). With an
    alpha scheme the residual is the balance at the alpha points in the generalised
    trapezoidal form (:class:`_Weights`; ``state.forces`` holds G(x_n), see
    :func:`committed_forces`), and the tangent is its exact derivative with respect to the
    end-of-step unknowns, e.g. K_eff = (1 - alpha_m)/(beta dt^2) M + (1 - alpha_f) gamma/(beta dt)
    C + (1 - alpha_f) K_t for the momentum balance.
    """
    o = s.options
    d = s.opu.gdim
    co = tangent_coefficients(dt, o.scheme)
    w = _weights(o)
    base = {"Ut": predictor.get("Ut", U), "Pt": predictor.get("Pt", P)}
    if o.mode == "dynamic":
        V, A = gn22_correct(U, predictor["Ut"], predictor["Vt"], state.A, dt, o.scheme)
        # acceleration at the alpha point, over s_u: A_n / s_u + w_m c_mass / s_u (U - U~)
        A_c = (w.m * A + (1.0 - w.m) * state.A) / w.u
        c_mass, c_damp = w.m * co.mass / w.u, co.damping
        V_c = V
        base.update(An=state.A / w.u, Vt=predictor["Vt"])
    elif o.mode == "quasi-static":
        V = gn11_correct(U, predictor["Ut"], state.V, dt, o.scheme)
        A = A_c = np.zeros_like(U)
        # dJ/dt: a first-order rate of the mass balance, at its alpha point over s_p
        V_c = (w.r * V + (1.0 - w.r) * state.V) / w.p
        c_mass, c_damp = co.mass, w.r * co.storage / w.p
        base.update(An=np.zeros_like(U), Vt=state.V / w.p)
    else:
        V, A, c_damp, c_mass = np.zeros_like(U), np.zeros_like(U), 0.0, co.mass
        V_c, A_c = V, A
        base.update(An=A, Vt=V)
    params_m = _momentum_params(s, t)
    Pd = Pd_c = None
    c_store = 0.0
    if s.coupled:
        Pd = gn11_correct(P, predictor["Pt"], state.Pd, dt, o.scheme) if predictor else state.Pd
        Pd_c = (w.r * Pd + (1.0 - w.r) * state.Pd) / w.p
        c_store = w.r * co.storage / w.p if o.mode != "static" else 0.0
        base.update(Pdn=state.Pd / w.p)
    cells = _cells_custom if s.cells is None else s.cells
    Ru, Rp, blocks, st, gu = cells(
        s, state, (U, V_c, A_c, P, Pd_c), base, (c_mass, c_damp, c_store), params_m, tangent
    )
    Ru, Rp = _averaged_terms(s, Ru, Rp, V, Pd_c, t)
    if not w.trivial:
        if state.forces is None:
            raise ValueError("evaluate: an alpha scheme needs state.forces (committed_forces)")
        nu = s.nu_dofs
        Ru = w.u * Ru + (1.0 - w.u) * state.forces[:nu]
        if s.coupled:
            Rp = w.p * Rp + (1.0 - w.p) * state.forces[nu:]
    # Nitsche / penalty terms (linear in U, P): averaged like the forces, B_n from the state
    for entry in s.nitsche_u:
        Ru += entry[5] @ (w.u * U.ravel() + (1.0 - w.u) * state.U.ravel())
    if s.nitsche_u:
        Ru -= w.u * _nitsche_rhs(s.nitsche_u, t, d)
        if w.u < 1.0:
            Ru -= (1.0 - w.u) * _nitsche_rhs(s.nitsche_u, state.t, d)
    R = Ru
    rate_p = co.storage if o.mode != "static" else 0.0  # d pdot_{n+1} / d p_{n+1}
    if s.coupled:
        for e in s.nitsche_p:
            beta_p = e.beta(rate_p)
            Kb = e.matrix(beta_p)
            Rp += w.p * (Kb @ P - e.rhs(t, beta_p))
            if w.p < 1.0:
                Rp += (1.0 - w.p) * (Kb @ state.P - e.rhs(state.t, beta_p))
        R = np.concatenate([Ru, Rp])
    K = None
    if tangent:
        Kuu = blocks["uu"]
        if s.damping is not None and o.mode != "static":
            Kuu = Kuu + (co.damping if o.mode == "dynamic" else co.storage) * s.damping
        for entry in s.nitsche_u:
            Kuu = Kuu + entry[5]
        Kuu = w.u * Kuu
        if s.coupled:
            Kpp = blocks["pp"]
            if s.stab is not None:
                Kpp = Kpp + c_store * s.stab
            for e in s.nitsche_p:
                Kpp = Kpp + e.matrix(e.beta(rate_p))
            Kpp = w.p * Kpp
            K = sp.csr_array(
                sp.block_array(
                    [[Kuu, w.u * blocks["up"]], [w.p * blocks["pu"], Kpp]], format="csr"
                )
            )
        else:
            K = sp.csr_array(Kuu)
    return Evaluation(R, K, st, gu)


def _momentum_params(s: Setup, t: float) -> BiotParameters:
    """Material data of the momentum balance at t (gravity minus the base acceleration)."""
    o, m = s.options, s.model
    if o.base_acceleration is None:
        return m.params
    ab = np.asarray(o.base_acceleration(t), float)
    return dataclasses.replace(m.params, gravity=tuple(np.asarray(m.params.gravity) - ab))


def _averaged_terms(
    s: Setup, Ru: Array, Rp: Array | None, V: Array, Pd_c: Array | None, t: float
) -> tuple[Array, Array | None]:
    """Add the loads at t, the damping C v and the projection stabilisation to the cell terms."""
    m, o = s.model, s.options
    d = s.opu.gdim
    if m.nodal_loads is not None:
        Ru = Ru - np.asarray(m.nodal_loads, float)
    for fop, fq, bc in s.facet_tr:
        Ru = Ru - facet_load(
            fop, np.asarray(bc.value(fq.x, fq.normal, t), float).reshape(fq.size, d)
        )
    if s.damping is not None and o.mode != "static":
        Ru = Ru + s.damping @ V.ravel()
    if Rp is not None:
        for fop, fq, bc in s.facet_fx:
            Rp = Rp - facet_load(
                fop, np.asarray(bc.value(fq.x, fq.normal, t), float).reshape(-1, 1)
            )
        if s.stab is not None:
            Rp = Rp + s.stab @ Pd_c
    return Ru, Rp


def committed_forces(s: Setup, state: State) -> Array:
    """G(x_n): the averaged group of the residual at a committed state, rates set to zero.

    The cell terms without inertia, storage and (quasi-static) dJ/dt, with the loads at
    ``state.t``, the damping force C v_n (dynamic) and the internal force of the committed
    stress (the update from sigma_n with a zero increment): the (1 - s) part of the
    generalised trapezoidal residual (:class:`_Weights`). (N_u d + N_p,).
    """
    o = s.options
    U, P = state.U, state.P
    z = np.zeros_like(U)
    V = state.V if o.mode == "dynamic" else z
    Pd = np.zeros_like(P) if s.coupled else None
    base = {"Ut": U, "Pt": P, "An": z, "Vt": V, "Pdn": Pd}
    cells = _cells_custom if s.cells is None else s.cells
    Ru, Rp, _, _, _ = cells(
        s, state, (U, V, z, P, Pd), base, (0.0, 0.0, 0.0), _momentum_params(s, state.t), False
    )
    Ru, Rp = _averaged_terms(s, Ru, Rp, state.V, Pd, state.t)
    return Ru if Rp is None else np.concatenate([Ru, Rp])


class _Factor:
    """LU factorisation (PETSc MUMPS) of the free-free tangent, reusable across iterations."""

    def __init__(self, K: sp.csr_array) -> None:
        K = sp.csr_array(K)
        K.sort_indices()
        self.pattern = (K.shape, K.indptr.copy(), K.indices.copy())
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

    def refactor(self, K: sp.csr_array) -> bool:
        """Numeric refactorisation with K's values if K has the stored sparsity pattern.

        MUMPS keeps its analysis (measured 5.6 -> 3.2 ms per iteration at 800 DOFs). Returns
        False if the pattern differs (the caller builds a new factorisation).
        """
        K = sp.csr_array(K)
        K.sort_indices()
        shape, indptr, indices = self.pattern
        if K.shape != shape or not (
            np.array_equal(K.indptr, indptr) and np.array_equal(K.indices, indices)
        ):
            return False
        self.M.setValuesCSR(indptr.astype(PETSc.IntType), indices.astype(PETSc.IntType), K.data)
        self.M.assemble()
        self.ksp.setOperators(self.M)
        return True


def _factorise(factor: _Factor | None, K: sp.csr_array) -> _Factor:
    """Refactorise ``factor`` with K's values if the pattern is the same, else a new one."""
    if factor is not None:
        if factor.refactor(K):
            return factor
        factor.destroy()
    return _Factor(K)


def _restrict(K: sp.csr_array, free: npt.NDArray[np.int64]) -> sp.csr_array:
    return sp.csr_array(K[free][:, free])


class _Scales:
    """Run-wide solver state: the reusable factorisation of the tangent.

    (The convergence scales are per step and physical, see :func:`_step`; nothing is taken
    from earlier steps.)
    """

    def __init__(self) -> None:
        self.factor: _Factor | None = None

    def destroy(self) -> None:
        if self.factor is not None:
            self.factor.destroy()
            self.factor = None


def _norms(v_free: Array, is_u: npt.NDArray[np.bool_]) -> Array:
    """Euclidean norms of the u and p parts of a free-DOF vector."""
    return np.array([np.linalg.norm(v_free[is_u]), np.linalg.norm(v_free[~is_u])])


def _merit(r: Array, r0: Array) -> float:
    """Residual size relative to each field's reference: sqrt(sum (||R_f|| / ||R_f^0||)^2)."""
    return float(np.sqrt(np.sum((r / np.where(r0 > 0, r0, 1.0)) ** 2)))


def _line_search(
    s: Setup, state: State, x: Array, dx: Array, free: npt.NDArray[np.int64],
    is_u: npt.NDArray[np.bool_], r: Array, r0: Array, dt: float, t: float, predictor: dict,
) -> tuple[Array, Evaluation]:
    """Backtracking on the Newton direction: x + s dx, s = 1, 1/2, ... (``Options.line_search``).

    The full step is kept whenever it lowers the relative residual (:func:`_merit`); otherwise
    the step is halved up to ``line_search`` times and the trial with the smallest residual is
    taken. This breaks the two-cycles of piecewise-smooth laws (a point switching between
    loading and unloading from one iterate to the next, e.g. the Hujeux mechanisms under
    cyclic load: measured on the El Infiernillo run, docs/infiernillo.md), which a plain
    Newton iteration repeats until max_iterations. Every trial is a full evaluation (with the
    tangent when ``newton=full``): it is the next iterate if accepted.
    """
    o = s.options
    nu, d = s.nu_dofs, s.opu.gdim
    need_K = o.newton == "full"
    m0 = _merit(r, r0)
    best = None
    step = 1.0
    for _ in range(o.line_search + 1):
        xt = x.copy()
        xt[free] += step * dx
        ev = evaluate(s, state, xt[:nu].reshape(-1, d), xt[nu:], dt, t, predictor, need_K)
        rt = _norms(ev.R[free], is_u)
        m = _merit(rt, r0) if np.all(np.isfinite(rt)) else np.inf
        if best is None or m < best[0]:
            best = (m, xt, ev)
        if m < m0 or o.line_search == 0:
            break
        step *= 0.5
    if not np.isfinite(best[0]):
        raise _NoConvergence("non-finite residual in the line search")
    return best[1], best[2]


@dataclass
class StepReport:
    """Newton record of an accepted step.

    Attributes:
        iterations: Newton solves.
        residuals: (||R_u||, ||R_p||) per evaluation, the first one is the predictor's.
        reference: (R_u, R_p) reference forces of the test (:func:`_step`).
        relative: max over the fields of ||R_f|| / reference_f at acceptance.
    """

    iterations: int
    residuals: list[tuple[float, float]]
    reference: tuple[float, float]
    relative: float


def _physical_scale(s: Setup, t: float, free: npt.NDArray[np.int64], is_u: npt.NDArray[np.bool_]
                    ) -> Array:
    """(F_u, F_p): the step's external load on the free DOFs and the body-load scales.

    F_u = max(||M g||, ||f_ext(t)||) [N], f_ext the tractions and nodal loads; F_p =
    max(||gravity Darcy flux||, ||inflow(t)||) [m^3/s]. Both are 0 for a problem driven only by
    its initial state or prescribed motion (then the step's own residuals set the scale).
    """
    d = s.opu.gdim
    m = s.model
    fu = np.zeros(s.nu_dofs)
    if m.nodal_loads is not None:
        fu += np.asarray(m.nodal_loads, float)
    for fop, fq, bc in s.facet_tr:
        fu += facet_load(fop, np.asarray(bc.value(fq.x, fq.normal, t), float).reshape(fq.size, d))
    f = np.zeros(s.nu_dofs + s.np_dofs)
    f[: s.nu_dofs] = fu
    for fop, fq, bc in s.facet_fx:
        f[s.nu_dofs :] += facet_load(
            fop, np.asarray(bc.value(fq.x, fq.normal, t), float).reshape(-1, 1)
        )
    ext = _norms(f[free], is_u)
    return np.maximum(ext, [s.force_scale, s.flux_scale])


def _step(s: Setup, state: State, dt: float, scales: _Scales) -> tuple[State, StepReport]:
    """One Newton step of the time scheme from ``state``; raises _NoConvergence on failure.

    Convergence (every field f = u, p, Euclidean norms over the free DOFs), after at least one
    Newton solve:

    * residual (3.152): ||R_f|| <= tol_residual * F_f with the reference
      F_f = max(||R_f^0||, ||(K dx^0)_f||, physical scale) -- the step's first residual, the
      size of the change its first increment makes in the equation, and the load / body-force
      scale of :func:`_physical_scale`: the internal forces of the step balance these, so
      the test measures the out-of-balance against the forces in play, never against an
      earlier step;
    * increment (3.151): ||dx_f|| <= tol_increment * max(||x_{n+1} - x_n||_f,
      ||dx^0_f|| ||F|| / ||R^0||): against the step's change, or, in a step that changes
      (almost) nothing, against the response the reference force would produce (the first
      increment scaled from R^0 to F);

    or the residual is at round-off, ||R_f|| <= atol * F_f (the predictor is accepted without
    a solve only then).
    """
    o = s.options
    t = state.t + dt
    d = s.opu.gdim
    nu = s.nu_dofs
    if not _weights(o).trivial and state.forces is None:
        state = dataclasses.replace(state, forces=committed_forces(s, state))
    state = _shift_rates(s, state, dt)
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
    phys = _physical_scale(s, t, free, is_u)
    factor = None  # this step's factorisation (scales.factor, refactorised in place)
    history: list[tuple[float, float]] = []
    r0 = ref = dx0 = dx_norm = None
    rel = 0.0
    begin = getattr(s.model.law, "begin_step", None)
    if begin is not None:  # the law's discrete decisions are taken once per step attempt
        begin()
    try:
        ev = evaluate(s, state, x[:nu].reshape(-1, d), x[nu:], dt, t, predictor)
        for it in range(o.max_iterations + 1):
            need_K = o.newton == "full" or factor is None
            r = _norms(ev.R[free], is_u)
            if not np.all(np.isfinite(r)):
                raise _NoConvergence(f"non-finite residual at iteration {it}")
            history.append((float(r[0]), float(r[1])))
            if r0 is None:
                r0 = r
                ref = np.maximum(r0, phys)
                if np.all(r <= o.atol * phys):
                    break  # the predictor balances the loads to round-off (e.g. at rest)
            else:
                rel = float(np.max(r / np.where(ref > 0, ref, 1.0)))
                if np.all(r <= o.atol * ref):
                    break  # residual at round-off: the increments carry no information
                step_change = _norms((x - x_n)[free], is_u)
                kappa = min(np.linalg.norm(ref) / max(np.linalg.norm(r0), 1e-300), 1.0 / o.atol)
                inc_ref = np.maximum(step_change, dx0 * kappa)
                res_ok = np.all(r <= o.tol_residual * ref)
                inc_ok = np.all(dx_norm <= o.tol_increment * inc_ref)
                if res_ok and inc_ok:
                    break
            if it == o.max_iterations:
                tail = ", ".join(f"{a / max(ref[0], 1e-300):.2e}" for a, _ in history[-4:])
                raise _NoConvergence(
                    f"no convergence in {o.max_iterations} iterations (last ||R_u|| / F_u: "
                    f"{tail}; tol_residual = {o.tol_residual:g})"
                )
            if need_K:
                Kf = _restrict(ev.K, free)
                factor = scales.factor = _factorise(scales.factor, Kf)
            try:
                dx = factor.solve(-ev.R[free])
            except NewtonDivergence as err:  # singular at this iterate: halve the step
                scales.destroy()
                raise _NoConvergence(str(err)) from None
            if not np.all(np.isfinite(dx)):
                raise _NoConvergence("non-finite Newton increment")
            if it == 0:
                # residual references (3.152): the first residual, or the size of the linear
                # change the first increment makes in each equation (a field whose own residual
                # starts at zero, e.g. the mass equation under a mechanical load)
                for part in (is_u, ~is_u):
                    ref = np.maximum(ref, _norms(Kf[:, part] @ dx[part], is_u))
                dx0 = _norms(dx, is_u)
            x, ev = _line_search(s, state, x, dx, free, is_u, r, ref, dt, t, predictor)
            dx_norm = _norms(dx, is_u)  # the full Newton correction, also after backtracking
    except (np.linalg.LinAlgError, FloatingPointError) as err:
        raise _NoConvergence(str(err)) from err
    U, P = x[:nu].reshape(-1, d), x[nu:]
    if o.mode == "dynamic":
        V, A = gn22_correct(U, Ut, Vt, state.A, dt, o.scheme)
    elif o.mode == "quasi-static":
        V, A = gn11_correct(U, Ut, state.V, dt, o.scheme), state.A
    else:
        V, A = state.V, state.A
    Pd = gn11_correct(P, Pt, state.Pd, dt, o.scheme) if s.coupled else state.Pd
    new = State(t, U, V, A, P, Pd, ev.stress.sigma, ev.stress.state, ev.grad_u, None, dt,
                (state.V, state.Pd))
    if history and len(history) == 1:
        rel = float(np.max(np.asarray(history[0]) / np.where(ref > 0, ref, 1.0)))
    return new, StepReport(it, history, (float(ref[0]), float(ref[1])), rel)


def _shift_rates(s: Setup, state: State, dt: float) -> State:
    """Variable steps, quasi-static alpha schemes: the committed rates for the new step size.

    The first-order generalised-alpha rate ydot_n approximates y'(t_n + delta h_n),
    delta = alpha_p - alpha_f (from the scheme's consistency, gamma = 1/2 + a_m^J - a_f^J);
    for a step h' != h_n the scheme assumes y'(t_n + delta h'), so the rates are moved by
    delta (h' - h_n) y'', y'' ~ (ydot_n - ydot_{n-1}) / h_n. Without it a grid growing by a
    fixed ratio makes the scheme first order (measured on column-consolidation). Dynamic mode
    (constant steps but for halvings) is left as it is.
    """
    o = s.options
    if o.mode != "quasi-static" or not o.scheme.is_alpha or state.rates_prev is None:
        return state
    if not state.dt > 0 or abs(dt - state.dt) <= 1e-12 * dt:
        return state
    delta = o.scheme.alpha_p - o.scheme.alpha_f
    c = delta * (dt - state.dt) / state.dt
    V_prev, Pd_prev = state.rates_prev
    return dataclasses.replace(
        state, V=state.V + c * (state.V - V_prev), Pd=state.Pd + c * (state.Pd - Pd_prev)
    )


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
    # quasi-static alpha schemes started from t = 0: the first steps are backward Euler (a
    # Rannacher start: the step load's jump is damped, and the rates the scheme then uses are
    # those of a smooth solution; Luskin & Rannacher, SIAM J. Numer. Anal. 19, 1982)
    n_start = 0
    s_start = s
    if options.mode == "quasi-static" and options.scheme.is_alpha and state.t == 0.0:
        n_start = options.start_steps
        s_start = dataclasses.replace(
            s, options=dataclasses.replace(options, scheme=Newmark(theta=1.0))
        )
    out_times, iterations, residuals, relative = [state.t], [], [], []
    halvings = 0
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
                starting = len(iterations) < n_start
                try:
                    new, report = _step(s_start if starting else s, state, dt, scales)
                    if starting:
                        new.rates_prev = None  # the start's rates: not smooth (step load)
                except _NoConvergence as err:
                    if lvl >= options.max_halvings:
                        raise NewtonDivergence(
                            f"Newton did not converge at t = {state.t + dt:.6g} s ({err}) after "
                            f"{lvl} step halvings (dt = {dt:.3g} s); reduce dt, use "
                            "newton=full, or check the loads and boundary conditions"
                        ) from None
                    log.info("halving dt = %g at t = %g: %s", dt, state.t, err)
                    halvings += 1
                    pending[:0] = [dt / 2, dt / 2]
                    depth[:0] = [lvl + 1, lvl + 1]
                    continue
                finally:
                    t_solve += time.perf_counter() - t0
                state = new
                iterations.append(report.iterations)
                residuals.append(report.residuals)
                relative.append(report.relative)
            state.t = float(t_target)
            out_times.append(state.t)
            if record:
                records.append(record(state, s))
            if bar is not None:
                bar.update(1)
    finally:
        scales.destroy()
        if bar is not None:
            bar.close()
    timings = dict(s.timings)
    timings["steps"] = t_solve
    timings["total"] = time.perf_counter() - t_start
    return Result(
        out_times, records, iterations, residuals, state, s, timings, relative, halvings
    )


def _progress(n: int, quiet: bool):
    # `dolfinx-meshfree run --quiet` sets TQDM_DISABLE for the whole run (scenes build Options)
    if quiet or not sys.stderr.isatty() or os.environ.get("TQDM_DISABLE"):
        return None
    from tqdm import tqdm

    return tqdm(total=n, unit="step", leave=False)
