"""The dynamic driver's boundary terms, damping, base input, initial state and failure path."""

from dataclasses import replace

import numpy as np
import pytest

from dolfinx_meshfree.errors import NewtonDivergence
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.scenes import _column
from dolfinx_meshfree.solvers.boundary import Absorbing, Displacement
from dolfinx_meshfree.solvers.dynamic import Model, Options, simulate
from dolfinx_meshfree.solvers.newmark import Newmark, generalized_alpha, hht
from dolfinx_meshfree.spaces import make_space

H, E, NU, RHO, P = 10.0, 1e6, 0.4, 1820.0, 200.0
M = E * (1 - NU) / ((1 + NU) * (1 - 2 * NU))
C = np.sqrt(M / RHO)


def _zero(x, t):
    return np.zeros_like(x)


def _column_model(bottom="fixed", gravity=(0.0, 0.0), load=P, method="fem-q1"):
    tm = build(builders.column, height=H, width=1.0, mesh_size=0.5, cell="quadrilateral")
    space = make_space(method, tm.mesh)
    sides = [Displacement("left", (0,), _zero), Displacement("right", (0,), _zero)]
    absorbing = ()
    if bottom == "fixed":
        sides.append(Displacement("bottom", (0, 1), _zero))
    else:  # dashpot in y (P wave), u_x = 0
        sides.append(Displacement("bottom", (0,), _zero))
        absorbing = (Absorbing("bottom", RHO, C, C * 0.4),)
    return Model(
        tm, space, Hooke(E, NU), BiotParameters(rho=RHO, gravity=gravity),
        displacements=sides, tractions=[_column.surface_load(load)] if load else [],
        absorbing=absorbing,
    ), space


def _top(space):
    X = space.node_coordinates()
    top = np.flatnonzero(np.isclose(X[:, 1], H))
    return lambda state, s: state.U[top, 1].mean()


def test_lysmer_base_absorbs_the_wave():
    """With a dashpot rho c at the base the step wave leaves the column: after the front has
    reached the base the top keeps moving at v = P / (rho c) (no reflection), while a fixed
    base reflects it and the top reverses."""
    dt, n = 0.005, 200
    times = dt * np.arange(1, n + 1)
    res = {}
    for bottom in ("fixed", "absorbing"):
        model, space = _column_model(bottom)
        r = simulate(model, Options(mode="dynamic", quiet=True), times, record=_top(space))
        res[bottom] = np.array(r.records)
    t = np.concatenate([[0.0], times])
    late = (t > 2.4 * H / C) & (t < 3.4 * H / C)
    v_abs = np.gradient(res["absorbing"], t)[late]
    v_fix = np.gradient(res["fixed"], t)[late]
    assert np.isclose(v_abs.mean(), -P / (RHO * C), rtol=0.03)
    assert np.all(v_abs < 0)
    assert np.all(v_fix > 0)  # moving back up: the reflected wave


def test_base_acceleration_equals_reversed_gravity():
    a = 0.3 * 9.81
    times = 0.01 * np.arange(1, 41)
    m1, space = _column_model(load=0.0)
    o = Options(mode="dynamic", base_acceleration=lambda t: np.array([0.0, a]), quiet=True)
    r1 = simulate(m1, o, times, record=_top(space))
    m2, _ = _column_model(load=0.0, gravity=(0.0, -a))
    r2 = simulate(m2, Options(mode="dynamic", quiet=True), times, record=_top(space))
    assert np.abs(np.array(r1.records)).max() > 1e-4
    assert np.allclose(r1.records, r2.records, rtol=1e-12, atol=1e-15)


def test_rayleigh_damping_decays_the_oscillation():
    T = 4 * H / C
    times = 0.01 * np.arange(1, int(3 * T / 0.01))
    u = {}
    for alpha in (0.0, 0.5):
        model, space = _column_model()
        o = Options(mode="dynamic", rayleigh=(alpha, 1e-3), quiet=True)
        u[alpha] = np.array(simulate(model, o, times, record=_top(space)).records)
    static = -P * H / M
    t = np.concatenate([[0.0], times])
    third = t > 2 * T
    amp = {k: np.abs(v[third] - static).max() for k, v in u.items()}
    assert amp[0.5] < 0.6 * amp[0.0]


def test_initial_acceleration_from_equilibrium():
    """A step load at t = 0: a_0 = M^-1 F is non-zero at the loaded top only; no load: zero."""
    model, space = _column_model()
    r = simulate(model, Options(mode="dynamic", quiet=True), [0.01],
                 record=lambda st, s: st.A.copy())
    a0 = r.records[0][:, 1]
    X = space.node_coordinates()
    assert a0[np.isclose(X[:, 1], H)].mean() < 0
    # consistent mass: a_0 integrates to the load, sum(M a_0) = -P * width
    assert np.isclose((r.setup.mass @ r.records[0].ravel())[1::2].sum(), -P * 1.0, rtol=1e-10)
    model0, _ = _column_model(load=0.0)
    r0 = simulate(model0, Options(mode="dynamic", quiet=True), [0.01],
                  record=lambda st, s: st.A.copy())
    assert np.abs(r0.records[0]).max() == 0.0


def test_newton_divergence_after_halvings():
    model, _ = _column_model(load=5e5)  # 0.5 MPa on a 1 MPa soil: very large strain
    o = Options(mode="dynamic", rate="hughes-winget", max_iterations=1, max_halvings=2,
                quiet=True)
    with pytest.raises(NewtonDivergence, match="2 step halvings"):
        simulate(model, o, [0.05])


def test_step_halving_recovers():
    model, space = _column_model(load=5e4)
    o = Options(mode="dynamic", rate="hughes-winget", max_iterations=3, quiet=True)
    r = simulate(model, o, [0.2], record=_top(space))
    n = len(r.iterations)
    assert n > 1  # the step was split
    assert r.times == [0.0, 0.2] and max(r.iterations) <= 3
    # close to uniform substeps of the same count without the limit (the split is not uniform)
    ref = simulate(model, replace(o, max_iterations=25), 0.2 * np.arange(1, n + 1) / n,
                   record=_top(space))
    assert np.isclose(r.records[-1], ref.records[-1], rtol=0.01)


@pytest.mark.parametrize("method", ["fem-q1", "rkpm"])
def test_inflow_through_the_base_reaches_the_darcy_steady_state(method):
    """Inflow Phi at the base, drained top, no load: p(y) -> Phi (H - y) / K^ (Darcy)."""
    from dolfinx_meshfree.scenes import column_consolidation as cons
    from dolfinx_meshfree.solvers.boundary import Flux, Pressure

    Hc, K, phi = 30.0, 1e-6, 1e-3
    tm = build(builders.column, height=Hc, width=3.0, mesh_size=1.5, cell="quadrilateral")
    su, spp = make_space(method, tm.mesh), make_space(method, tm.mesh)
    model = Model(
        tm, su, Hooke(30e6, 0.2),
        BiotParameters(rho=2190.0, gravity=(0.0, 0.0), n0=0.3, beta_w=4.5e-10, mobility=K),
        p_space=spp, displacements=_column.oedometric_supports(),
        pressures=[Pressure("top", lambda x, t: np.zeros(len(x)))],
        fluxes=[Flux("bottom", lambda x, n, t: np.full(len(x), phi))],
    )
    p = replace(cons.Parameters(), t_end=60.0, dt=2.0, dt_first=0.01, dt_growth=1.3)
    o = Options(mode="quasi-static", scheme=Newmark(theta=1.0), stabilization="projection",
                nitsche_alpha=1000.0, quiet=True)
    res = simulate(model, o, cons.time_grid(p))
    X = spp.node_coordinates()
    p_nodes = spp.nodal_matrix() @ res.state.P
    exact = phi * (Hc - X[:, 1]) / K
    assert np.abs(p_nodes - exact).max() < 0.01 * exact.max()


@pytest.mark.parametrize("scheme", [Newmark(), generalized_alpha(0.9), hht(0.9)])
def test_dynamic_up_undrained_column_rings_at_the_undrained_wave_speed(scheme):
    """Dynamic u-p, K^ -> 0: the column is undrained, M_u = M + 1/(n0 beta_w), T = 4H/c_u.

    Also with the coupled alpha schemes (Chung-Hulbert for u, Jansen-Whiting-Hulbert for p at
    the same field point)."""
    from dolfinx_meshfree.solvers.boundary import Pressure

    Hc, Ec, nuc, rho, n0, bw = 30.0, 30e6, 0.2, 2190.0, 0.3, 4.5e-7
    tm = build(builders.column, height=Hc, width=3.0, mesh_size=1.5, cell="quadrilateral")
    su = make_space("fem-q2", tm.mesh)
    spp = make_space("fem-q1", tm.mesh)
    model = Model(
        tm, su, Hooke(Ec, nuc),
        BiotParameters(rho=rho, gravity=(0.0, 0.0), n0=n0, beta_w=bw, mobility=1e-14),
        p_space=spp, displacements=_column.oedometric_supports(),
        tractions=[_column.surface_load(1e4)],
        pressures=[Pressure("top", lambda x, t: np.zeros(len(x)))],
    )
    Mc = Ec * (1 - nuc) / ((1 + nuc) * (1 - 2 * nuc))
    Mu = Mc + 1.0 / (n0 * bw)
    T = 4 * Hc / np.sqrt(Mu / rho)
    dt = T / 100
    X = su.node_coordinates()
    top = np.flatnonzero(np.isclose(X[:, 1], Hc))
    res = simulate(model, Options(mode="dynamic", quad_degree=4, scheme=scheme, quiet=True),
                   dt * np.arange(1, 151), record=lambda st, s: st.U[top, 1].mean())
    u = np.array(res.records)
    t = np.array(res.times)
    x = u + 1e4 * Hc / Mu  # about the undrained static settlement
    i = np.flatnonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)
    tz = t[i] + x[i] / (x[i] - x[i + 1]) * dt
    assert abs(2 * np.mean(np.diff(tz[:3])) / T - 1) < 0.02


def _mixed_meshfree_column(p_nodes, mobility, beta_w):
    from dolfinx_meshfree.meshfree import MeshfreeSettings
    from dolfinx_meshfree.solvers.boundary import Pressure

    tm = build(builders.column, height=30.0, width=3.0, mesh_size=0.75, cell="quadrilateral")
    st = MeshfreeSettings(method="rkpm", support=2.0)
    su = make_space("rkpm", tm.mesh, st)
    spp = make_space("rkpm", tm.mesh, st, nodes=p_nodes)
    params = BiotParameters(rho=2190.0, gravity=(0.0, 0.0), n0=0.3, beta_w=beta_w,
                            mobility=mobility)
    model = Model(tm, su, Hooke(30e6, 0.2), params, p_space=spp,
                  displacements=_column.oedometric_supports(),
                  tractions=[_column.surface_load(1e6)],
                  pressures=[Pressure("top", lambda x, t: np.zeros(len(x)))])
    opt = Options(mode="quasi-static", scheme=Newmark(theta=1.0), nitsche_alpha=1000.0,
                  quiet=True)
    return model, opt, spp


COARSE = np.stack([a.ravel() for a in np.meshgrid(np.linspace(0, 3, 3), np.linspace(0, 30, 21))],
                  axis=1)  # p nodes at twice the u spacing


def test_meshfree_up_on_different_node_sets_matches_terzaghi():
    from dolfinx_meshfree.physics import closed_forms as cf
    from dolfinx_meshfree.scenes import column_consolidation as cons

    model, opt, spp = _mixed_meshfree_column(COARSE, 1e-6, 4.5e-10)
    probe = _column.nodes_at(spp, np.array([[1.5, 27.0], [1.5, 15.0], [1.5, 0.0]]))
    N = spp.nodal_matrix()
    p = replace(cons.Parameters(), t_end=8.0)
    res = simulate(model, opt, cons.time_grid(p), record=lambda st, s: (N @ st.P)[probe])
    t, ph = np.array(res.times), np.array(res.records)
    Mo = 30e6 * 0.8 / (1.2 * 0.6)
    cv = cf.consolidation_coefficient(1e-6, Mo, 0.3, 4.5e-10)
    p0 = cf.terzaghi_initial_pressure(1e6, Mo, 0.3, 4.5e-10)
    w = t >= 0.02 * 0.197 * 900 / cv
    z = 30.0 - spp.node_coordinates()[probe, 1]
    exact = np.stack([cf.terzaghi_pressure(zk, t[w], 30.0, cv, p0) for zk in z], axis=1)
    assert np.abs(ph[w] - exact).max() < 0.01 * p0


@pytest.mark.parametrize("coarse, stable", [(True, True), (False, False)])
def test_meshfree_undrained_coarse_pressure_cloud_is_stable(coarse, stable):
    """Undrained first step: p on a coarser cloud (Taylor-Hood-like) does not oscillate; p on
    the u nodes (equal order) does; the drained top is imposed in both (Nitsche penalty scaled
    with the storage term)."""
    model, opt, spp = _mixed_meshfree_column(COARSE if coarse else None, 1e-12, 0.0)
    res = simulate(model, opt, [1e-3])
    X = spp.node_coordinates()
    line = np.flatnonzero(np.isclose(X[:, 0], 1.5))
    line = line[np.argsort(-X[line, 1])]
    pl = (spp.nodal_matrix() @ res.state.P)[line] / 1e6
    assert abs(pl[0]) < 0.02  # drained top
    index = np.abs(np.diff(pl)).sum() - (pl.max() - pl.min())
    assert (index < 1.0) if stable else (index > 5.0), index


def test_tangents_are_assembled_only_to_be_factorised(monkeypatch):
    """Full Newton with line search: one tangent assembly per Newton solve, none for the
    converged iterate or a rejected trial (Evaluation.K is assembled on first access)."""
    from dolfinx_meshfree.solvers import residual

    model, _ = _column_model()
    calls = []
    tangent = residual._tangent

    def counted(*args, **kw):
        calls.append(1)
        return tangent(*args, **kw)

    monkeypatch.setattr(residual, "_tangent", counted)
    o = Options(mode="dynamic", solver="newton", quiet=True)  # the Newton path, not the linear
    r = simulate(model, o, 0.005 * np.arange(1, 6))
    assert r.newton_iterations > 0
    assert len(calls) == r.newton_iterations
