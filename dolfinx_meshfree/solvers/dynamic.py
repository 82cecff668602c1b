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
relative residual is halved up to ``line_search`` times (backtracking;
:func:`.newton.line_search`: it breaks the loading/unloading two-cycles of the Hujeux law).
Convergence (:func:`.newton.newton_step`) needs, after at least one solve, both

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
(:class:`.residual.Weights`). The stress is updated from sigma_n to sigma_{n+1} only, as with
Newmark,
and f_int(x_n) is the committed internal force (``State.forces``): for a path-dependent law
(Hujeux) no stress is ever integrated to an intermediate configuration, the history variables
committed at t_{n+1} are exactly those that enter the balance, and the consistent tangent is
(1 - alpha_f) times the law's. (The alternative f_int(u_{n+1-alpha_f}) would need a second
return mapping from sigma_n to the alpha point and one to t_{n+1} per step, whose mechanism
activations can differ.) In quasi-static mode the momentum balance, which has no rate, is
enforced at t_{n+1} (Arnold & Bruls 2007); the mass balance is averaged; a run from t = 0
starts with ``start_steps`` backward-Euler steps (a Rannacher start: the step load's jump
and the zero initial rates would otherwise make every scheme first order), and the committed
rates are shifted to each new step size (``newton._shift_rates``). Finite strain: the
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
:mod:`dolfinx_meshfree.solvers.nitsche`, linearised about the reference state), total traction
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

The driver is split by role: :mod:`~dolfinx_meshfree.solvers.dynamic_model` (what is solved
and the once-per-run set-up), :mod:`~dolfinx_meshfree.solvers.residual` (residual and tangent
of an iterate), :mod:`~dolfinx_meshfree.solvers.newton` (the Newton step, line search,
factorisation) and this module (the time loop :func:`simulate`, step halving, the initial
acceleration); the public names of all four are importable from here. Vectors, norms and
factorisations go through :mod:`~dolfinx_meshfree.solvers.algebra` (serial, or distributed
on a mesh of several MPI ranks: docs/parallel.md).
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

from dolfinx_meshfree import interrupt
from dolfinx_meshfree.errors import InputError, NewtonDivergence
from dolfinx_meshfree.solvers.algebra import algebra
from dolfinx_meshfree.solvers.dynamic_model import (  # noqa: F401 (re-exported)
    MODES,
    Model,
    Options,
    Setup,
    State,
    initial_state,
    setup,
    strong_values,
)
from dolfinx_meshfree.solvers.linear_step import (
    LinearCells,
    LinearFactor,
    linear_step,
    uses_linear,
)
from dolfinx_meshfree.solvers.newmark import Newmark
from dolfinx_meshfree.solvers.newton import (  # noqa: F401 (re-exported)
    Factor,
    NoConvergence,
    Scales,
    StepReport,
    line_search,
    newton_step,
    restrict,
)
from dolfinx_meshfree.solvers.residual import (  # noqa: F401 (re-exported)
    Evaluation,
    cell_backend,
    committed_forces,
    evaluate,
)

__all__ = [
    "Evaluation", "Factor", "Model", "Options", "Result", "Setup", "State", "StepReport",
    "committed_forces", "evaluate", "failure_reasons", "failure_record", "initial_state",
    "newton_step", "restrict", "setup", "simulate", "strong_values",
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
    rejected: int | None = None  # adaptive steps: steps redone for their local error
    redecided: int = 0  # law points re-decided within the steps (StepReport.redecided)
    failures: list[dict] = dataclasses.field(default_factory=list)  # newton.failure_report

    @property
    def newton_iterations(self) -> int:
        """Total Newton iterations."""
        return int(sum(self.iterations))

    def newton_metrics(self) -> dict[str, float | int]:
        """JSON ``metrics`` of the Newton solver.

        Iterations (total, mean per accepted step), step halvings, and the worst accepted
        relative residual max_f ||R_f|| / F_f (:func:`newton_step`).
        """
        n = len(self.iterations)
        extra = {} if self.rejected is None else {"rejected_steps": int(self.rejected)}
        return {
            **extra,
            "newton_iterations": self.newton_iterations,
            "newton_iterations_mean": self.newton_iterations / n if n else 0.0,
            "halvings": int(self.halvings),
            "worst_relative_residual": float(max(self.relative)) if self.relative else 0.0,
            "redecided_points": int(self.redecided),
            "halving_reasons": failure_reasons(self.failures),
        }


def failure_reasons(failures: list[dict]) -> dict[str, int]:
    """Failed Newton attempts (each one a halving) per reason (:func:`newton.failure_report`)."""
    out: dict[str, int] = {}
    for f in failures:
        out[f.get("reason", "other")] = out.get(f.get("reason", "other"), 0) + 1
    return out


def _initial_acceleration(s: Setup, state: State) -> Array:
    """a_0 = -M^-1 R(u_0, p_0, t = 0) on the free DOFs, zero on prescribed ones (3.20)."""
    nu = s.nu_dofs
    la = algebra(s)  # serial, or distributed (the residual of every rank's points)
    o = dataclasses.replace(s.options, mode="static")
    s0 = dataclasses.replace(s, options=o, damping=None)
    ev = evaluate(s0, state, state.U, state.P, 1.0, 0.0, {}, tangent=False)
    Ru = ev.R[:nu]
    if s.damping is not None:
        Ru = Ru + la.accumulate(s.damping @ state.V.ravel())
    fixed, _ = strong_values(s, 0.0)
    free = la.free_dofs(fixed[fixed < nu], nu)
    A = np.zeros(nu)
    if la.any_rank(np.any(Ru[free])):
        f = la.factor(restrict(s.mass, free), free)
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
    desc: str = "",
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
        desc: The phase the progress bar names ("shaking", "consolidation", ...).

    Raises:
        NewtonDivergence: a step failed even after ``max_halvings`` halvings.
    """
    t_start = time.perf_counter()
    s = prepared or setup(model, options)
    s.load_cache.clear()  # the loads of an earlier run of a prepared set-up are not reused
    if state is None:
        state = initial_state(s)
        if options.mode == "dynamic":
            state.A = _initial_acceleration(s, state)
    linear = uses_linear(model, options)
    if linear:  # constant cell matrices (after a_0, which the backend itself computed)
        t0 = time.perf_counter()
        s = dataclasses.replace(s, cells=LinearCells(s, cell_backend(s)))
        s.timings = dict(s.timings, linear_setup=time.perf_counter() - t0)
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
    halvings = redecided = 0
    failures: list[dict] = []
    scales = Scales()
    store = LinearFactor()
    bar = _progress(len(times), options.quiet, desc)
    t_solve = 0.0
    adaptive = options.adapt_tol > 0
    dt_next = options.adapt_first
    scale = np.zeros(2)  # adaptive: the largest |U|, |P| of the run so far
    rejected = 0
    try:
        for t_target in times:
            interrupt.check()  # a signal whose exception could not propagate (interrupt.py)
            while adaptive and t_target - state.t > 1e-12 * t_target:
                # adaptive steps: the step's local error against its embedded first-order
                # estimate (_local_error); a step above adapt_tol is redone shorter
                dt = min(dt_next, options.adapt_max, t_target - state.t)
                if t_target - state.t - dt < 0.2 * dt:  # no sliver step before the stop
                    dt = t_target - state.t
                starting = len(iterations) < n_start
                t0 = time.perf_counter()
                try:
                    new, report = (linear_step(s_start if starting else s, state, dt, store)
                                   if linear else
                                   newton_step(s_start if starting else s, state, dt, scales))
                except NoConvergence as err:
                    if dt <= options.adapt_first * 2.0**-options.max_halvings:
                        raise NewtonDivergence(
                            f"Newton did not converge at t = {state.t + dt:.6g} s ({err}) with "
                            f"dt = {dt:.3g} s; lower adapt_first or check the loads"
                        ) from None
                    halvings += 1
                    failures.append(failure_record(err, 0))
                    dt_next = dt / 2
                    continue
                finally:
                    t_solve += time.perf_counter() - t0
                if starting:
                    new.rates_prev = None
                    dt_next = dt  # the step load's start: its jump is not a local error
                else:
                    la = algebra(s)  # the largest values over every rank
                    sizes = [la.max(np.abs(new.U).max(initial=0.0)),
                             la.max(np.abs(new.P).max(initial=0.0))]
                    scale = np.maximum(scale, sizes)
                    err = la.max(_local_error(state, new, dt, scale)) / options.adapt_tol
                    factor = min(2.0, max(0.2, 0.9 / np.sqrt(max(err, 1e-12))))
                    # a dead band: a step size kept is a factorisation kept (linear_step)
                    dt_next = dt * (1.0 if 1.0 <= factor < 1.5 else factor)
                    if err > 1.0:
                        rejected += 1
                        continue
                state = new
                iterations.append(report.iterations)
                residuals.append(report.residuals)
                relative.append(report.relative)
                redecided += report.redecided
                out_times.append(state.t)
                if record:
                    records.append(record(state, s))
            if adaptive:
                state.t = float(t_target)
                out_times[-1] = state.t
                if bar is not None:
                    bar.update(1)
                continue
            pending = [t_target - state.t]
            depth = [0]
            while pending:
                dt = pending.pop(0)
                lvl = depth.pop(0)
                t0 = time.perf_counter()
                starting = len(iterations) < n_start
                try:
                    s_step = s_start if starting else s
                    if linear:
                        new, report = linear_step(s_step, state, dt, store)
                    else:
                        new, report = newton_step(s_step, state, dt, scales)
                    if starting:
                        new.rates_prev = None  # the start's rates: not smooth (step load)
                except NoConvergence as err:
                    if lvl >= options.max_halvings:
                        raise NewtonDivergence(
                            f"Newton did not converge at t = {state.t + dt:.6g} s ({err}) after "
                            f"{lvl} step halvings (dt = {dt:.3g} s); reduce dt, use "
                            "newton=full, or check the loads and boundary conditions"
                        ) from None
                    log.info("halving dt = %g at t = %g: %s", dt, state.t, err)
                    halvings += 1
                    failures.append(failure_record(err, lvl))
                    log.info("failed attempt: %s", failures[-1])
                    pending[:0] = [dt / 2, dt / 2]
                    depth[:0] = [lvl + 1, lvl + 1]
                    continue
                finally:
                    t_solve += time.perf_counter() - t0
                state = new
                iterations.append(report.iterations)
                residuals.append(report.residuals)
                relative.append(report.relative)
                redecided += report.redecided
            state.t = float(t_target)
            out_times.append(state.t)
            if record:
                records.append(record(state, s))
            if bar is not None:  # the last step's size and Newton iterations
                bar.set_postfix(dt=f"{state.dt:.3g}", newton=iterations[-1], refresh=False)
                bar.update(1)
    finally:
        scales.destroy()
        store.destroy()
        if bar is not None:
            bar.close()
    timings = dict(s.timings)
    timings["steps"] = t_solve
    if adaptive:
        log.info("adaptive steps: %d accepted, %d rejected", len(iterations), rejected)
    timings["total"] = time.perf_counter() - t_start
    return Result(
        out_times, records, iterations, residuals, state, s, timings, relative, halvings,
        rejected if adaptive else None, redecided, failures,
    )


def failure_record(err: Exception, level: int) -> dict:
    """The failure report of a NoConvergence (``report``, ``reason``) with its halving level."""
    report = dict(getattr(err, "report", None) or {})
    report.setdefault("reason", getattr(err, "reason", "other"))
    report["level"] = int(level)
    return report


def _local_error(state: State, new: State, dt: float, scale: Array) -> float:
    """Local error of a step against its embedded first-order (explicit) estimate.

    e = max_f ||x_{n+1} - x_n - dt xdot_n||_inf / max_run ||x||_inf over f = u, p: the step
    against the forward-Euler step from the committed rates, O(dt^2 x''/2) -- the error of
    the first-order member of the pair, so the step size follows dt ~ sqrt(tol / x'') (the
    second-order solution is kept: local extrapolation, as the Heun-Euler pair).
    """
    e = [np.abs(new.U - state.U - dt * state.V).max(initial=0.0)]
    if new.P.size:
        e.append(np.abs(new.P - state.P - dt * state.Pd).max())
    e = np.asarray(e) / np.where(scale[: len(e)] > 0, scale[: len(e)], 1.0)
    return float(e.max())


def _progress(n: int, quiet: bool, desc: str = ""):
    # `dolfinx-meshfree run --quiet` sets TQDM_DISABLE for the whole run (scenes build Options)
    if quiet or not sys.stderr.isatty() or os.environ.get("TQDM_DISABLE"):
        return None
    from tqdm import tqdm

    return tqdm(total=n, unit="step", leave=False, desc=desc or None)
