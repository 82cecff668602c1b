"""The driver's Newton: quadratic convergence, acceptance only below the physical tolerance."""

import dataclasses

import numpy as np
import pytest

from dolfinx_meshfree.errors import NewtonDivergence
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.scenes import _column
from dolfinx_meshfree.solvers.dynamic import Model, Options, simulate
from dolfinx_meshfree.solvers.newmark import generalized_alpha
from dolfinx_meshfree.spaces import make_space

H, E, NU, RHO = 4.0, 1e6, 0.3, 1800.0


def _block(load, gravity=(0.0, 0.0)):
    """A 1 x 4 m block, base fixed, sides on rollers, a surface load: finite-strain Jaumann."""
    tm = build(builders.column, height=H, width=1.0, mesh_size=0.5, cell="quadrilateral")
    space = make_space("fem-q1", tm.mesh)
    return Model(
        tm, space, Hooke(E, NU), BiotParameters(rho=RHO, gravity=gravity),
        displacements=_column.oedometric_supports(), tractions=[_column.surface_load(load)],
    )


def _relative(history, ref):
    return np.array([r for r, _ in history]) / ref


@pytest.mark.parametrize("scheme", [None, generalized_alpha(0.8)])
def test_full_newton_converges_quadratically_on_a_finite_strain_step(scheme):
    """12 % strain in one step: e_{k+1} ~ e_k^2, i.e. log e_{k+1} / log e_k ~ 2."""
    model = _block(3e5)
    o = Options(mode="dynamic", rate="jaumann", tol_residual=1e-14, tol_increment=1e-14,
                quiet=True, **({"scheme": scheme} if scheme else {}))
    res = simulate(model, o, [0.05])
    F = 3e5 * 1.0  # the load on the top (the physical scale of R_u)
    e = _relative(res.residuals[0], F)
    assert e[0] > 0.5  # the step load is the whole first residual
    e = e[(e < 0.5) & (e > 1e-13)]  # the asymptotic range, above round-off
    ratios = np.log(e[1:]) / np.log(e[:-1])
    assert len(ratios) >= 2, e
    assert np.all(ratios[1:] > 1.7), (e, ratios)
    assert res.relative[0] <= 1e-12


def test_steps_are_accepted_only_below_the_tolerance():
    model = _block(1e5)
    tol = 1e-6
    o = Options(mode="dynamic", rate="jaumann", newton="modified", tol_residual=tol,
                tol_increment=tol, quiet=True)
    res = simulate(model, o, 0.02 * np.arange(1, 11))
    m = res.newton_metrics()
    assert 0 < m["worst_relative_residual"] <= tol
    assert m["newton_iterations"] > 10 and m["halvings"] == 0
    assert np.isclose(m["newton_iterations_mean"], m["newton_iterations"] / 10)
    for hist, rel in zip(res.residuals, res.relative, strict=True):
        assert hist[-1][0] / 1e5 <= tol and rel <= tol  # reference >= the load
    # the same step with too few iterations for the tolerance is refused (halved), not accepted
    with pytest.raises(NewtonDivergence, match="0 step halvings"):
        simulate(model, Options(mode="dynamic", rate="jaumann", newton="modified",
                                tol_residual=1e-12, tol_increment=1e-12, max_iterations=3,
                                max_halvings=0, quiet=True), [0.02])


def test_reference_is_the_step_not_the_run():
    """A small step after a large one converges to its own scale, not the run's largest."""
    model = _block(1e4, gravity=(0.0, -9.81))
    o = Options(mode="dynamic", rate="jaumann", tol_residual=1e-6, tol_increment=1e-6,
                quiet=True)
    res = simulate(model, o, [0.05, 0.051])  # a 1 ms step after a 50 ms one
    # both accepted against their own reference (the weight and the load): the tiny step's
    # residual is not allowed to be 1e-6 of the first step's first residual
    assert all(rel <= 1e-6 for rel in res.relative)
    weight = RHO * 9.81 * H * 1.0
    assert res.residuals[1][-1][0] <= 1e-6 * max(weight, 1e4)


class _Deciding:
    """Hooke with the step protocol of a law with frozen decisions (implicit Hujeux).

    ``check_step`` reports one inconsistent point at the first converged iterate of each
    step, none after: the driver must re-evaluate, go on, and count the re-decision.
    """

    def __init__(self, law):
        self.law = law
        self.calls = []

    def __getattr__(self, name):
        return getattr(self.law, name)

    def begin_step(self):
        self.calls.append("begin")

    def freeze_step(self, frozen):
        self.calls.append(f"freeze {frozen}")

    def check_step(self, state):
        first = self.calls.count("begin") > sum(c == "check 1" for c in self.calls)
        self.calls.append("check 1" if first else "check 0")
        return {"points": 1 if first else 0}


def test_newton_redecides_once_per_step_and_keeps_the_result():
    plain = _block(1e5)
    law = _Deciding(Hooke(E, NU))
    model = dataclasses.replace(_block(1e5), law=law)
    o = Options(mode="dynamic", rate="jaumann", tol_residual=1e-8, tol_increment=1e-8,
                quiet=True)
    times = 0.02 * np.arange(1, 4)
    ref = simulate(plain, o, times)
    res = simulate(model, o, times)
    assert res.redecided == 3 and res.newton_metrics()["redecided_points"] == 3
    assert law.calls.count("begin") == 3 and law.calls.count("check 1") == 3
    assert law.calls[1] == "freeze False"  # decide until the residual is small
    assert np.allclose(res.state.U, ref.state.U, rtol=0, atol=1e-9 * np.abs(ref.state.U).max())


class _Counting(_Deciding):
    """_Deciding with per-update decision counts (the protocol of implicit Hujeux)."""

    def step_stats(self):
        return {"columns": ["replay", "changed_active"], "updates": [[0, 2], [1, 1], [1, 0]]}


def test_a_failed_attempt_reports_why():
    """A step refused for its iteration budget reports the reason, residuals and law counts."""
    from dolfinx_meshfree.solvers.dynamic import initial_state, setup
    from dolfinx_meshfree.solvers.newton import NoConvergence, Scales, newton_step

    law = _Counting(Hooke(E, NU))
    model = dataclasses.replace(_block(1e5), law=law)
    o = Options(mode="dynamic", rate="jaumann", newton="modified", tol_residual=1e-12,
                tol_increment=1e-12, max_iterations=2, quiet=True)
    s = setup(model, o)
    scales = Scales()
    with pytest.raises(NoConvergence) as info:
        newton_step(s, initial_state(s), 0.02, scales)
    scales.destroy()
    err = info.value
    f = err.report
    assert err.reason == "max_iterations" and f["reason"] == "max_iterations"
    assert f["iterations"] == 2 and f["t"] == pytest.approx(0.02) and f["dt"] == 0.02
    assert len(f["residuals"]) == 3 and f["residuals"][-1] > 1e-12  # above the tolerance
    assert f["law_replaying_sum"] == [2, 1] and f["law_deciding_sum"] == [0, 2]
    assert f["law_last"] == [[0, 2], [1, 1], [1, 0]]
    # the run's record: one failure per halving, counted per reason
    from dolfinx_meshfree.solvers.dynamic import failure_reasons, failure_record

    rec = failure_record(err, 1)
    assert rec["level"] == 1 and failure_reasons([rec, rec]) == {"max_iterations": 2}
