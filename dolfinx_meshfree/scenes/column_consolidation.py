# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

"""Saturated column, drained top, impermeable base: Terzaghi (thesis §4.3.1.2)."""

# # Saturated column: Terzaghi consolidation (thesis §4.3.1.2)
#
# This scene illustrates how to:
# - run the quasi-static u-p model (3.115), (3.117) on any FE or meshfree space, equal order or
#   mixed (``p_method``), with generalised-alpha (rho_inf = 0.5, second order, the default) or
#   the thesis's GN11 (``--set integrator=newmark --set theta=1``, first order);
# - compare the pore pressure at 0.1 H, 0.5 H and H with the Terzaghi series.
#
# Column H = 30 m (width 3 m), E = 30 MPa, nu = 0.2, rho_sat = 2190 kg/m^3, n0 = 0.3,
# rho_w = 1000 kg/m^3, drained top (p = 0), impermeable base (no flux = natural), rollers on
# the sides, surface load P applied at t = 0+ (a step), no gravity. The pressure is the
# excess over the (zero) initial state; compression negative, p > 0.
#
# **Units resolved (the thesis's ambiguous values).** The thesis prints K^ = 1e-6 "m/s" and
# beta_w = 4.5e-7 with garbled units, and uses dt = 0.1 s and a pressure that "dissipates
# rapidly". Read physically (k_h = 1e-6 m/s, beta_w = 4.5e-10 1/Pa) the consolidation time
# t_50 would be 5e4 s, i.e. 500 000 steps of 0.1 s: not what the thesis ran. We therefore
# take K^ = k/mu = 1e-6 m^2/(Pa s) as printed (``mobility``) and beta_w = 4.5e-7 1/kPa =
# 4.5e-10 1/Pa (water; the thesis works in kPa), giving c_v = K^ / (1/M + n0 beta_w) =
# 33.2 m^2/s, B = p0/P = 0.996 and t_50 = 5.3 s, consistent with dt = 0.1 s. Set
# ``conductivity`` (m/s, converted once with rho_w g) for the physical reading.
#
# **Time steps.** The scheme needs small steps while the drained boundary layer is thinner
# than a cell; steps start at ``dt_first`` and grow by ``dt_growth`` up to ``dt`` (thesis
# 0.1 s). Generalised-alpha rho_inf = 0.5 (the momentum balance enforced at t_{n+1}, two
# backward-Euler steps after the step load, rates shifted for the growing steps: see
# :mod:`dolfinx_meshfree.solvers.dynamic`) is second order (observed 2.0) and 12x as accurate
# as the thesis's backward Euler on this grid (h = 1: terzaghi_error 0.00056 against 0.0067)
# for the same work; Crank-Nicolson (theta = 1/2) is first order here and rings after the step
# load when the first step is large (``oscillation``, docs/time-integration.md).
# ``terzaghi_error`` is max over t >= error_from * t_50 and the three depths of
# |p - p_T| / p0 (p0 = B P, the undrained pressure). ``adaptive=on`` replaces the grid by
# steps from ``dt_first`` that follow the local error (``adapt_tol``; about half the steps for
# the grid's accuracy, docs/time-integration.md). The column is linear elastic in small
# strain, so ``solver=auto`` factorises once per step size and solves once per step
# (:mod:`dolfinx_meshfree.solvers.linear_step`; docs/performance.md).
#
# **Stability.** Equal-order u/p (the thesis's choice) is not inf-sup stable: in the first,
# nearly undrained steps P1/P1 (and Q1/Q1, meshfree equal order) oscillate near the drained
# top. ``stabilization=auto`` adds the pressure-projection term (see
# :mod:`dolfinx_meshfree.solvers.dynamic`) for equal order and nothing for Taylor-Hood
# (``--method fem-q2 --set p_method=fem-q1``).

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from dolfinx_meshfree._host import MPI
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.params import spec
from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.physics.biot import BiotParameters, darcy_mobility
from dolfinx_meshfree.scenes import _column
from dolfinx_meshfree.scenes._column import REQUIRED_GROUPS, mesh  # noqa: F401
from dolfinx_meshfree.scenes._series import state_series
from dolfinx_meshfree.solvers.boundary import Pressure
from dolfinx_meshfree.solvers.dynamic import Model, Options, simulate
from dolfinx_meshfree.solvers.newmark import make_scheme

NAME = "column-consolidation"
SUMMARY = (
    "saturated column H=30 m, Terzaghi (§4.3.1.2); load in kPa (thesis 1 MPa = 1000), E in Pa,"
    " K^ as k/mu [m^2/(Pa s)]"
)


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys); thesis values, units resolved as in the docstring."""

    height: float = 30.0  # H [m]
    width: float = 3.0  # [m]
    mesh_size: float = 1.5  # [m]
    cell: Literal["triangle", "quadrilateral"] = "quadrilateral"
    E: float = 30.0e6  # [Pa]
    nu: float = 0.2
    rho_sat: float = spec(2190.0, "kg/m^3", "(0, 1e5]", "saturated density")
    n0: float = spec(0.3, "-", "(0, 1)", "initial porosity")
    rho_w: float = spec(1000.0, "kg/m^3", "(0, 1e5]", "pore-fluid density")
    mobility: float = spec(
        1.0e-6, "m^2/(Pa s)", "(0, 1]", "K^ = k/mu (thesis \"1e-6\", see docstring)")
    conductivity: float = spec(
        0.0, "m/s", "0 or (0, 1]", "hydraulic conductivity; > 0 replaces mobility")
    beta_w: float = spec(
        4.5e-10, "1/Pa", "[0, 1e-3]", "fluid compressibility (thesis 4.5e-7 1/kPa)")
    load: float = 1000.0  # surface load P [kPa] (thesis: 1 MPa)
    strain: Literal["small", "finite"] = "small"
    rate: str = "jaumann"  # stress rate when strain=finite
    newton: Literal["full", "modified"] = "full"
    # linear elastic + small strain: one factorisation per step size, one solve per step
    # (solvers.linear_step); newton: Newton iterations as for a nonlinear law
    solver: Literal["auto", "linear", "newton"] = "auto"
    # time scheme (docs/time-integration.md): generalised-alpha with rho_inf = 0.5 (second order,
    # no ringing after the step load); thesis: integrator=newmark, theta=1 (first order)
    integrator: Literal["newmark", "generalized-alpha", "hht"] = "generalized-alpha"
    rho_inf: float = 0.5  # generalized-alpha: 0..1, hht: 0.5..1 (ignored by newmark)
    theta: float = spec(1.0, "-", "[0.5, 1]", "GN11 theta (thesis: 1; integrator=newmark only)")
    tol: float = 1.0e-8  # Newton tolerance, residual and increment (solvers.newton.newton_step)
    dt: float = spec(0.1, "s", "(0, 1e6]", "largest step (thesis: 0.1 s)")
    dt_first: float = spec(1.0e-3, "s", "(0, 1e6]", "first step (<= dt)")
    dt_growth: float = spec(1.1, "-", "[1, 10]", "step growth factor up to dt")
    substeps: int = spec(1, "-", "[1, 1000]", "split every step of the grid in equal steps")
    adaptive: Literal["off", "on"] = spec(
        "off", "-", "", "adaptive steps from dt_first by the local error (replaces the grid)")
    adapt_tol: float = spec(
        3.0e-3, "-", "(0, 1]", "adaptive: local error per step, relative to the largest |p|, |u|")
    adapt_max: float = spec(0.0, "s", "0 or (0, 1e6]", "adaptive: largest step (0: none)")
    t_end: float = spec(16.0, "s", "(0, 1e7]", "end time (~3 t_50)")
    error_from: float = spec(
        0.02, "-", "[0, 100]", "terzaghi_error over t >= error_from * t_50")
    p_method: str = spec("", "-", "", "pressure space (empty: same as --method)", choices=(
        "fem-p1", "fem-p2", "fem-q1", "fem-q2", "shepard", "dem", "efgm", "hpclouds", "sph", "rkpm",
        "mlsrk", "rki", "cpum", "pim", "rpim", "mlsrbf", "csrbf"))
    stabilization: Literal["auto", "none", "projection"] = spec(
        "auto", "-", "", "equal-order u-p pressure projection (auto: on for equal order)")
    quad_degree: int = 0  # 0: 2 x the displacement degree
    dirichlet: Literal["auto", "strong", "nitsche", "penalty"] = "auto"  # strong if interpolating
    assembler: Literal["custom", "dolfinx"] = "custom"  # cell integrals: ours | UFL (FE only)
    nitsche_alpha: float = spec(
        1000.0, "-", "(0, 1e12]", "Nitsche factor: alpha E / h (u), alpha K^ / h (p)")
    output_interval: float = 0.0  # [s] ParaView time series (0: none; scenes/_series.py)


MESHFREE_DEFAULTS = {"support": 2.0}


def time_grid(p: Parameters) -> np.ndarray:
    """Step end times: dt_first, growing by dt_growth up to dt, then dt, to t_end."""
    if not (p.dt > 0 and 0 < p.dt_first <= p.dt and p.dt_growth >= 1 and p.t_end > 0):
        raise InputError("need dt > 0, 0 < dt_first <= dt, dt_growth >= 1, t_end > 0")
    if p.substeps < 1:
        raise InputError(f"substeps={p.substeps}: give an integer >= 1")
    steps = [p.dt_first]
    while sum(steps) < p.t_end:
        steps.append(min(p.dt, steps[-1] * p.dt_growth))
    t = np.cumsum(steps)
    t[-1] = min(t[-1], p.t_end) if t[-1] - p.t_end < 0.5 * steps[-1] else t[-1]
    t = t[t <= p.t_end + 1e-12]
    if p.substeps > 1:  # every step split in equal parts: the same grid, refined
        t0 = np.concatenate([[0.0], t[:-1]])
        frac = np.arange(1, p.substeps + 1) / p.substeps
        fine = (t0[:, None] + (t - t0)[:, None] * frac[None, :]).ravel()
        fine[p.substeps - 1 :: p.substeps] = t  # the coarse grid's points, exactly
        t = fine
    return t


def oscillation_indicator(p_h: np.ndarray, p0: float) -> float:
    """Temporal oscillation of the pore pressure after the step load, in units of p0.

    Terzaghi's p(z, t) falls monotonically at every depth, so the total variation of each
    node's history equals its net fall; the largest excess over the nodes of the centre line,
    max_k (TV_k - (max_k - min_k)) / p0, measures the spurious (Crank-Nicolson-type) ringing
    of the stiff modes next to the drained top. ``p_h`` (nt, n_nodes): the histories over the
    window of ``terzaghi_error`` (t >= error_from t_50; earlier, the equal-order space's own
    overshoot next to the drained top, present with any time scheme, would count).
    """
    ph = p_h
    if len(ph) < 2:
        return 0.0
    tv = np.abs(np.diff(ph, axis=0)).sum(axis=0)
    return float((tv - (ph.max(axis=0) - ph.min(axis=0))).max() / p0)


def run(p: Parameters, method: str, settings, out):
    """Solve the consolidation column; the JSON dict with ``terzaghi_error``."""
    return solve(p, method, settings, out)[0]


def solve(p: Parameters, method: str, settings, out=None) -> tuple[dict, dict]:
    """Solve the column; (JSON dict, history dict of t, p at the probes, top settlement)."""
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    tm = mesh(p)
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    su, spp = _column.spaces(tm, method, settings, p.p_method)
    t_space = time.perf_counter() - t0
    K = p.mobility
    if p.conductivity > 0:
        K = darcy_mobility(hydraulic_conductivity=p.conductivity, rho_w=p.rho_w)
    params = BiotParameters(
        rho=p.rho_sat, gravity=(0.0, 0.0), n0=p.n0, beta_w=p.beta_w, mobility=K, rho_w=p.rho_w
    )
    P = p.load * 1e3
    model = Model(
        tm, su, Hooke(p.E, p.nu), params, p_space=spp,
        displacements=_column.oedometric_supports(),
        tractions=[_column.surface_load(P)],
        pressures=[Pressure("top", lambda x, t: np.zeros(len(x)))],
    )
    equal = not p.p_method or p.p_method == method
    stab = p.stabilization
    if stab == "auto":
        stab = "projection" if equal else "none"
    opt = Options(
        mode="quasi-static", rate="small" if p.strain == "small" else p.rate,
        scheme=make_scheme(p.integrator, p.rho_inf, theta=p.theta), newton=p.newton,
        solver=p.solver,
        tol_residual=p.tol, tol_increment=p.tol,
        quad_degree=_column.quad_degree(p, method, settings), stabilization=stab,
        dirichlet=p.dirichlet, nitsche_alpha=p.nitsche_alpha, backend=p.assembler,
        adapt_tol=p.adapt_tol if p.adaptive == "on" else 0.0, adapt_first=p.dt_first,
        adapt_max=p.adapt_max if p.adapt_max > 0 else float("inf"),
    )
    comm = tm.mesh.comm  # more than one rank: each probe and line node on its owner
    depths = np.array([0.1, 0.5, 1.0]) * p.height
    probe, probe_x = _column.probe_nodes(
        spp, np.stack([np.full(3, p.width / 2), p.height - depths], 1)
    )
    top, _ = _column.probe_nodes(su, np.array([[p.width / 2, p.height]]))
    X = spp.node_coordinates()
    line = _column.owned_nodes(spp, np.isclose(X[:, 0], probe_x[0, 0]))
    line = line[np.argsort(-X[line, 1])]  # centre line, from the top down
    Np, Nu = spp.nodal_matrix(), su.nodal_matrix()

    def record(state, s):
        pn = Np @ state.P
        return _column.take(pn, probe), _column.take((Nu @ state.U)[:, 1], top)[0], pn[line]

    with state_series(out, f"column_consolidation_{method}_series.xdmf", tm, su, model.law,
                      spp, p.output_interval, record) as rec:
        grid = time_grid(p) if p.adaptive == "off" else np.array([p.t_end])
        res = simulate(model, opt, grid, record=rec, desc="consolidation")
    t = np.array(res.times)
    p_h = _column.sum_ranks(np.array([r[0] for r in res.records]), comm)
    u_top = _column.sum_ranks(np.array([r[1] for r in res.records]), comm)
    M = p.E * (1 - p.nu) / ((1 + p.nu) * (1 - 2 * p.nu))
    cv = cf.consolidation_coefficient(K, M, p.n0, p.beta_w)
    p0 = cf.terzaghi_initial_pressure(P, M, p.n0, p.beta_w)
    t50 = 0.197 * p.height**2 / cv
    z_nodes = p.height - probe_x[:, 1]
    window = (t > 0) & (t >= p.error_from * t50)  # t = 0: the state before the load
    exact = np.stack([cf.terzaghi_pressure(z, t[window], p.height, cv, p0) for z in z_nodes], 1)
    err = float(np.abs(p_h[window] - exact).max() / p0) if window.any() else None
    line_y, line_hist = _column.gather_columns(
        X[line, 1], np.array([r[2] for r in res.records]), comm
    )
    if out is not None and comm.rank == 0:  # from the gathered histories: rank 0 draws
        _charts(out, p, method, t, p_h, u_top, z_nodes, res, (line_y, line_hist), cv, p0)
    timings = {
        "mesh": t_mesh, "neighbors": None,
        "shape_functions": t_space + res.timings["shape_functions"],
        "assembly": res.timings["assembly_setup"], "solve": res.timings["steps"],
        "total": time.perf_counter() - t_all,
    }
    if comm.size > 1:  # the slowest rank
        timings = {k: v if v is None else comm.allreduce(v, op=MPI.MAX)
                   for k, v in timings.items()}
    result = {
        "dofs": int(2 * _column.global_count(su) + _column.global_count(spp)),
        "errors": None,
        "metrics": {
            "terzaghi_error": err,
            "oscillation": oscillation_indicator(line_hist[window], p0),
            "steps": len(res.iterations),
            **res.newton_metrics(),
        },
        "timings": timings,
    }
    history = {"t": t, "p": p_h, "u_top": u_top, "depths": z_nodes, "p0": p0, "t50": t50,
               "residuals": res.residuals, "iterations": res.iterations,
               "line_depth": p.height - line_y, "line_p": line_hist[-1],
               "state": res.state}
    return result, history


def _charts(out, p, method, t, p_h, u_top, z_nodes, res, centre, cv, p0) -> None:
    """Pressure histories and isochrones against Terzaghi; top displacement history.

    ``centre``: (heights, histories (nt, n)) of the pressure nodes on the centre line.
    """
    fig, ax = _column.figure(out)
    tt = np.linspace(t[1], t[-1], 300)
    for k, z in enumerate(z_nodes):
        line = ax.plot(t, p_h[:, k] / 1e3, "o", ms=2, label=f"{method}, z = {z:.1f} m")[0]
        ax.plot(tt, cf.terzaghi_pressure(z, tt, p.height, cv, p0) / 1e3, "-",
                color=line.get_color(), lw=1)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("p [kPa]")
    ax.set_title(f"consolidation, {p.strain} strain (lines: Terzaghi, small strain)")
    ax.legend(fontsize=7)
    _column.save(fig, out, f"consolidation_history_{method}_{p.strain}.png")
    fig, ax = _column.figure(out)
    line_y, line_hist = centre
    zz = np.linspace(0, p.height, 200)
    for tk in (0.05, 0.2, 0.5, 1.0, 2.0):
        i = int(np.argmin(np.abs(np.array(res.times) - tk * 0.197 * p.height**2 / cv)))
        line = ax.plot(line_hist[i] / p0, p.height - line_y, "o", ms=3,
                       label=f"t = {res.times[i]:.2f} s")[0]
        ax.plot(cf.terzaghi_pressure(zz, res.times[i], p.height, cv, p0) / p0, zz, "-",
                color=line.get_color(), lw=1)
    ax.invert_yaxis()
    ax.set_xlabel("p / p0")
    ax.set_ylabel("depth z [m]")
    ax.set_title(f"isochrones, {method}, {p.strain} strain (lines: Terzaghi)")
    ax.legend(fontsize=7)
    _column.save(fig, out, f"consolidation_isochrones_{method}_{p.strain}.png")
    fig, ax = _column.figure(out)
    ax.plot(t, -u_top, "-")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("settlement of the top [m]")
    _column.save(fig, out, f"consolidation_settlement_{method}_{p.strain}.png")


def small_vs_finite(out, method: str = "fem-q1", settings=None, **sets) -> dict:
    """Pressure histories in small and finite strain (thesis Fig. 4.17); PNG when ``out``.

    ``sets`` override :class:`Parameters` fields (e.g. ``t_end=8.0``). Returns
    {"small": history, "finite": history}.
    """
    from dataclasses import replace

    hist = {}
    for strain in ("small", "finite"):
        p = replace(Parameters(), strain=strain, **sets)
        hist[strain] = solve(p, method, settings)[1]
    fig, ax = _column.figure(out)
    if fig is not None:
        for strain, style in (("small", "-"), ("finite", "--")):
            h = hist[strain]
            for k, z in enumerate(h["depths"]):
                ax.plot(h["t"], h["p"][:, k] / h["p0"], style, color=f"C{k}",
                        label=f"{strain}, z = {z:.0f} m")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("p / p0")
        ax.set_title(f"consolidation, {method}: finite strain dissipates faster")
        ax.legend(fontsize=7, ncol=2)
        _column.save(fig, out, f"consolidation_small_vs_finite_{method}.png")
    return hist
