"""Newton machinery of the u-p driver: the step, its convergence test, line search, LU.

Split from :mod:`dolfinx_meshfree.solvers.dynamic` (which re-exports the public names and
documents the convergence test (3.151)-(3.152) and the step halving of :func:`simulate
<dolfinx_meshfree.solvers.dynamic.simulate>`): :func:`newton_step` is one step of the time
scheme from a committed state (predictor, strong data, Newton iterations with the residual of
:mod:`dolfinx_meshfree.solvers.residual`, :func:`line_search`), :class:`Factor` the reusable
PETSc/MUMPS factorisation of the free-free tangent, :class:`Scales` the run-wide solver state.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import MPI, PETSc
from dolfinx_meshfree.errors import NewtonDivergence
from dolfinx_meshfree.solvers.algebra import algebra
from dolfinx_meshfree.solvers.dynamic_model import Setup, State, strong_values
from dolfinx_meshfree.solvers.linear import to_petsc
from dolfinx_meshfree.solvers.newmark import (
    gn11_correct,
    gn11_predict,
    gn22_correct,
    gn22_predict,
)
from dolfinx_meshfree.solvers.residual import (
    Evaluation,
    committed_forces,
    evaluate,
    external_loads,
    step_weights,
)

__all__ = [
    "Factor", "NoConvergence", "Scales", "StepReport", "factorise", "failure_report",
    "field_norms", "finish_step",
    "line_search", "newton_step", "physical_scale", "predict", "restrict", "start_step",
]

Array = npt.NDArray[np.float64]
log = logging.getLogger(__name__)

#: passes of re-decision per step for a law with ``check_step`` (frozen decisions that do not
#: hold at a converged state are re-taken there and Newton continues; after the last pass the
#: state is accepted as it is)
DECISION_PASSES = 3
#: Newton solves of one decision pass after which a non-converged step re-decides too
STALL_ITERATIONS = 4
#: a law with ``freeze_step`` decides at every iterate until the relative residual is below
#: FREEZE_BELOW (or FREEZE_AFTER solves were made), then its decisions are frozen
FREEZE_BELOW = 1e-4
FREEZE_AFTER = 8


class Factor:
    """LU factorisation of the free-free tangent, reusable across iterations.

    ``solver="mumps"`` (default: pivoting, any matrix) or ``"petsc"`` (PETSc's own sparse LU
    with reverse Cuthill-McKee ordering and no pivoting: 3-6x faster solves and
    refactorisations than MUMPS on the consolidation column's 300-1100 DOFs, measured; for
    matrices whose pivots need no exchange -- the caller checks the solve, see
    :func:`~dolfinx_meshfree.solvers.linear_step.linear_step`).
    """

    def __init__(self, K: sp.csr_array, solver: str = "mumps") -> None:
        self.solver = solver
        K = sp.csr_array(K)
        K.sort_indices()
        self.pattern = (K.shape, K.indptr.copy(), K.indices.copy())
        self._petsc_pattern = None
        self.M = to_petsc(K)
        self.ksp = PETSc.KSP().create(MPI.COMM_SELF)
        self.ksp.setOperators(self.M)
        self.ksp.setType("preonly")
        pc = self.ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType(solver)
        if solver == "petsc":
            pc.setFactorOrdering("rcm")
        self.x, self.b = self.M.createVecs()

    def solve(self, rhs: Array) -> Array:
        """K^-1 rhs; NewtonDivergence if the factorisation reports a singular tangent."""
        self.b.array[:] = rhs
        try:
            self.ksp.solve(self.b, self.x)
        except PETSc.Error:  # PETSc's own LU: a zero pivot
            raise NewtonDivergence(
                "the tangent is singular or needs pivoting (check boundary conditions)"
            ) from None
        if self.ksp.getConvergedReason() < 0:
            raise NewtonDivergence(
                "the tangent is singular (check boundary conditions, supports, or dt)"
            )
        return self.x.array.copy()

    def destroy(self) -> None:
        """Free the PETSc objects."""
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
        if self._petsc_pattern is None:  # PETSc's index type, converted once
            self._petsc_pattern = (indptr.astype(PETSc.IntType), indices.astype(PETSc.IntType))
        self.M.setValuesCSR(*self._petsc_pattern, K.data)
        self.M.assemble()
        self.ksp.setOperators(self.M)
        return True


def factorise(factor: Factor | None, K: sp.csr_array, solver: str = "mumps") -> Factor:
    """Refactorise ``factor`` with K's values if the pattern and solver are the same, else new."""
    if factor is not None:
        if factor.solver == solver and factor.refactor(K):
            return factor
        factor.destroy()
    return Factor(K, solver)


def restrict(K: sp.csr_array, free: npt.NDArray[np.int64]) -> sp.csr_array:
    """The free-free block K[free, free] (prescribed DOFs eliminated)."""
    return sp.csr_array(K[free][:, free])


class Scales:
    """Run-wide solver state: the reusable factorisation of the tangent.

    (The convergence scales are per step and physical, see :func:`newton_step`; nothing is taken
    from earlier steps.)
    """

    def __init__(self) -> None:
        self.factor: Factor | None = None
        self._free_block: tuple | None = None  # (indptr, indices, free, positions, sub-CSR)

    def restrict(self, K: sp.csr_array, free: npt.NDArray[np.int64]) -> sp.csr_array:
        """:func:`restrict`, as one gather of K.data when K has the structure of the last call.

        The tangents of a run share their sparsity structure (one
        :class:`~dolfinx_meshfree.assembly.MatrixPlan` per block, the same constant matrices
        added), so the positions of the free-free entries are found once (by restricting a
        matrix holding the entry numbers) and reused; any other structure is restricted anew.
        """
        K = sp.csr_array(K)
        fb = self._free_block
        if not (
            fb is not None and np.array_equal(fb[2], free) and np.array_equal(fb[0], K.indptr)
            and np.array_equal(fb[1], K.indices)
        ):
            numbers = sp.csr_array(
                (np.arange(1.0, K.nnz + 1.0), K.indices, K.indptr), shape=K.shape
            )
            sub = restrict(numbers, free)
            positions = sub.data.astype(np.int64) - 1
            fb = self._free_block = (K.indptr.copy(), K.indices.copy(), free.copy(), positions,
                                     (sub.indices, sub.indptr, sub.shape))
        indices, indptr, shape = fb[4]
        return sp.csr_array((K.data[fb[3]], indices.copy(), indptr.copy()), shape=shape)

    def destroy(self) -> None:
        """Free the factorisation (a new one is built on the next need)."""
        if self.factor is not None:
            self.factor.destroy()
            self.factor = None


def field_norms(v_free: Array, is_u: npt.NDArray[np.bool_]) -> Array:
    """Euclidean norms of the u and p parts of a free-DOF vector."""
    return np.array([np.linalg.norm(v_free[is_u]), np.linalg.norm(v_free[~is_u])])


def _merit(r: Array, r0: Array) -> float:
    """Residual size relative to each field's reference: sqrt(sum (||R_f|| / ||R_f^0||)^2)."""
    return float(np.sqrt(np.sum((r / np.where(r0 > 0, r0, 1.0)) ** 2)))


def line_search(
    s: Setup, state: State, x: Array, dx: Array, free: npt.NDArray[np.int64],
    is_u: npt.NDArray[np.bool_], r: Array, r0: Array, dt: float, t: float, predictor: dict,
) -> tuple[Array, Evaluation]:
    """Backtracking on the Newton direction: x + s dx, s = 1, 1/2, ... (``Options.line_search``).

    The full step is kept whenever it lowers the relative residual (:func:`_merit`); otherwise
    the step is halved up to ``line_search`` times and the trial with the smallest residual is
    taken. This breaks the two-cycles of piecewise-smooth laws (a point switching between
    loading and unloading from one iterate to the next, e.g. the Hujeux mechanisms under
    cyclic load: measured on the El Infiernillo run, docs/infiernillo.md), which a plain
    Newton iteration repeats until max_iterations. Every trial is a full evaluation of the
    residual and the stress update; its tangent (``newton=full``) is assembled only if the
    Newton step then factorises it (:class:`~dolfinx_meshfree.solvers.residual.Evaluation`),
    so rejected trials and the converged iterate cost no matrix assembly.
    """
    o = s.options
    nu, d = s.nu_dofs, s.opu.gdim
    la = algebra(s)
    need_K = o.newton == "full"
    m0 = _merit(r, r0)
    best = None
    step = 1.0
    for _ in range(o.line_search + 1):
        xt = x.copy()
        xt[free] += step * dx
        ev = evaluate(s, state, xt[:nu].reshape(-1, d), xt[nu:], dt, t, predictor, need_K)
        rt = la.field_norms(ev.R[free], is_u, free)
        m = _merit(rt, r0) if np.all(np.isfinite(rt)) else np.inf
        if best is None or m < best[0]:
            best = (m, xt, ev)
        if m < m0 or o.line_search == 0:
            break
        step *= 0.5
    if not np.isfinite(best[0]):
        raise NoConvergence("non-finite residual in the line search", "non_finite")
    return best[1], best[2]


@dataclass
class StepReport:
    """Newton record of an accepted step.

    Attributes:
        iterations: Newton solves.
        residuals: (||R_u||, ||R_p||) per evaluation, the first one is the predictor's.
        reference: (R_u, R_p) reference forces of the test (:func:`newton_step`).
        relative: max over the fields of ||R_f|| / reference_f at acceptance.
        redecided: points whose frozen law decisions were re-taken at a converged or
            stalled iterate (``law.check_step``; each pass re-evaluates and continues Newton).
    """

    iterations: int
    residuals: list[tuple[float, float]]
    reference: tuple[float, float]
    relative: float
    redecided: int = 0


def start_step(s: Setup, state: State, dt: float
               ) -> tuple[State, dict, Array, npt.NDArray[np.int64]]:
    """Opening of a step of either solver (Newton, linear): committed forces, predictor, data.

    Returns the state (with its committed forces when the scheme weights them), the
    predictor fields, the predicted unknowns x = (U, P) with the strong data of t + dt
    written in, and the prescribed DOFs.
    """
    if not step_weights(s.options).trivial and state.forces is None:
        state = dataclasses.replace(state, forces=committed_forces(s, state))
    state, predictor = predict(s, state, dt)
    x = np.concatenate([predictor["Ut"].ravel(), predictor["Pt"]])
    fixed, vals = strong_values(s, state.t + dt)
    x[fixed] = vals
    return state, predictor, x, fixed


def physical_scale(s: Setup, t: float, free: npt.NDArray[np.int64], is_u: npt.NDArray[np.bool_]
                    ) -> Array:
    """(F_u, F_p): the step's external load on the free DOFs and the body-load scales.

    F_u = max(||M g||, ||f_ext(t)||) [N], f_ext the tractions and nodal loads; F_p =
    max(||gravity Darcy flux||, ||inflow(t)||) [m^3/s]. Both are 0 for a problem driven only by
    its initial state or prescribed motion (then the step's own residuals set the scale).
    """
    m = s.model
    f = np.zeros(s.nu_dofs + s.np_dofs)
    if m.nodal_loads is not None:
        f[: s.nu_dofs] += np.asarray(m.nodal_loads, float)
    f_u, f_p = external_loads(s, t)
    if f_u is not None:
        f[: s.nu_dofs] += f_u
    if f_p is not None:
        f[s.nu_dofs :] += f_p
    la = algebra(s)
    ext = la.field_norms(la.accumulate(f)[free], is_u, free)
    return np.maximum(ext, [s.force_scale, s.flux_scale])


def newton_step(s: Setup, state: State, dt: float, scales: Scales) -> tuple[State, StepReport]:
    """One Newton step of the time scheme from ``state``; raises NoConvergence on failure.

    Convergence (every field f = u, p, Euclidean norms over the free DOFs), after at least one
    Newton solve:

    * residual (3.152): ||R_f|| <= tol_residual * F_f with the reference
      F_f = max(||R_f^0||, ||(K dx^0)_f||, physical scale) -- the step's first residual, the
      size of the change its first increment makes in the equation, and the load / body-force
      scale of :func:`physical_scale`: the internal forces of the step balance these, so
      the test measures the out-of-balance against the forces in play, never against an
      earlier step;
    * increment (3.151): ||dx_f|| <= tol_increment * max(||x_{n+1} - x_n||_f,
      ||dx^0_f|| ||F|| / ||R^0||): against the step's change, or, in a step that changes
      (almost) nothing, against the response the reference force would produce (the first
      increment scaled from R^0 to F);

    or the residual is at round-off, ||R_f|| <= atol * F_f (the predictor is accepted without
    a solve only then).

    A law with discrete decisions (implicit Hujeux: ``freeze_step``, ``check_step``; docs/
    hujeux.md §7.1) decides at every iterate until the relative residual is below
    FREEZE_BELOW (or FREEZE_AFTER solves), then replays those decisions; at a converged
    iterate, or STALL_ITERATIONS solves after the last freeze, the points whose decisions do
    not hold are re-decided and Newton continues with a fresh budget, at most DECISION_PASSES
    times; then the step is accepted (or halved) with the decisions as they are.
    """
    o = s.options
    t = state.t + dt
    d = s.opu.gdim
    nu = s.nu_dofs
    state, predictor, x, fixed = start_step(s, state, dt)
    la = algebra(s)  # serial, or distributed: norms, solves and decisions over all ranks
    free = la.free_dofs(fixed, x.size)
    is_u = free < nu
    x_n = np.concatenate([state.U.ravel(), state.P])
    phys = physical_scale(s, t, free, is_u)
    factor = None  # this step's factorisation (scales.factor, refactorised in place)
    history: list[tuple[float, float]] = []
    r0 = ref = dx0 = dx_norm = None
    rel = 0.0
    begin = getattr(s.model.law, "begin_step", None)
    if begin is not None:  # the law's discrete decisions are taken once per step attempt
        begin()
    check = getattr(s.model.law, "check_step", None)
    freeze = getattr(s.model.law, "freeze_step", None)
    frozen = freeze is None
    if not frozen:  # decide at every iterate until the residual is small (FREEZE_BELOW)
        freeze(False)
    passes = redecided = pass_it = it = 0
    try:
        ev = evaluate(s, state, x[:nu].reshape(-1, d), x[nu:], dt, t, predictor)
        limit = o.max_iterations  # Newton solves allowed (each decision pass gets a budget)
        while True:
            need_K = o.newton == "full" or factor is None
            r = la.field_norms(ev.R[free], is_u, free)
            if not np.all(np.isfinite(r)):
                raise NoConvergence(f"non-finite residual at iteration {it}", "non_finite")
            history.append((float(r[0]), float(r[1])))
            if r0 is None:
                r0 = r
                ref = np.maximum(r0, phys)
                if np.all(r <= o.atol * phys):
                    break  # the predictor balances the loads to round-off (e.g. at rest)
            else:
                rel = float(np.max(r / np.where(ref > 0, ref, 1.0)))
                # residual at round-off (the increments carry no information), or both tests
                converged = np.all(r <= o.atol * ref)
                if not converged:
                    step_change = la.field_norms((x - x_n)[free], is_u, free)
                    kappa = min(np.linalg.norm(ref) / max(np.linalg.norm(r0), 1e-300),
                                1.0 / o.atol)
                    inc_ref = np.maximum(step_change, dx0 * kappa)
                    res_ok = np.all(r <= o.tol_residual * ref)
                    inc_ok = np.all(dx_norm <= o.tol_increment * inc_ref)
                    converged = res_ok and inc_ok
                if not frozen and (rel <= FREEZE_BELOW or it >= FREEZE_AFTER) and not converged:
                    # the decisions of this iterate (near the solution) hold for the step
                    freeze(True)
                    frozen = True
                    pass_it = it
                stalled = frozen and it - pass_it >= STALL_ITERATIONS
                if (converged or stalled) and check is not None and passes < DECISION_PASSES:
                    # the law's decisions were frozen during the step: points whose decisions
                    # do not hold at the converged (or stalled: a frozen map extended far
                    # beyond its decision, e.g. a negative multiplier, can have no nearby
                    # root) iterate decide anew there, and Newton goes on
                    counts = la.counts(check(ev.stress.state))  # summed over the ranks
                    n_bad = counts.get("points", 0)
                    if n_bad:
                        log.info("t = %.6g s, pass %d (%s, iteration %d): re-deciding %s", t,
                                 passes + 1, "converged" if converged else "stalled", it,
                                 {k: v for k, v in counts.items() if v})
                        passes += 1
                        redecided += n_bad
                        pass_it = it
                        limit = it + o.max_iterations
                        ev = evaluate(s, state, x[:nu].reshape(-1, d), x[nu:], dt, t, predictor)
                        continue
                if converged:
                    break
            if it == limit:
                tail = ", ".join(f"{a / max(ref[0], 1e-300):.2e}" for a, _ in history[-4:])
                raise NoConvergence(
                    f"no convergence in {o.max_iterations} iterations (last ||R_u|| / F_u: "
                    f"{tail}; tol_residual = {o.tol_residual:g})", "max_iterations"
                )
            if need_K:
                Kf = scales.restrict(ev.K, free)
                factor = scales.factor = la.factorise(scales.factor, Kf, "mumps", free)
            try:
                dx = factor.solve(-ev.R[free])
            except NewtonDivergence as err:  # singular at this iterate: halve the step
                scales.destroy()
                raise NoConvergence(str(err), "singular_tangent") from None
            if not np.all(np.isfinite(dx)):
                raise NoConvergence("non-finite Newton increment", "non_finite")
            if it == 0:
                # residual references (3.152): the first residual, or the size of the linear
                # change the first increment makes in each equation (a field whose own residual
                # starts at zero, e.g. the mass equation under a mechanical load)
                for prod in la.column_products(Kf, factor, dx, (is_u, ~is_u)):
                    ref = np.maximum(ref, la.field_norms(prod, is_u, free))
                dx0 = la.field_norms(dx, is_u, free)
            x, ev = line_search(s, state, x, dx, free, is_u, r, ref, dt, t, predictor)
            dx_norm = la.field_norms(dx, is_u, free)  # the full correction, also after backtracking
            it += 1
    except (np.linalg.LinAlgError, FloatingPointError) as err:
        exc = NoConvergence(str(err), "linear_algebra")
        exc.report = failure_report(exc, s, t, dt, it, history, ref, passes, redecided)
        raise exc from err
    except NoConvergence as err:
        err.report = failure_report(err, s, t, dt, it, history, ref, passes, redecided)
        raise
    new = finish_step(s, state, x, predictor, dt, ev.stress.sigma, ev.stress.state, ev.grad_u)
    if history and len(history) == 1:
        rel = float(np.max(np.asarray(history[0]) / np.where(ref > 0, ref, 1.0)))
    return new, StepReport(it, history, (float(ref[0]), float(ref[1])), rel, redecided)


def predict(s: Setup, state: State, dt: float) -> tuple[State, dict]:
    """The committed state with its rates shifted to dt, and the step's predictors.

    GN22 (dynamic) or GN11 (quasi-static) predictors of u, and GN11 of p:
    {"Ut", "Vt" (None but in dynamic mode), "Pt"}.
    """
    o = s.options
    state = _shift_rates(s, state, dt)
    if o.mode == "dynamic":
        Ut, Vt = gn22_predict(state.U, state.V, state.A, dt)
    elif o.mode == "quasi-static":
        Ut, Vt = gn11_predict(state.U, state.V, dt), None
    else:
        Ut, Vt = state.U.copy(), None
    Pt = gn11_predict(state.P, state.Pd, dt)
    return state, {"Ut": Ut, "Vt": Vt, "Pt": Pt}


def finish_step(
    s: Setup, state: State, x: Array, predictor: dict, dt: float, sigma: Array,
    law_state: dict, grad_u: Array,
) -> State:
    """The accepted state at t_n + dt: the unknowns x, the corrected rates, the point arrays."""
    o = s.options
    nu, d = s.nu_dofs, s.opu.gdim
    Ut, Vt, Pt = predictor["Ut"], predictor["Vt"], predictor["Pt"]
    U, P = x[:nu].reshape(-1, d), x[nu:]
    if o.mode == "dynamic":
        V, A = gn22_correct(U, Ut, Vt, state.A, dt, o.scheme)
    elif o.mode == "quasi-static":
        V, A = gn11_correct(U, Ut, state.V, dt, o.scheme), state.A
    else:
        V, A = state.V, state.A
    Pd = gn11_correct(P, Pt, state.Pd, dt, o.scheme) if s.coupled else state.Pd
    return State(state.t + dt, U, V, A, P, Pd, sigma, law_state, grad_u, None, dt,
                 (state.V, state.Pd))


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


class NoConvergence(Exception):
    """A Newton step failed (no convergence, NaN, singular tangent): the caller halves dt.

    ``reason``: ``max_iterations``, ``non_finite``, ``singular_tangent``,
    ``linear_algebra`` or ``other``; ``report``: :func:`failure_report` (set by
    :func:`newton_step`).
    """

    def __init__(self, message: str = "", reason: str = "other") -> None:
        super().__init__(message)
        self.reason = reason
        self.report: dict = {}


#: rows of the law's per-update counts kept in a failure report (the last ones)
REPORT_UPDATES = 8


def failure_report(err: NoConvergence, s: Setup, t: float, dt: float, it: int,
                   history: list, ref: Array | None, passes: int, redecided: int) -> dict:
    """Why a Newton step attempt failed, compactly (the run's JSON ``newton_failures``).

    The end time, step, reason, Newton solves, decision passes and re-decided points, the
    relative residual max_f ||R_f|| / F_f of every evaluation, and the law's per-update
    decision counts (``law.step_stats``: the sum over the replaying updates of the points
    whose decisions changed from the previous update, per category, and the last
    REPORT_UPDATES rows).
    """
    scale = np.where(ref > 0, ref, 1.0) if ref is not None else None
    rel = ([float(np.max(np.asarray(h) / scale)) for h in history] if scale is not None
           else [])
    out = {"t": float(t), "dt": float(dt), "reason": err.reason, "iterations": int(it),
           "passes": int(passes), "redecided": int(redecided),
           "residuals": [float(f"{r:.3g}") for r in rel]}
    stats = getattr(s.model.law, "step_stats", None)
    law = stats() if stats is not None else {}
    la = algebra(s)
    if la.distributed:  # the counts of every rank's points (column 0: the replay flag)
        cols = la.comm.allgather(list(law.get("columns", ())))
        cols = next((c for c in cols if c), [])
        rows = np.asarray(law.get("updates", []), dtype=np.int64).reshape(-1, len(cols) or 1)
        rows = la.count_rows(rows, max_columns=(0,))
        law = {} if rows is None or not rows.size else {"columns": cols, "updates": rows}
    if law:
        cols = law["columns"]
        rows = np.asarray(law["updates"], dtype=np.int64)
        replay = rows[:, 0] > 0
        out["law_columns"] = cols
        out["law_replaying_sum"] = rows[replay].sum(axis=0).tolist() if replay.any() else []
        out["law_deciding_sum"] = rows[~replay].sum(axis=0).tolist() if (~replay).any() else []
        out["law_last"] = rows[-REPORT_UPDATES:].tolist()
    return out
