"""Closed forms checked independently: rate ODEs for simple shear, limits of Terzaghi."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.physics.biot import darcy_mobility

E = 250e3
MU = E / 2  # nu = 0
W = np.array([[0.0, 1.0], [-1.0, 0.0]])


def _shear_ode(spin_rate):
    """d sigma/d gamma = mu (e1 e2 + e2 e1) + s (W sigma - sigma W), plane components."""

    def rhs(g, y):
        s = y.reshape(2, 2)
        ds = MU * np.array([[0.0, 1.0], [1.0, 0.0]]) + spin_rate(g) * (W @ s - s @ W)
        return ds.ravel()

    gamma = np.linspace(0, 10, 101)
    sol = solve_ivp(rhs, (0, 10), np.zeros(4), t_eval=gamma, rtol=1e-11, atol=1e-6)
    return gamma, sol.y.T.reshape(-1, 2, 2)


def test_jaumann_simple_shear_solves_its_rate_equation():
    gamma, s = _shear_ode(lambda g: 0.5)  # vorticity W = gamma_dot / 2
    assert np.allclose(cf.simple_shear_stress_jaumann(gamma, E, 0.0)[:, :2, :2], s, atol=1e-4)


def test_green_naghdi_simple_shear_solves_its_rate_equation():
    # Omega = R_dot R^T, polar angle tan(beta) = gamma/2: d beta/d gamma = 2/(4 + gamma^2)
    gamma, s = _shear_ode(lambda g: 2.0 / (4.0 + g**2))
    assert np.allclose(cf.simple_shear_stress_green_naghdi(gamma, E, 0.0)[:, :2, :2], s, atol=1e-4)


def test_green_naghdi_spin_is_the_polar_rotation_rate():
    from dolfinx_meshfree.physics.kinematics import polar_decomposition

    g, h = 1.7, 1e-6
    R = [polar_decomposition(cf.simple_shear_F([x]))[0][0, :2, :2] for x in (g - h, g, g + h)]
    Omega = (R[2] - R[0]) / (2 * h) @ R[1].T
    assert np.allclose(Omega, 2.0 / (4.0 + g**2) * W, atol=1e-8)


def test_kinematics_paths():
    t = np.array([0.0, 0.5, 1.0])
    assert np.allclose(np.linalg.det(cf.isochoric_F(t)), 1.0)
    assert np.allclose(cf.rotation_F(t)[-1], np.eye(3))
    assert np.allclose(cf.biaxial_F(t)[1], np.diag([1.5, 1.5, 1.0]))
    assert np.allclose(cf.biaxial_stress(t, E, 0.0)[-1, 0, 0], E * np.log(2.0))


# --- Terzaghi -------------------------------------------------------------------------------

H, CV, P0 = 30.0, 3.38e-3, 1e6


def test_terzaghi_early_time_is_the_initial_pressure():
    z = np.linspace(0.1 * H, H, 10)
    t = 1e-6 * H**2 / CV  # T_v = 1e-6
    assert np.allclose(cf.terzaghi_pressure(z, t, H, CV, P0), P0, rtol=1e-8)
    assert cf.terzaghi_pressure(0.0, t, H, CV, P0) == 0.0  # drained surface


def test_terzaghi_late_time_is_drained():
    z = np.linspace(0, H, 7)
    assert np.abs(cf.terzaghi_pressure(z, 10 * H**2 / CV, H, CV, P0)).max() < 1e-9 * P0


def test_terzaghi_known_values():
    # T_v = 1: one mode left, p(H)/p0 = (4/pi) exp(-pi^2/4)
    t1 = H**2 / CV
    assert np.isclose(
        cf.terzaghi_pressure(H, t1, H, CV, P0) / P0, 4 / np.pi * np.exp(-(np.pi**2) / 4)
    )
    # classical degree of consolidation: U = 50 % at T_v = 0.197, 90 % at T_v = 0.848
    U = cf.terzaghi_average_degree(np.array([0.197, 0.848]) * H**2 / CV, H, CV)
    assert np.allclose(U, [0.5, 0.9], atol=1e-3)


def test_terzaghi_average_is_the_depth_mean_of_the_pressure():
    t = 0.1 * H**2 / CV
    z = np.linspace(0, H, 2001)
    p = cf.terzaghi_pressure(z, t, H, CV, P0)
    mean = np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(z)) / H
    assert np.isclose(1 - mean / P0, cf.terzaghi_average_degree(t, H, CV), rtol=1e-6)


def test_consolidation_parameters_of_the_thesis_column():
    """Digest ch4 §2.2, first row: K = 1e-6 m/s as conductivity, beta_w = 4.5e-10 1/Pa."""
    M = 30e6 * 0.8 / (1.2 * 0.6)  # oedometric modulus, E = 30 MPa, nu = 0.2
    K = darcy_mobility(hydraulic_conductivity=1e-6)
    cv = cf.consolidation_coefficient(K, M, 0.3, 4.5e-10)
    assert np.isclose(cv, 3.38e-3, rtol=5e-3)
    assert np.isclose(cf.terzaghi_initial_pressure(1.0, M, 0.3, 4.5e-10), 0.996, rtol=1e-3)


@pytest.mark.parametrize("nu", [0.0, 0.25])
def test_isochoric_prefactor(nu):
    s = cf.isochoric_stress(np.array([1.0]), E, nu)[0]
    assert np.isclose(s[0, 0], E / (1 + nu) * np.log(2.0)) and np.isclose(s[1, 1], -s[0, 0])
