"""Newmark GN22 / GN11: exactness, energy, dispersion, first-order decay."""

import numpy as np
import pytest

from dolfinx_meshfree.solvers.newmark import (
    Newmark,
    gn11_correct,
    gn11_predict,
    gn22_correct,
    gn22_predict,
    initial_acceleration,
    tangent_coefficients,
)


def _sdof(m, c, k, force, u0, v0, dts, scheme):
    """Integrate m a + c v + k u = force(t) with the predictor-corrector; returns t, u, v."""
    a = initial_acceleration(np.array([[m]]), np.array([force(0.0) - k * u0 - c * v0]))[0]
    t, u, v = 0.0, u0, v0
    out = [(t, u, v)]
    for dt in dts:
        t += dt
        ut, vt = gn22_predict(u, v, a, dt)
        co = tangent_coefficients(dt, scheme)
        # linear residual in u: m (a_n + ca (u - ut)) + c (vt + cv (u - ut)) + k u - f = 0
        u_new = (force(t) - m * (a - co.mass * ut) - c * (vt - co.damping * ut)) / (
            m * co.mass + c * co.damping + k
        )
        v, a = gn22_correct(u_new, ut, vt, a, dt, scheme)
        u = u_new
        out.append((t, u, v))
    return np.array(out).T


@pytest.mark.parametrize("beta,gamma", [(0.25, 0.5), (1 / 6, 0.5), (0.3025, 0.6), (0.5, 1.0)])
def test_exact_for_quadratic_motion_with_variable_steps(beta, gamma):
    rng = np.random.default_rng(0)
    dts = rng.uniform(0.01, 0.2, 40)
    m, f, u0, v0 = 2.0, 3.0, 0.1, -0.4
    t, u, v = _sdof(m, 0.0, 0.0, lambda t: f, u0, v0, dts, Newmark(beta, gamma))
    assert np.allclose(u, u0 + v0 * t + 0.5 * f / m * t**2, rtol=1e-12, atol=1e-12)
    assert np.allclose(v, v0 + f / m * t, rtol=1e-12, atol=1e-12)


def test_trapezoidal_rule_conserves_energy_with_variable_steps():
    rng = np.random.default_rng(1)
    m, k = 1.5, 40.0
    t, u, v = _sdof(
        m, 0.0, k, lambda t: 0.0, 0.3, 1.0, rng.uniform(0.01, 0.5, 500), Newmark(0.25, 0.5)
    )
    energy = 0.5 * m * v**2 + 0.5 * k * u**2
    assert np.abs(energy / energy[0] - 1).max() < 1e-12


def _numerical_period(t, u):
    i = np.flatnonzero((u[:-1] > 0) & (u[1:] <= 0))  # downward zero crossings
    tz = t[i] + u[i] / (u[i] - u[i + 1]) * (t[i + 1] - t[i])
    return (tz[-1] - tz[0]) / (len(tz) - 1)


@pytest.mark.parametrize("beta", [0.25, 1 / 6, 1 / 12])
def test_period_error_matches_newmark_dispersion(beta):
    """gamma = 1/2: cos(Omega_bar) = 1 - Omega^2 / (2 (1 + beta Omega^2)), Omega = omega dt."""
    omega, dt = 2 * np.pi, 0.05
    t, u, _ = _sdof(
        1.0, 0.0, omega**2, lambda t: 0.0, 1.0, 0.0, np.full(2000, dt), Newmark(beta, 0.5)
    )
    W = omega * dt
    T_bar = 2 * np.pi * dt / np.arccos(1 - W**2 / (2 * (1 + beta * W**2)))
    T_num = _numerical_period(t, u)
    assert abs(T_num / T_bar - 1) < 2e-5
    # and the period error has the known leading term (beta - 1/12) Omega^2 / 2
    assert np.isclose(T_bar - 1.0, (beta - 1 / 12) * W**2 / 2, rtol=0.05, atol=5e-5)


@pytest.mark.parametrize("theta", [0.5, 0.75, 1.0])
def test_gn11_amplification_for_decay(theta):
    lam, dt, n = 3.0, 0.1, 30
    scheme = Newmark(theta=theta)
    p, pdot = 1.0, -lam * 1.0
    for _ in range(n):
        pt = gn11_predict(p, pdot, dt)
        # residual pdot + lam p = 0 with pdot = pdot_n + (p - pt)/(theta dt): linear in p
        c = tangent_coefficients(dt, scheme).storage
        p_new = (c * pt - pdot) / (c + lam)
        pdot = gn11_correct(p_new, pt, pdot, dt, scheme)
        p = p_new
    g = (1 - (1 - theta) * lam * dt) / (1 + theta * lam * dt)
    assert np.isclose(p, g**n, rtol=1e-12)


def test_stability_flags_and_bad_input():
    assert Newmark(0.25, 0.5, 0.5).unconditionally_stable
    assert not Newmark(1 / 6, 0.5).unconditionally_stable
    with pytest.raises(ValueError, match="Newmark: need"):
        Newmark(beta=0.0)
    with pytest.raises(ValueError, match="positive"):
        tangent_coefficients(0.0, Newmark())


def test_initial_acceleration_sparse_and_damped():
    import scipy.sparse as sp

    M = sp.diags([2.0, 4.0]).tocsr()
    C = np.array([[1.0, 0.0], [0.0, 2.0]])
    a0 = initial_acceleration(M, np.array([4.0, 8.0]), damping=C, velocity=np.array([1.0, 1.0]))
    assert np.allclose(a0, [1.5, 1.5])
