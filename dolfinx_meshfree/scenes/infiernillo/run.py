"""El Infiernillo run: one method from the mesh to the histories, several side by side.

:func:`run_method` walks the data flow of the package for one method: spaces and quadrature,
zones and laws, the staged construction (:mod:`.construction`), the boundary conditions of
the rigid or compliant base, the u-p driver's time loop (``solvers.dynamic``) with optional
checkpoint / restart, and the metrics (:mod:`.outputs`). :func:`run` is the scene's entry
point (``dolfinx-meshfree run infiernillo``).
"""

from __future__ import annotations

import dataclasses
import resource
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.scenes._series import state_series
from dolfinx_meshfree.scenes.infiernillo.case import (
    G_STD,
    MESHFREE_DEFAULTS,
    REQUIRED_GROUPS,
    Parameters,
    area_mean,
    base_acceleration,
    base_record,
    base_velocity,
    hydraulic_fields,
    initial_pore_pressure,
    inside_polygon,
    mesh,
    rock_boundary,
    water_traction,
    zone_field,
    zone_laws,
    zone_of_points,
)
from dolfinx_meshfree.scenes.infiernillo.checkpoint import load_checkpoint, save_checkpoint
from dolfinx_meshfree.scenes.infiernillo.construction import (
    construct,
    start_law,
    static_base_reaction,
)
from dolfinx_meshfree.scenes.infiernillo.outputs import (
    history_metrics,
    pore_metrics,
    save_final_state,
    write_outputs,
)
from dolfinx_meshfree.solvers.newmark import make_scheme

__all__ = [
    "Discretisation",
    "Problem",
    "discretise",
    "histories",
    "method_result",
    "method_settings",
    "monitors",
    "pressure_space",
    "run",
    "run_method",
    "seismic_problem",
    "shake",
]

Array = npt.NDArray[np.float64]


def pressure_space(method: str, tm: Any, settings: Any) -> tuple[Any, str]:
    """Pressure space of a coupled run and the stabilisation it needs.

    FEM: ``fem-q2`` -> Taylor-Hood Q2/Q1 (inf-sup stable, no stabilisation); ``fem-q1`` ->
    equal order Q1/Q1 with the projection stabilisation (the thesis's equal order, the same
    treatment as the meshfree pairs, and a third of the Q2/Q1 cost). Meshfree: the same space
    (nodes, basis, kernel) for p, ``stabilization=projection``.
    """
    from dolfinx_meshfree.spaces import make_space

    if method == "fem-q2":
        return make_space("fem-q1", tm.mesh), "none"
    if method == "fem-q1":
        return make_space("fem-q1", tm.mesh), "projection"
    return make_space(method, tm.mesh, settings, distributed=tm.mesh.comm.size > 1), "projection"


@dataclass(frozen=True)
class Discretisation:
    """Spaces and quadrature of one method on the dam, with the per-point zone data."""

    tm: Any  # the tagged mesh
    space: Any  # displacement space
    quad: Any  # cell quadrature (points X_q, weights w_q |det J|)
    op: Any  # PointOperators of ``space`` at ``quad``
    qdeg: int  # quadrature degree
    p_space: Any  # pressure space (coupled) or None
    stabilization: str  # "projection" or "none" (coupled)
    zq: npt.NDArray[np.int64]  # zone of each point (index into ZONES)
    rho: Array  # mixture density per point [kg/m^3]
    P0: Array  # initial pore pressure at the pressure nodes [Pa] (drained: empty)
    p0_q: Array | None  # the same at the points (None: drained)
    hydro: dict[str, Array]  # n0, mobility, rho_w per point (coupled)
    opp: Any = None  # PointOperators of ``p_space`` at ``quad`` (coupled) or None


def discretise(p: Parameters, method: str, settings: Any, tm: Any) -> Discretisation:
    """Displacement (and pressure) space, quadrature, operators and zones of ``method``."""
    from dolfinx_meshfree.quadrature import cell_quadrature
    from dolfinx_meshfree.spaces import (
        FE_METHODS,
        is_interpolating,
        make_space,
        quadrature_degree,
    )

    if method not in FE_METHODS and method in ("rpim", "pim", "csrbf", "rki", "cpum"):
        settings = dataclasses.replace(settings, interpolating=False)  # Kronecker already
    distributed = tm.mesh.comm.size > 1  # each rank: its owned cells' points, owned + halo
    space = make_space(method, tm.mesh, settings, distributed=distributed)
    if not is_interpolating(space):
        raise InputError(
            f"method {method} with interpolating=false: the zoned laws need strong base "
            "conditions; use --set interpolating=true (the thesis's modified weights)"
        )
    qdeg = quadrature_degree(method, p.quad_degree, meshfree=4)  # 3x3 Gauss, as the thesis
    quad = cell_quadrature(tm.mesh, qdeg, distributed=distributed)
    op = space.operators(quad)
    p_space, stabilization, opp = None, "none", None
    if p.drainage == "coupled":
        p_space, stabilization = pressure_space(method, tm, settings)
        opp = p_space.operators(quad)
    zq = zone_of_points(tm, quad.cell)
    rho = zone_field("density", zq)  # per zone, saturated (toml)
    P0, p0_q, hydro = np.zeros(0), None, {}
    if p_space is not None:
        P0 = initial_pore_pressure(p, p_space.node_coordinates())
        p0_q = opp.interpolate(P0[:, None])[0][:, 0]  # the driver's p at the points
        hydro = hydraulic_fields(p, zq, quad.x)
    return Discretisation(tm, space, quad, op, qdeg, p_space, stabilization, zq, rho, P0, p0_q,
                          hydro, opp)


@dataclass(frozen=True)
class Problem:
    """The seismic problem of the built dam for the u-p driver (``solvers.dynamic``)."""

    model: Any  # dyn.Model: spaces, law, parameters, boundary conditions, sigma0, p0
    options: Any  # dyn.Options: rate, Newton, damping, base acceleration
    prepared: Any  # dyn.setup(model, options): operators built once per run
    start: Any  # dyn.State at t = 0: U = 0 on the built dam, sigma0, the law's state, p0
    base_acceleration: Any  # a_b(t) (2,) [m/s^2] (also recorded on a compliant base)
    base_nodes: npt.NDArray[np.int64]


def seismic_problem(p: Parameters, d: Discretisation, sigma0: Array, law: Any,
                    law_state0: dict[str, Array], info: dict[str, Any]) -> Problem:
    """Boundary conditions, model, options and state at t = 0 of the shaking.

    Rigid base: u = 0 there, the record as the base acceleration of the relative motion.
    Compliant base: Lysmer-Kuhlemeyer dashpots, the outcrop record as an incident wave, the
    construction's static base reaction as a constant load (adds ``base_reaction_*`` and
    ``static_residual_interior`` to ``info``). Coupled: p = p0 on the drained faces.
    """
    from dolfinx_meshfree.physics.biot import BiotParameters
    from dolfinx_meshfree.solvers import dynamic as dyn
    from dolfinx_meshfree.solvers.boundary import (
        Displacement,
        Pressure,
        Traction,
        boundary_nodes,
        incident_wave,
    )

    coupled, compliant = p.drainage == "coupled", p.base == "compliant"
    tm, space, P0, hydro = d.tm, d.space, d.P0, d.hydro
    rec = base_record(p)
    ab = base_acceleration(p, rec)
    zero = lambda X, t: np.zeros((len(X), 2))  # noqa: E731
    tractions = [Traction("upstream_face", water_traction(p))] if p.reservoir else []
    displacements, absorbing = [Displacement("base", (0, 1), zero)], []
    if compliant:  # total displacements; dashpots + incident wave instead of the rigid base
        rock = rock_boundary(p)
        vout = base_velocity(p, rec)
        absorbing = [rock]
        tractions.append(incident_wave(rock, lambda t: 0.5 * vout(t)))  # outcrop: v_inc = v/2
        displacements = []
    pressures = []
    if coupled:
        p0_fun = lambda X, t: initial_pore_pressure(p, X)  # noqa: E731
        pressures = [Pressure(g, p0_fun) for g in ("upstream_face", "crest", "downstream_face")]
        params = BiotParameters(rho=d.rho, gravity=(0.0, -G_STD), n0=hydro["n0"],
                                beta_w=p.fluid_compressibility, mobility=hydro["mobility"],
                                rho_w=hydro["rho_w"])
    else:
        params = BiotParameters(rho=d.rho, gravity=(0.0, -G_STD))
    model = dyn.Model(
        tm, space, law, params, p_space=d.p_space, displacements=displacements,
        tractions=tractions, pressures=pressures, absorbing=absorbing, sigma0=sigma0,
        p0=P0 if coupled else None,
    )
    options = dyn.Options(
        mode="dynamic", rate=p.rate, newton=p.newton, tol_increment=p.tol, tol_residual=p.tol,
        scheme=make_scheme(p.integrator, p.rho_inf),
        max_iterations=p.max_iterations, line_search=p.line_search,
        quad_degree=d.qdeg, dirichlet="strong", rayleigh=tuple(p.rayleigh),
        mass=p.mass,
        base_acceleration=None if compliant else ab, stabilization=d.stabilization,
    )
    nq, z = d.quad.size, np.zeros((space.n, 2))
    # U = 0 on the built dam, construction stress, consistent radii, p0
    start = dyn.State(0.0, z.copy(), z.copy(), z.copy(), P0.copy(), np.zeros(P0.size), sigma0,
                      law_state0, np.zeros((nq, 2, 2)))
    s = dyn.setup(model, options, quad=d.quad, operators=(d.op, d.opp))
    base_nodes = boundary_nodes(tm, space, "base")
    if compliant:  # the construction's base reaction, kept as a constant load
        loads = static_base_reaction(s, start)
        model = dataclasses.replace(model, nodal_loads=loads)
        s = dataclasses.replace(s, model=model)
        interior = np.ones(space.n, bool)
        interior[base_nodes] = False
        # [N/m] on the dam, + upward / downstream (= R_u on the base: weight and water)
        info["base_reaction_vertical"] = float(loads[1::2][~interior].sum())
        info["base_reaction_horizontal"] = float(loads[0::2][~interior].sum())
        info["static_residual_interior"] = float(np.abs(loads.reshape(-1, 2)[interior]).max())
    return Problem(model, options, s, start, ab, base_nodes)


def monitors(p: Parameters, d: Discretisation, problem: Problem, info: dict[str, Any]):
    """The record function of the time loop and the monitored nodes.

    Returns ``(record, nodes)``: ``record(state, setup)`` gives U and A at CC and DM, the core's
    excess pore pressures (coupled; adds ``probe_xy``, ``core_pressure_nodes`` to ``info``) and
    the base nodes' mean U and A (compliant); ``nodes`` maps "CC", "DM" to node indices.
    """
    from dolfinx_meshfree.meshing.infiernillo import (
        locate_vertices,
        monitoring_points,
        nested_trapezoids,
        section,
    )

    coupled, compliant = p.drainage == "coupled", p.base == "compliant"
    pts = monitoring_points(dm="crest") if p.dm == "crest" else monitoring_points(dm="face")
    comm = d.tm.mesh.comm
    if comm.size > 1:  # the owner of the nearest node records it (-1 elsewhere); summed later
        node, xy = _probe_nodes(d.space, pts)
    else:
        node = locate_vertices(d.space.node_coordinates(), pts)
        xy = {k: d.space.node_coordinates()[i].tolist() for k, i in node.items()}
    ic, idm, P0, base_nodes = node["CC"], node["DM"], d.P0, problem.base_nodes
    core_nodes, probe = np.zeros(0, np.int64), -1
    if coupled:
        Xp = d.p_space.node_coordinates()
        core_nodes = np.flatnonzero(inside_polygon(Xp, nested_trapezoids(section())["core"]))
        probe = int(np.argmin(np.linalg.norm(Xp - np.array([0.0, 50.0]), axis=1)))
        info["probe_xy"] = [float(v) for v in Xp[probe]]
        info["core_pressure_nodes"] = int(core_nodes.size)

    def record(state: Any, _s: Any) -> Array:
        if comm.size > 1:  # this rank's share: the probes it owns, zeros for the others
            return np.concatenate([_owned_row(state.U, ic), _owned_row(state.U, idm),
                                   _owned_row(state.A, ic), _owned_row(state.A, idm)])
        parts = [state.U[ic], state.U[idm], state.A[ic], state.A[idm]]
        if coupled:
            dp = state.P[core_nodes] - P0[core_nodes]
            parts.append(np.array([dp.max(), dp.min(), dp.mean(), state.P[probe] - P0[probe]]))
        if compliant:
            parts += [state.U[base_nodes].mean(axis=0), state.A[base_nodes].mean(axis=0)]
        return np.concatenate(parts)

    return record, {"CC": ic, "DM": idm, "core": core_nodes, "xy": xy}


def _probe_nodes(space: Any, points: dict[str, Any], tol: float = 1e-6
                 ) -> tuple[dict[str, int], dict[str, list[float]]]:
    """Distributed twin of ``locate_vertices``: per named point, the nearest node over all ranks.

    Returns its local index on the rank that owns it (the lowest of equally near ones), -1
    on the others, and its coordinates on every rank (``scenes._column.probe_nodes``).

    Raises:
        InputError: a point is farther than ``tol`` [m] from every node (on every rank alike).
    """
    from dolfinx_meshfree.scenes._column import probe_nodes

    names = list(points)
    P = np.array([points[n] for n in names], dtype=float)
    idx, X = probe_nodes(space, P)
    far = [n for n, a, b in zip(names, X[:, :2], P, strict=True) if np.linalg.norm(a - b) > tol]
    if far:
        raise InputError(
            f"monitoring point(s) {', '.join(far)} are not mesh vertices "
            f"(tolerance {tol} m); rebuild the mesh with the infiernillo builder"
        )
    return ({n: int(i) for n, i in zip(names, idx, strict=True)},
            {n: X[k].tolist() for k, n in enumerate(names)})


def _owned_row(values: Array, i: int) -> Array:
    """values[i] (a node's (2,) row) where this rank owns the probe (i >= 0), else zeros."""
    return np.asarray(values[i], dtype=float) if i >= 0 else np.zeros(values.shape[1])


#: failed Newton attempts kept in the JSON (``newton_failures``; the counts cover all)
MAX_FAILURES = 200


def _per_second(failures: list[dict], t_end: float) -> list[int]:
    """Failed attempts (halvings) per second of the record, by the attempt's end time."""
    n = np.zeros(max(int(np.ceil(t_end)), 1), dtype=np.int64)
    for f in failures:
        n[min(int(f.get("t", 0.0)), len(n) - 1)] += 1
    return n.tolist()


def shake(p: Parameters, method: str, problem: Problem, record: Any, state0: Any,
          times: list, records: list, out: Path | None, sigma0: Array,
          info: dict[str, Any]) -> tuple[Any, list, list, int]:
    """The time loop from ``state0`` to ``stop`` (or ``duration``), Newmark average acceleration.

    With ``checkpoint`` the loop stops there once and writes ``checkpoint_<method>.npz`` into
    ``out``. ``times``, ``records``: the histories so far (a restart's), extended here.

    Returns:
        The final state, the times and records of every step (the start included), and the
        number of Newton iterations.
    """
    from dolfinx_meshfree.solvers import dynamic as dyn

    n_steps = int(round(p.duration / p.dt))
    t_all = p.dt * np.arange(1, n_steps + 1)
    t_end = p.stop or p.duration
    segments = []
    if p.checkpoint > 0 and state0.t < p.checkpoint < t_end:
        segments = [p.checkpoint, t_end]
    else:
        segments = [t_end]
    state = state0
    iterations, relative, halvings, redecided = 0, [0.0], 0, 0
    failures: list[dict] = []
    for seg_end in segments:
        ts = t_all[(t_all > state.t + 1e-9 * p.dt) & (t_all <= seg_end + 1e-9 * p.dt)]
        res = dyn.simulate(problem.model, problem.options, ts, record=record, state=state,
                           prepared=problem.prepared, desc=f"shaking {method}")
        iterations += res.newton_iterations
        relative += res.relative
        halvings += res.halvings
        redecided += res.redecided
        failures += res.failures
        first = 0 if not times else 1  # drop the repeated start record of a segment
        times += res.times[first:]
        records += res.records[first:]
        state = res.state
        if out is not None and p.checkpoint > 0 and abs(seg_end - p.checkpoint) < 1e-9:
            out.mkdir(parents=True, exist_ok=True)
            save_checkpoint(out / f"checkpoint_{method}.npz", state, sigma0, p, method,
                            times, records, info)
    # Newton metrics of this run (solvers.dynamic.Result.newton_metrics), into the JSON metrics
    info.update(newton_iterations_mean=iterations / max(len(relative) - 1, 1),
                halvings=halvings, worst_relative_residual=float(max(relative)),
                redecided_points=redecided, halving_reasons=dyn.failure_reasons(failures),
                halvings_per_second=_per_second(failures, t_end),
                newton_failures=failures[:MAX_FAILURES])
    return state, times, records, iterations


def histories(p: Parameters, problem: Problem, times: list, records: list) -> dict[str, Array]:
    """Named histories (nt,) from the records: base input, CC / DM displacements, accelerations.

    Rigid base: displacements relative to the base, accelerations made absolute (+ a_b);
    compliant: both total. Coupled: the core's excess pore pressures; compliant: the base
    nodes' mean motion.
    """
    compliant = p.base == "compliant"
    times = np.asarray(times)
    h = np.asarray(records)  # (nt, 8 + ...): U_CC, U_DM, A_CC, A_DM, [pore], [base]
    a_b = np.array([problem.base_acceleration(t) for t in times])
    add = np.zeros_like(a_b) if compliant else a_b  # compliant: U, A are total already
    hist = {
        "t": times, "ab_x": a_b[:, 0], "ab_y": a_b[:, 1],
        "cc_ux": h[:, 0], "cc_uy": h[:, 1], "dm_ux": h[:, 2], "dm_uy": h[:, 3],
        "cc_ax": h[:, 4] + add[:, 0], "cc_ay": h[:, 5] + add[:, 1],
        "dm_ax": h[:, 6] + add[:, 0], "dm_ay": h[:, 7] + add[:, 1],
    }  # fmt: skip
    col = 8
    if p.drainage == "coupled":
        hist.update(core_dp_max=h[:, col], core_dp_min=h[:, col + 1],
                    core_dp_mean=h[:, col + 2], probe_dp=h[:, col + 3])
        col += 4
    if compliant:
        hist.update(base_ux=h[:, col], base_uy=h[:, col + 1], base_ax=h[:, col + 2],
                    base_ay=h[:, col + 3])
    return hist


def run_method(p: Parameters, method: str, settings: Any, out: Path | None,
               tm: Any = None) -> dict[str, Any]:
    """Construction and seismic run of one method; returns histories, final state, metrics.

    The stages, in the order demos/demo_infiernillo.py walks them: :func:`discretise`,
    :func:`~.construction.construct` (or a checkpoint), :func:`~.construction.start_law`,
    :func:`seismic_problem`, :func:`monitors`, :func:`shake`, :func:`histories`.
    """
    from dolfinx_meshfree.parallel import distributed_refusal, require_serial

    cpu0, wall0 = time.process_time(), time.perf_counter()
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    tm = tm if tm is not None else mesh(p)
    reason = distributed_refusal("infiernillo", method, p, out is not None, settings)
    if reason is not None:  # API users too: the serial-only paths refuse on > 1 rank
        require_serial(reason, tm.mesh.comm)
    tm.require(REQUIRED_GROUPS)
    timings["mesh"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    d = discretise(p, method, settings, tm)
    timings["shape_functions"] = time.perf_counter() - t0
    laws = zone_laws(p)
    t0 = time.perf_counter()
    info: dict[str, Any] = {}
    if p.restart:
        state0, sigma0, times, records, info = load_checkpoint(p.restart, p, method)
    else:
        sigma0, info = construct(p, tm, d.space, d.quad, d.op, laws, d.zq, d.rho, d.p0_q)
        state0, times, records = None, [], []
    law, law_state0, info_ls = start_law(p, laws, d.zq, sigma0, tm.mesh.comm)
    if not p.restart:
        info.update(info_ls)
    timings["construction"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    problem = seismic_problem(p, d, sigma0, law, law_state0, info)
    state0 = state0 if state0 is not None else problem.start
    timings["setup"] = time.perf_counter() - t0
    record, nodes = monitors(p, d, problem, info)
    t0 = time.perf_counter()
    with state_series(out, f"series_{method}.xdmf", tm, d.space, law, d.p_space,
                      p.output_interval, record) as rec:  # ParaView time series (or record)
        state, times, records, iterations = shake(p, method, problem, rec, state0, times,
                                                  records, out, sigma0, info)
    timings["steps"] = time.perf_counter() - t0
    comm = tm.mesh.comm
    if comm.size > 1:  # the probes' owners recorded them, the others zeros
        from dolfinx_meshfree.scenes._column import sum_ranks

        records = list(sum_ranks(np.asarray(records, dtype=float), comm))
    timings["total"] = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    if comm.size > 1:  # the slowest rank's stage times
        from dolfinx_meshfree._host import MPI

        timings = {k: comm.allreduce(v, op=MPI.MAX) for k, v in timings.items()}
    hist = histories(p, problem, times, records)
    return method_result(p, method, d, state, hist, info, nodes, sigma0, iterations, cpu,
                         timings)


def method_result(p: Parameters, method: str, d: Discretisation, state: Any,
                  hist: dict[str, Array], info: dict[str, Any], nodes: dict[str, Any],
                  sigma0: Array, iterations: int, cpu: float,
                  timings: dict[str, float]) -> dict[str, Any]:
    """The run of one method as :func:`~.outputs.write_outputs` takes it, with its metrics.

    ``metrics``: :func:`~.outputs.history_metrics`, the construction and start ``info``, the
    core's excess pore pressures (coupled), ``cpu_time`` [s] (``cpu``), ``wall_time``
    (``timings["total"]``), ``newton_iterations``, ``peak_memory_mb``, ``density`` (the
    area-weighted mean [kg/m^3]) and ``steps``.
    """
    metrics = history_metrics(p, hist)
    metrics.update(info)
    if p.drainage == "coupled":
        metrics.update(pore_metrics(hist, state, d.P0, nodes["core"], d.p_space, d.quad, sigma0))
    comm = d.tm.mesh.comm
    memory = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    dofs = int(state.U.size + state.P.size)
    metrics["cpu_time"] = cpu
    metrics["wall_time"] = timings["total"]
    metrics["newton_iterations"] = iterations
    metrics["peak_memory_mb"] = memory
    metrics["density"] = area_mean(d.quad, d.rho)  # area-weighted mean of the zones' rho
    if comm.size > 1:  # docs/parallel.md: CPU summed over the ranks (and per rank), the
        # largest memory, the whole dam's density and DOF count
        from dolfinx_meshfree._host import MPI
        from dolfinx_meshfree.scenes._column import global_count

        metrics["cpu_time_per_rank"] = [float(c) for c in comm.allgather(cpu)]
        metrics["cpu_time"] = float(sum(metrics["cpu_time_per_rank"]))
        metrics["peak_memory_mb"] = comm.allreduce(memory, op=MPI.MAX)
        mass = comm.allreduce(np.array([np.sum(d.quad.w * d.rho), np.sum(d.quad.w)]), op=MPI.SUM)
        metrics["density"] = float(mass[0] / mass[1])
        metrics["ranks"] = comm.size
        dofs = 2 * global_count(d.space) + (0 if d.p_space is None else global_count(d.p_space))
    metrics["steps"] = int(len(hist["t"]) - 1)
    return {
        "method": method, "tm": d.tm, "space": d.space, "state": state, "history": hist,
        "metrics": metrics, "timings": timings, "dofs": int(dofs),
        "nodes": {k: list(nodes["xy"][k]) for k in ("CC", "DM")},
        "p_space": d.p_space, "p0": d.P0, "quad_x": d.quad.x,
    }


def method_settings(settings: Any, method: str, first: str) -> Any:
    """The meshfree settings of ``method`` in a run whose ``--method`` is ``first``.

    Radial-basis methods get their RBF (``spaces.RBF_DEFAULT_KERNEL``) unless a kernel was
    set; the others keep the thesis's quartic window when the registry gave ``first``'s RBF
    default to all.
    """
    from dolfinx_meshfree.spaces import RBF_DEFAULT_KERNEL

    if method in RBF_DEFAULT_KERNEL and settings.kernel == MESHFREE_DEFAULTS["kernel"]:
        return dataclasses.replace(settings, kernel=RBF_DEFAULT_KERNEL[method])
    if method not in RBF_DEFAULT_KERNEL and settings.kernel == RBF_DEFAULT_KERNEL.get(first):
        return dataclasses.replace(settings, kernel=MESHFREE_DEFAULTS["kernel"])
    return settings


def run(p: Parameters, method: str, settings: Any, out: Path | None) -> dict[str, Any]:
    """Run ``methods`` (or ``method``) and write the outputs; the CLI's JSON result (README.md)."""
    from dolfinx_meshfree.spaces import all_methods

    methods = list(p.methods) or [method]
    bad = [m for m in methods if m not in all_methods() or m.startswith("fem-p")]
    if bad:
        raise InputError(f"methods={','.join(bad)}: use fem-q1, fem-q2 or meshfree methods "
                         "(the dam mesh is quadrilateral)")
    if p.restart and len(methods) > 1:
        raise InputError("restart continues one method; give a single --method")
    t0 = time.perf_counter()
    tm = mesh(p)
    runs = []
    for m in methods:
        runs.append(run_method(p, m, method_settings(settings, m, method), out, tm))
    if out is not None:
        write_outputs(out, runs, p)
        for r in runs:
            save_final_state(out, r)
    main = runs[0]
    keys = ("crest_settlement", "dm_horizontal", "crest_peak_frequency", "crest_pga", "cpu_time")
    metrics = dict(main["metrics"])
    if len(runs) > 1:
        metrics["per_method"] = {r["method"]: {k: r["metrics"][k] for k in keys + (
            "wall_time", "crest_psa_peak", "crest_amplification", "peak_memory_mb", "finite",
            "steps", "newton_iterations")} for r in runs}
    timings = dict(main["timings"])
    timings.update({"neighbors": None, "assembly": None, "solve": timings.get("steps"),
                    "total": time.perf_counter() - t0})
    return {"dofs": main["dofs"], "errors": None, "metrics": metrics, "timings": timings}
