"""Column scenes (thesis §4.3.1) on the dynamic driver: Terzaghi, the P wave, Newton, inf-sup."""

from dataclasses import replace

import numpy as np
import pytest

from dolfinx_meshfree.scenes import column_consolidation as cons
from dolfinx_meshfree.scenes import column_dynamic as dyn
from dolfinx_meshfree.scenes import run_scene, split_overrides


def _solve(module, method, **sets):
    params, settings = split_overrides(module, {k: str(v) for k, v in sets.items()})
    if method in ("rpim", "mlsrbf", "csrbf"):
        settings = replace(settings, kernel="wendland-c2")
    return module.solve(params, method, settings)


@pytest.mark.parametrize(
    "method, sets",
    [
        ("fem-q1", {}),
        ("fem-q2", {"p_method": "fem-q1"}),  # Taylor-Hood
        ("rpim", {"mesh_size": 1.0}),
        ("efgm", {"mesh_size": 1.0}),
        ("rkpm", {"mesh_size": 1.0}),
    ],
)
def test_consolidation_small_strain_matches_terzaghi(method, sets):
    result = run_scene("column-consolidation", method, {k: str(v) for k, v in sets.items()}, None)
    m = result["metrics"]
    assert m["terzaghi_error"] < 0.01, m
    assert m["steps"] > 100 and m["newton_iterations"] >= m["steps"]


def test_finite_strain_dissipates_faster(tmp_path):
    """Thesis Fig. 4.17: under P = 1 MPa (3 % strain) the pore pressure falls faster."""
    hist = cons.small_vs_finite(tmp_path, "fem-q1", t_end=8.0)
    small, finite = hist["small"], hist["finite"]
    assert (tmp_path / "consolidation_small_vs_finite_fem-q1.png").exists()
    t = small["t"]
    mid = (t > 0.3 * small["t50"]) & (t < 1.5 * small["t50"])
    for k in range(3):  # 0.1H, 0.5H, H
        assert (finite["p"][mid, k] < small["p"][mid, k]).all()
    assert (finite["p"][mid, 2] > 0.9 * small["p"][mid, 2]).all()  # by a few per cent


def test_full_newton_quadratic_modified_newton_same_state():
    sets = {"strain": "finite", "t_end": 0.3, "dt_first": 0.1}
    _, full = _solve(cons, "fem-q1", newton="full", **sets)
    _, mod = _solve(cons, "fem-q1", newton="modified", **sets)
    r = np.array([max(a, 1e-300) for a, _ in full["residuals"][0]])  # ||R_u|| per iteration
    assert len(r) <= 6
    # quadratic: r_{i+1} <= C r_i^2 with C fitted on the first pair, and many digits per step
    C = r[2] / r[1] ** 2
    assert r[3] <= 10 * C * r[2] ** 2
    assert r[3] < 1e-12 * r[0]
    r_mod = np.array([a for a, _ in mod["residuals"][0]])
    assert len(r_mod) > len(r)  # modified Newton: linear rate
    assert sum(mod["iterations"]) > sum(full["iterations"])
    for key in ("P", "U"):
        a, b = getattr(full["state"], key), getattr(mod["state"], key)
        assert np.abs(a - b).max() <= 1e-7 * np.abs(a).max(), key


def _oscillation_index(history):
    """Total variation of p/p0 down the centre line minus that of a monotone profile."""
    p = history["line_p"] / history["p0"]
    return float(np.abs(np.diff(p)).sum() - (p.max() - p.min()))


UNDRAINED = {"mobility": 1e-12, "beta_w": 0.0, "t_end": 1e-3, "mesh_size": 1.0}


@pytest.mark.parametrize(
    "cell, method, p_method, stab, stable",
    [
        ("quadrilateral", "fem-q1", "", "none", False),
        ("quadrilateral", "fem-q1", "", "projection", True),
        ("quadrilateral", "fem-q2", "fem-q1", "auto", True),
        ("triangle", "fem-p1", "", "none", False),
        ("triangle", "fem-p1", "", "projection", True),
        ("triangle", "fem-p2", "fem-p1", "auto", True),
        ("quadrilateral", "rpim", "", "none", False),
        ("quadrilateral", "rpim", "", "projection", True),
    ],
)
def test_undrained_limit_equal_order_oscillates_stabilised_does_not(
    cell, method, p_method, stab, stable
):
    _, h = _solve(cons, method, cell=cell, p_method=p_method, stabilization=stab, **UNDRAINED)
    index = _oscillation_index(h)
    if stable:
        assert index < 1.0, index
    else:
        assert index > 5.0, index


@pytest.mark.parametrize("method", ["fem-q1", "rpim", "efgm", "rkpm"])
def test_dynamic_column_period_and_arrival(method):
    m = run_scene("column-dynamic", method, {}, None)["metrics"]
    assert m["period_error"] < 0.02, m
    assert m["arrival_error"] < 0.02, m
    assert m["steps"] == 250


@pytest.mark.validate
def test_dynamic_column_small_vs_finite(tmp_path):
    """Thesis Figs. 4.13-4.14: no difference at 0.2 kPa, the responses separate at 10 kPa."""
    hist = {load: dyn.small_vs_finite(tmp_path, "rpim", load) for load in (0.2, 10.0)}
    assert (tmp_path / "column_dynamic_small_vs_finite_rpim_10kPa.png").exists()

    def gap(load):
        a, b = hist[load]["small"]["u_top"], hist[load]["finite"]["u_top"]
        return np.abs(a - b).max() / np.abs(a).max()
    assert gap(0.2) < 5e-3
    assert gap(10.0) > 2 * gap(0.2)


@pytest.mark.validate
def test_dynamic_column_support_sweep(tmp_path):
    rows = dyn.support_sweep(tmp_path)
    assert (tmp_path / "column_dynamic_support_sweep.png").exists()
    for key, m in rows.items():
        if key.endswith("@1.2"):
            assert m["period_error"] < 0.02 and m["arrival_error"] < 0.02, (key, m)


@pytest.mark.parametrize("integrator, rho", [("generalized-alpha", 0.8), ("hht", 0.8)])
def test_dynamic_column_alpha_schemes_keep_period_and_arrival(integrator, rho):
    m = run_scene("column-dynamic", "fem-q1",
                  {"integrator": integrator, "rho_inf": str(rho)}, None)["metrics"]
    assert m["period_error"] < 0.02, m
    assert m["arrival_error"] < 0.02, m
    assert m["halvings"] == 0 and m["worst_relative_residual"] <= 1e-8


def test_dynamic_column_rho_inf_one_is_newmark_average_acceleration():
    """Balance at n + 1/2 from the equilibrium start: the thesis's trajectory, to round-off
    (rkpm: the Nitsche terms are averaged too)."""
    _, nm = _solve(dyn, "rkpm")
    _, ga = _solve(dyn, "rkpm", integrator="generalized-alpha", rho_inf=1.0)
    assert np.abs(ga["u_top"] - nm["u_top"]).max() <= 1e-10 * np.abs(nm["u_top"]).max()


@pytest.mark.parametrize("scene", ["column-dynamic", "column-consolidation", "footing"])
def test_rho_inf_is_validated(scene):
    from dolfinx_meshfree.errors import InputError

    with pytest.raises(InputError, match=r"0.5 <= rho_inf <= 1"):
        run_scene(scene, "fem-q1", {"integrator": "hht", "rho_inf": "0.3"}, None)


def test_consolidation_default_is_second_order_accurate_and_does_not_ring():
    """Default generalised-alpha rho_inf = 0 vs the thesis's backward Euler and Crank-Nicolson.

    Same mesh and steps (h = 1): more accurate than backward Euler and than the same-work
    OpenSees Newmark (gamma 0.6, beta 0.3025: 0.00214); on a uniform grid (dt = 0.1 s from the
    first step) Crank-Nicolson rings after the step load, the default does not.
    """
    m = run_scene("column-consolidation", "fem-q1", {"mesh_size": "1.0"}, None)["metrics"]
    be = run_scene("column-consolidation", "fem-q1",
                   {"mesh_size": "1.0", "integrator": "newmark", "theta": "1"}, None)["metrics"]
    assert m["terzaghi_error"] < 0.00214 and m["terzaghi_error"] < 0.3 * be["terzaghi_error"]
    assert m["steps"] == be["steps"]
    uniform = {"mesh_size": "1.0", "dt_first": "0.1", "t_end": "4.0"}
    ga = run_scene("column-consolidation", "fem-q1", uniform, None)["metrics"]
    cn = run_scene("column-consolidation", "fem-q1",
                   {**uniform, "integrator": "newmark", "theta": "0.5"}, None)["metrics"]
    assert cn["oscillation"] > 0.05 and ga["oscillation"] < 1e-6, (cn, ga)


@pytest.mark.validate
def test_consolidation_default_is_second_order_in_time():
    """Every step split in 1, 2, 4 (same mesh: the space error cancels): order ~2."""
    from dolfinx_meshfree.bench.time_integration import time_order_rows

    rows = {(r["integrator"], r.get("rho_inf", r.get("theta"))): r for r in time_order_rows()}
    assert rows[("generalized-alpha", 0.5)]["order"] > 1.8
    assert rows[("newmark", 1.0)]["order"] < 1.2  # the thesis's backward Euler
