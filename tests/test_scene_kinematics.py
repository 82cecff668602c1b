"""Finite-strain kinematics scenes (thesis §4.2) through the scene registry and the driver."""

import pytest

from dolfinx_meshfree.scenes import run_scene


def _metrics(scene, method, **sets):
    return run_scene(scene, method, {k: str(v) for k, v in sets.items()}, None)["metrics"]


@pytest.mark.parametrize("method", ["fem-q2", "fem-q1", "rkpm", "rpim", "efgm"])
def test_rotation_full_turn_is_stress_free_and_rigid(method):
    m = _metrics("rotation", method)
    assert m["steps"] == 50
    assert m["stress_error"] <= 1e-10
    assert m["displacement_error"] <= 1e-8


def test_rotation_small_strain_is_not_objective():
    assert _metrics("rotation", "fem-q2", rate="small")["stress_error"] > 1e-2


@pytest.mark.parametrize("scene", ["biaxial", "isochoric"])
@pytest.mark.parametrize("method", ["fem-q2", "rkpm"])
def test_first_order_error_halves_with_dt(scene, method):
    e1 = _metrics(scene, method, dt=0.02)
    e2 = _metrics(scene, method, dt=0.01)
    assert e1["displacement_error"] <= 1e-8  # the motion is imposed exactly
    ratio = e1["stress_error"] / e2["stress_error"]
    assert 1.8 < ratio < 2.2, ratio
    assert e1["stress_error"] < 0.02  # 1 % of E at 2 %/step (Jaumann, first order)


def test_simple_shear_jaumann_oscillates_green_naghdi_does_not():
    jau = _metrics("simple-shear", "fem-q1", rate="jaumann")
    gn = _metrics("simple-shear", "fem-q1", rate="green-naghdi")
    # gamma = 10 > pi: Jaumann's mu sin(gamma) has changed sign; Dienes's solution has not
    assert jau["final_stress"] < 0 < gn["final_stress"]
    assert gn["stress_error"] < 1e-4
    assert jau["stress_error"] > 10 * gn["stress_error"]
