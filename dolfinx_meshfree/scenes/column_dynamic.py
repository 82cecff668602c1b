# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

"""Drained elastic column under a surface step load: P wave (thesis §4.3.1.1)."""

# # Drained elastic column under a surface step load: a P wave (thesis §4.3.1.1)
#
# This scene illustrates how to:
# - run the single-phase dynamic model (3.115 without pressure) with Newmark GN22
#   (beta = 1/4, gamma = 1/2, dt = 0.01 s) on any FE or meshfree space;
# - measure the period and the wave arrival against the 1D wave solution;
# - compare the consistent and the lumped mass (``mass=lumped``: row sum, HRZ for quadratic
#   elements; docs/performance.md).
#
# H = 10 m (width 1 m, 1 m cells), E = 1 MPa, nu = 0.4, rho = 1820 kg/m^3, rigid base, rollers
# on the sides (oedometric: P-wave speed c = sqrt(M / rho), M = lambda + 2 mu), a step load P
# (thesis 0.2 and 10 kPa) on the top at t = 0+, no gravity, initial acceleration from
# equilibrium. The top oscillates about -P H / M with period T = 4 H / c = 1.166 s.
#
# Metrics: ``period_error`` = |T_h / T - 1|, T_h = twice the mean spacing of the first three
# crossings of u_top - u_static (the first period); ``arrival_error`` = |t_h / t_a - 1| with
# t_a = (H - y_q) / c the arrival of the incident front at the quadrature points nearest to
# mid-height y_q, and t_h the first time their mean |sigma'_yy| reaches P / 2 (linear
# interpolation). Meshfree supports default to the thesis's h_max = 1.2 (``support``, in node
# spacings); :func:`support_sweep` charts h_max = 1.2 ... 4.

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from dolfinx_meshfree._host import MPI
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.scenes import _column
from dolfinx_meshfree.scenes._column import REQUIRED_GROUPS, mesh  # noqa: F401
from dolfinx_meshfree.scenes._series import state_series
from dolfinx_meshfree.solvers.dynamic import Model, Options, simulate
from dolfinx_meshfree.solvers.newmark import make_scheme

NAME = "column-dynamic"
SUMMARY = "drained elastic column H=10 m, surface step load, P wave (§4.3.1.1); load in kPa"

MESHFREE_DEFAULTS = {"support": 1.2}


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys); thesis values."""

    height: float = 10.0  # H [m]
    width: float = 1.0  # [m]
    mesh_size: float = 1.0  # [m]
    cell: Literal["triangle", "quadrilateral"] = "quadrilateral"
    E: float = 1.0e6  # [Pa]
    nu: float = 0.4
    rho: float = 1820.0  # [kg/m^3]
    load: float = 0.2  # surface load P [kPa] (thesis: 0.2 and 10 kPa)
    dt: float = 0.01  # [s]
    t_end: float = 2.5  # [s] (~2 periods)
    # time scheme (docs/time-integration.md); rho_inf: spectral radius at infinite frequency
    integrator: Literal["newmark", "generalized-alpha", "hht"] = "newmark"
    rho_inf: float = 1.0  # generalized-alpha: 0..1, hht: 0.5..1 (ignored by newmark)
    beta: float = 0.25  # Newmark beta (integrator=newmark only)
    gamma: float = 0.5  # Newmark gamma (integrator=newmark only)
    tol: float = 1.0e-8  # Newton tolerance, residual and increment (solvers.newton.newton_step)
    strain: Literal["small", "finite"] = "small"
    rate: str = "jaumann"  # stress rate when strain=finite
    newton: Literal["full", "modified"] = "full"
    # linear elastic + small strain: one factorisation per step size, one solve per step
    # (solvers.linear_step); newton: Newton iterations as for a nonlinear law
    solver: Literal["auto", "linear", "newton"] = "auto"
    # lumped: row sum (HRZ for quadratic FE); lumped-hrz: HRZ for any space (solvers.mass)
    mass: Literal["consistent", "lumped", "lumped-hrz"] = "consistent"
    rayleigh_alpha: float = 0.0  # Rayleigh C = alpha M + beta K0 [1/s]
    rayleigh_beta: float = 0.0  # [s]
    quad_degree: int = 0  # 0: 2 x the displacement degree
    dirichlet: Literal["auto", "strong", "nitsche", "penalty"] = "auto"
    assembler: Literal["custom", "dolfinx"] = "custom"  # cell integrals: ours | UFL (FE only)
    nitsche_alpha: float = 100.0
    output_interval: float = 0.0  # [s] ParaView time series (0: none; scenes/_series.py)


def wave_speed(p: Parameters) -> float:
    """P-wave (oedometric) speed c = sqrt(M / rho) [m/s]."""
    M = p.E * (1 - p.nu) / ((1 + p.nu) * (1 - 2 * p.nu))
    return float(np.sqrt(M / p.rho))


def run(p: Parameters, method: str, settings, out):
    """Solve the column; the JSON dict with ``period_error`` and ``arrival_error``."""
    return solve(p, method, settings, out)[0]


def _crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    i = np.flatnonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)
    return t[i] + x[i] / (x[i] - x[i + 1]) * (t[i + 1] - t[i])


def solve(p: Parameters, method: str, settings, out=None) -> tuple[dict, dict]:
    """Solve the column; (JSON dict, history of t, top displacement, mid-height stress)."""
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    tm = mesh(p)
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    su = _column.space(tm, method, settings)  # more than one rank: owned nodes + halo
    t_space = time.perf_counter() - t0
    P = p.load * 1e3
    model = Model(
        tm, su, Hooke(p.E, p.nu), BiotParameters(rho=p.rho, gravity=(0.0, 0.0)),
        displacements=_column.oedometric_supports(), tractions=[_column.surface_load(P)],
    )
    opt = Options(
        mode="dynamic", rate="small" if p.strain == "small" else p.rate,
        scheme=make_scheme(p.integrator, p.rho_inf, p.beta, p.gamma), newton=p.newton,
        solver=p.solver, mass=p.mass,
        tol_residual=p.tol, tol_increment=p.tol,
        quad_degree=_column.quad_degree(p, method, settings),
        rayleigh=(p.rayleigh_alpha, p.rayleigh_beta), dirichlet=p.dirichlet,
        nitsche_alpha=p.nitsche_alpha, backend=p.assembler,
    )
    X = su.node_coordinates()
    comm = tm.mesh.comm  # more than one rank: sums and counts over the owned nodes / points
    top = _column.owned_nodes(su, np.isclose(X[:, 1], p.height))
    Nu = su.nodal_matrix()
    mid = None
    y_mid = None

    def record(state, s):
        nonlocal mid, y_mid
        if mid is None:
            y = s.quad.x[:, 1]
            y_mid = _nearest_height(y, p.height / 2, comm)
            mid = np.flatnonzero(np.isclose(y, y_mid))
            if comm.size == 1:  # the height of the first such point (as before)
                y_mid = float(y[mid[0]])
        if comm.size > 1:  # (sum, count) per rank, reduced after the run
            return ((Nu @ state.U)[top, 1].sum(), top.size,
                    state.sigma[mid, 1, 1].sum(), mid.size)
        return (Nu @ state.U)[top, 1].mean(), state.sigma[mid, 1, 1].mean()

    n = int(round(p.t_end / p.dt))
    with state_series(out, f"column_dynamic_{method}_series.xdmf", tm, su, model.law,
                      interval=p.output_interval, record=record) as rec:
        res = simulate(model, opt, p.dt * np.arange(1, n + 1), record=rec, desc="P wave")
    t = np.array(res.times)
    if comm.size > 1:
        sums = _column.sum_ranks(np.array(res.records, dtype=float), comm)
        u_top, s_mid = sums[:, 0] / sums[:, 1], sums[:, 2] / sums[:, 3]
    else:
        u_top = np.array([r[0] for r in res.records])
        s_mid = np.array([r[1] for r in res.records])
    c = wave_speed(p)
    M = p.rho * c**2
    u_static = -P * p.height / M
    T = 4 * p.height / c
    tz = _crossings(t, u_top - u_static)
    period_error = float(abs(2 * np.mean(np.diff(tz[:3])) / T - 1)) if tz.size >= 3 else None
    t_arr = (p.height - y_mid) / c
    ta = _crossings(t, np.abs(s_mid) - 0.5 * P)
    arrival_error = float(abs(ta[0] / t_arr - 1)) if ta.size else None
    if out is not None and comm.rank == 0:  # from the reduced histories: rank 0 draws
        fig, ax = _column.figure(out)
        ax.plot(t, -u_top * 1e3, label=f"{method}, {p.strain} strain")
        ax.axhline(-u_static * 1e3, color="k", lw=0.5, ls=":", label="static P H / M")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("settlement of the top [mm]")
        ax.set_title(f"column-dynamic, P = {p.load} kPa (T = 4H/c = {T:.3f} s)")
        ax.legend(fontsize=8)
        _column.save(fig, out, f"column_dynamic_{method}_{p.strain}_{p.load:g}kPa.png")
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
        "dofs": int(2 * _column.global_count(su)),
        "errors": None,
        "metrics": {
            "period_error": period_error,
            "arrival_error": arrival_error,
            "steps": len(res.iterations),
            **res.newton_metrics(),
        },
        "timings": timings,
    }
    history = {"t": t, "u_top": u_top, "sigma_mid": s_mid, "residuals": res.residuals,
               "iterations": res.iterations, "state": res.state}
    return result, history


def _nearest_height(y: np.ndarray, target: float, comm) -> float:
    """The point height nearest to ``target`` (first in point order; over all ranks).

    Several ranks: the smallest distance, ties to the lowest rank, then its first point.
    """
    k = int(np.argmin(np.abs(y - target))) if y.size else -1
    if comm.size == 1:
        return float(y[k])
    mine = (float(abs(y[k] - target)) if k >= 0 else np.inf, float(y[k]) if k >= 0 else 0.0)
    every = comm.allgather(mine)
    best = min(range(comm.size), key=lambda r: (every[r][0], r))
    return every[best][1]


def support_sweep(out, methods=("rpim", "efgm", "rkpm"), supports=(1.2, 2.0, 3.0, 4.0),
                  params: Parameters | None = None) -> dict:
    """Top displacement for h_max = supports (node spacings) per method; PNG + errors dict."""
    from dolfinx_meshfree.meshfree import MeshfreeSettings

    p = params or Parameters()
    rows = {}
    fig, axes = None, None
    if out is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(methods), 1, figsize=(6, 2.6 * len(methods)), sharex=True)
    fem, hist_fem = solve(p, "fem-q1", None)
    for k, m in enumerate(methods):
        kernel = "wendland-c2" if m in ("rpim", "mlsrbf", "csrbf") else "spline2"
        for h in supports:
            st = replace(MeshfreeSettings(), method=m, support=h, kernel=kernel)
            res, hist = solve(p, m, st)
            rows[f"{m}@{h:g}"] = res["metrics"]
            if axes is not None:
                axes[k].plot(hist["t"], -hist["u_top"] * 1e3, lw=1, label=f"h_max = {h:g}")
        if axes is not None:
            axes[k].plot(hist_fem["t"], -hist_fem["u_top"] * 1e3, "k:", lw=1, label="fem-q1")
            axes[k].set_title(m, fontsize=9)
            axes[k].set_ylabel("settlement [mm]")
            axes[k].legend(fontsize=7, ncol=3)
    rows["fem-q1"] = fem["metrics"]
    if axes is not None:
        axes[-1].set_xlabel("t [s]")
        from pathlib import Path

        Path(out).mkdir(parents=True, exist_ok=True)
        _column.save(fig, out, "column_dynamic_support_sweep.png")
    return rows


def small_vs_finite(out, method: str = "rpim", load: float = 10.0, settings=None) -> dict:
    """Top displacement in small and finite strain at ``load`` [kPa] (thesis Figs. 4.13-4.14).

    Returns {"small": history, "finite": history}; writes a PNG when ``out`` is given.
    """
    from dolfinx_meshfree.meshfree import MeshfreeSettings

    if settings is None and method not in ("fem-p1", "fem-p2", "fem-q1", "fem-q2"):
        kernel = "wendland-c2" if method in ("rpim", "mlsrbf", "csrbf") else "spline2"
        settings = replace(MeshfreeSettings(), method=method, kernel=kernel,
                           **MESHFREE_DEFAULTS)
    hist = {}
    for strain in ("small", "finite"):
        p = replace(Parameters(), load=load, strain=strain)
        hist[strain] = solve(p, method, settings)[1]
    fig, ax = _column.figure(out)
    if fig is not None:
        for strain, h in hist.items():
            ax.plot(h["t"], -h["u_top"] * 1e3, label=f"{strain} strain")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("settlement of the top [mm]")
        ax.set_title(f"column-dynamic, {method}, P = {load:g} kPa")
        ax.legend()
        _column.save(fig, out, f"column_dynamic_small_vs_finite_{method}_{load:g}kPa.png")
    return hist
