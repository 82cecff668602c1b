"""§4.2 kinematics tests at a material point: objectivity, closed forms, convergence rates."""

import numpy as np
import pytest

from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.physics.material_point import drive

E, NU, DT = 250e3, 0.0, 0.02  # thesis §4.2
FINITE = ["jaumann", "hughes-winget", "green-naghdi", "ul-plain", "tl-incremental"]
SIGMA0 = E * 1e-2 * np.array([[1.0, 0.3, 0.0], [0.3, -0.5, 0.0], [0.0, 0.0, 0.2]])


def _t(dt):
    return np.linspace(0.0, 1.0, round(1 / dt) + 1)


def _fitted_rate(errors, dts):
    return np.polyfit(np.log(dts), np.log(errors), 1)[0]


@pytest.mark.parametrize("rate", FINITE)
def test_full_rotation_stress_free_stays_zero(rate):
    t = _t(DT)  # 50 steps of 7.2 degrees
    h = drive(cf.rotation_F(t), Hooke(E, NU), rate)
    assert np.abs(h.sigma).max() <= 1e-10 * E


def test_small_strain_mode_is_not_objective():
    h = drive(cf.rotation_F(_t(DT)), Hooke(E, NU), "small")
    assert np.abs(h.sigma).max() > 0.1 * E  # linearised kinematics: rotation = strain


@pytest.mark.parametrize("rate", ["hughes-winget", "green-naghdi", "ul-plain", "tl-incremental"])
def test_prestress_rotates_exactly_with_incrementally_objective_rates(rate):
    t = _t(DT)
    h = drive(cf.rotation_F(t), Hooke(E, NU), rate, sigma0=SIGMA0)
    assert np.abs(h.sigma[:, 0] - cf.rotation_stress(t, SIGMA0)).max() <= 1e-10 * E


def test_prestress_rotates_to_first_order_with_jaumann():
    """The explicit first-order rotation of (3.54) is not norm preserving: at the thesis's
    7.2 degrees per step a pre-stress grows ~4x over a turn; it converges at first order."""
    t = _t(DT)
    h = drive(cf.rotation_F(t), Hooke(E, NU), "jaumann", sigma0=SIGMA0)
    assert np.linalg.norm(h.sigma[-1, 0]) > 4 * np.linalg.norm(SIGMA0)
    dts = np.array([1 / 400, 1 / 800, 1 / 1600])
    errs = []
    for dt in dts:
        t = _t(dt)
        h = drive(cf.rotation_F(t), Hooke(E, NU), "jaumann", sigma0=SIGMA0)
        errs.append(np.abs(h.sigma[:, 0] - cf.rotation_stress(t, SIGMA0)).max())
    errs = np.array(errs) / np.abs(SIGMA0).max()
    assert errs[0] < 0.2
    assert abs(_fitted_rate(errs, dts) - 1.0) < 0.1


@pytest.mark.parametrize(
    "rate,order", [("jaumann", 1), ("hughes-winget", 2), ("green-naghdi", 2), ("ul-plain", 1)]
)
@pytest.mark.parametrize("test", ["biaxial", "isochoric"])
def test_stress_matches_closed_form_with_expected_order(test, rate, order):
    F_of, exact_of = {
        "biaxial": (cf.biaxial_F, cf.biaxial_stress),
        "isochoric": (cf.isochoric_F, cf.isochoric_stress),
    }[test]
    if rate == "ul-plain" and test == "isochoric":
        exact_of = cf.isochoric_stress_truesdell  # no objective rate: Truesdell in the limit
    dts = np.array([DT, DT / 2, DT / 4])
    errs = []
    for dt in dts:
        t = _t(dt)
        h = drive(F_of(t), Hooke(E, NU), rate)
        errs.append(np.abs(h.sigma[:, 0] - exact_of(t, E, NU)).max() / E)
    errs = np.array(errs) / (np.abs(exact_of(t, E, NU)).max() / E)
    assert errs[0] < 0.05  # relative to the largest exact stress, at the thesis's dt
    assert abs(_fitted_rate(errs, dts) - order) < 0.1, errs
    if order == 1:
        assert np.allclose(errs[:-1] / errs[1:], 2.0, rtol=0.05)  # halves when dt halves


@pytest.mark.parametrize("nu", [0.0, 0.3])
def test_biaxial_closed_form_holds_for_any_nu(nu):
    t = _t(DT / 8)
    h = drive(cf.biaxial_F(t), Hooke(E, nu), "hughes-winget")
    exact = cf.biaxial_stress(t, E, nu)
    assert np.abs(h.sigma[:, 0] - exact).max() < 1e-5 * np.abs(exact).max()


@pytest.mark.parametrize("F_of", [cf.biaxial_F, cf.isochoric_F, cf.simple_shear_F])
def test_tl_incremental_is_st_venant_kirchhoff(F_of):
    s = np.linspace(0.0, 1.0, 51)
    h = drive(F_of(s), Hooke(E, 0.3), "tl-incremental")
    exact = cf.st_venant_kirchhoff_stress(F_of(s), E, 0.3)
    assert np.abs(h.sigma[:, 0] - exact).max() < 1e-10 * E


def test_simple_shear_jaumann_oscillates_green_naghdi_does_not():
    gamma = np.linspace(0.0, 10.0, 401)
    F = cf.simple_shear_F(gamma)
    jau = drive(F, Hooke(E, NU), "jaumann").sigma[:, 0]
    gn = drive(F, Hooke(E, NU), "green-naghdi").sigma[:, 0]
    mu = E / 2
    # Jaumann: sigma_xy = mu sin(gamma), negative for pi < gamma < 2 pi
    late = (gamma > 1.2 * np.pi) & (gamma < 1.8 * np.pi)
    assert (jau[late, 0, 1] < 0).all()
    assert np.count_nonzero(np.diff(np.sign(jau[1:, 0, 1]))) >= 2  # sign changes: oscillation
    # ... and the first-order update converges to it (error halves with the step)
    g2 = np.linspace(0.0, 10.0, 801)
    jau2 = drive(cf.simple_shear_F(g2), Hooke(E, NU), "jaumann").sigma[:, 0]
    e1 = np.abs(jau - cf.simple_shear_stress_jaumann(gamma, E, NU)).max() / mu
    e2 = np.abs(jau2 - cf.simple_shear_stress_jaumann(g2, E, NU)).max() / mu
    assert e1 < 0.3 and abs(e1 / e2 - 2.0) < 0.1
    # Green-Naghdi: Dienes's monotone solution, sigma_xy > 0 throughout
    assert np.abs(gn - cf.simple_shear_stress_green_naghdi(gamma, E, NU)).max() < 1e-4 * mu
    assert (gn[1:, 0, 1] > 0).all() and (np.diff(gn[:, 0, 1]) > 0).all()


def test_batched_points_equal_single_points():
    t = _t(DT)
    paths = np.stack([cf.biaxial_F(t), cf.isochoric_F(t), cf.rotation_F(t)], axis=1)
    h = drive(paths, Hooke(E, 0.2), "green-naghdi", sigma0=SIGMA0)
    for q in range(3):
        hq = drive(paths[:, q], Hooke(E, 0.2), "green-naghdi", sigma0=SIGMA0)
        assert np.allclose(h.sigma[:, q], hq.sigma[:, 0], rtol=1e-13, atol=1e-9)
