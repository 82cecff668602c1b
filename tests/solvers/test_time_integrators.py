"""Generalised-alpha / HHT (solvers.newmark): spectral radius, second order, Newmark limit."""

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.solvers.newmark import (
    Newmark,
    amplification_matrix,
    generalized_alpha,
    hht,
    make_scheme,
    sdof_step,
)

SCHEMES = [("generalized-alpha", r) for r in (1.0, 0.9, 0.8, 0.5, 0.0)] + [
    ("hht", r) for r in (1.0, 0.9, 0.8, 0.5)
]


@pytest.mark.parametrize("name, rho", SCHEMES)
def test_spectral_radius_at_infinite_frequency_is_rho_inf(name, rho):
    A = amplification_matrix(1e9, make_scheme(name, rho))
    assert np.isclose(np.abs(np.linalg.eigvals(A)).max(), rho, atol=1e-5)  # rho = 0: triple root
    # unconditionally stable: no eigenvalue above 1 at any frequency
    for W in np.logspace(-2, 4, 25):
        assert np.abs(np.linalg.eigvals(amplification_matrix(W, make_scheme(name, rho)))).max() \
            <= 1 + 1e-12


def _first_order_amplification(z, scheme):
    """(p, dt pdot) map of the first-order rates for pdot + lam p = 0, z = lam dt (dt = 1)."""
    wf, _, wr = scheme.weights
    th = scheme.theta
    # wr pd1 + (1 - wr) pd0 + z (wf p1 + (1 - wf) p0) = 0;  p1 - th pd1 = p0 + (1 - th) pd0
    lhs = np.array([[z * wf, wr], [1.0, -th]])
    rhs = np.array([[-z * (1 - wf), -(1 - wr)], [1.0, 1 - th]])
    return np.linalg.solve(lhs, rhs)


@pytest.mark.parametrize("name, rho", SCHEMES)
def test_pressure_scheme_has_the_same_rho_inf_and_field_point(name, rho):
    s = make_scheme(name, rho)
    G = _first_order_amplification(1e9, s)
    assert np.isclose(np.abs(np.linalg.eigvals(G)).max(), rho, atol=1e-4)  # rho = 0: double
    # second order for the first-order rates: gamma^J = 1/2 + a_m^J - a_f^J
    wf, _, wr = s.weights
    assert np.isclose(s.theta, 0.5 + wr - wf)


def _sdof_error(scheme, n, zeta=0.05, omega=2 * np.pi, t_end=2.0):
    """Max |u - exact| of a damped, harmonically forced oscillator over [0, t_end]."""
    wd = omega * np.sqrt(1 - zeta**2)
    Om = 1.3 * omega

    def force(t):
        return np.sin(Om * t)

    # particular + homogeneous with u(0) = 1, v(0) = 0
    den = (omega**2 - Om**2) ** 2 + (2 * zeta * omega * Om) ** 2
    A_p = (omega**2 - Om**2) / den
    B_p = -2 * zeta * omega * Om / den

    def up(t):
        return A_p * np.sin(Om * t) + B_p * np.cos(Om * t)

    def vp(t):
        return Om * (A_p * np.cos(Om * t) - B_p * np.sin(Om * t))

    c1 = 1.0 - up(0.0)
    c2 = (0.0 - vp(0.0) + zeta * omega * c1) / wd

    def exact(t):
        return np.exp(-zeta * omega * t) * (c1 * np.cos(wd * t) + c2 * np.sin(wd * t)) + up(t)

    dt = t_end / n
    u, v = 1.0, 0.0
    a = force(0.0) - 2 * zeta * omega * v - omega**2 * u  # equilibrium at t = 0
    err = 0.0
    for k in range(n):
        u, v, a = sdof_step(u, v, a, dt, omega, zeta, scheme, force(k * dt), force((k + 1) * dt))
        err = max(err, abs(u - exact((k + 1) * dt)))
    return err


@pytest.mark.parametrize("name, rho", SCHEMES)
def test_sdof_error_is_second_order(name, rho):
    ns = np.array([100, 200, 400, 800])
    errs = [_sdof_error(make_scheme(name, rho), n) for n in ns]
    rate = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert 1.9 < rate < 2.1, (rate, errs)


def test_rho_inf_one_reproduces_newmark_average_acceleration():
    """Balance at n + 1/2 from an equilibrium start == the thesis's gamma = 1/2, beta = 1/4."""
    ga, nm = generalized_alpha(1.0), Newmark(0.25, 0.5)
    assert (ga.beta, ga.gamma) == (0.25, 0.5)
    rng = np.random.default_rng(2)
    omega, zeta = 3.0, 0.1
    t = 0.0
    f = np.sin
    s1 = s2 = (0.4, -0.3, f(0.0) - 2 * zeta * omega * -0.3 - omega**2 * 0.4)
    for dt in rng.uniform(0.01, 0.3, 200):  # variable steps
        s1 = sdof_step(*s1, dt, omega, zeta, ga, f(t), f(t + dt))
        s2 = sdof_step(*s2, dt, omega, zeta, nm, f(t), f(t + dt))
        t += dt
    # round-off only (the parasitic root -1 of rho_inf = 1 carries it along, unamplified)
    assert np.allclose(s1, s2, rtol=1e-9, atol=1e-12)
    assert hht(1.0).weights == (1.0, 1.0, 1.0)


def _period_and_damping(scheme, W):
    lam = np.linalg.eigvals(amplification_matrix(W, scheme))
    lam = lam[np.argmax(np.abs(np.imag(lam)))]  # a principal (complex) root
    Wh = abs(np.angle(lam))
    return W / Wh - 1.0, -np.log(abs(lam)) / Wh  # period elongation, damping ratio


@pytest.mark.parametrize("rho", [1.0, 0.9, 0.8, 0.5])
def test_low_frequency_dissipation_is_small_and_grows_as_rho_falls(rho):
    pe, xi = _period_and_damping(generalized_alpha(rho), 0.1 * 2 * np.pi)  # T / dt = 10
    assert abs(pe) < 0.05
    assert xi < 0.02 * (1 - rho) + 1e-12
    if rho < 1:
        assert xi > _period_and_damping(generalized_alpha(min(1.0, rho + 0.1)), 0.2 * np.pi)[1]


def test_scheme_keys_are_validated():
    with pytest.raises(InputError, match="0 <= rho_inf <= 1"):
        make_scheme("generalized-alpha", 1.2)
    with pytest.raises(InputError, match="0.5 <= rho_inf <= 1"):
        make_scheme("hht", 0.3)
    with pytest.raises(InputError, match="choose one of newmark, generalized-alpha, hht"):
        make_scheme("bathe", 0.5)
    assert make_scheme("newmark", 7.0, 0.3025, 0.6).gamma == 0.6  # rho_inf ignored
