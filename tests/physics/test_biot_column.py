"""Columns from the pointwise u-p forms: 1D FE vs Terzaghi, and the drained dynamic column.

A plane-strain column (u = (0, u_y(y)), base at y = 0 fixed and impermeable, top y = H drained
and loaded by a total traction -P) assembled in a few lines from :func:`momentum_forms` and
:func:`mass_forms`, with GN11 (theta = 1) for p and for the velocity of u. It checks the
signs, the coupling and the tangents of the integrands end to end.
"""

import numpy as np
import pytest

from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.physics.biot import BiotParameters, mass_forms, momentum_forms
from dolfinx_meshfree.physics.stress_update import update_stress
from dolfinx_meshfree.solvers.newmark import (
    Newmark,
    gn11_correct,
    gn11_predict,
    gn22_correct,
    gn22_predict,
    tangent_coefficients,
)

H, E, NU, N0, BETA_W, K_HAT = 30.0, 30e6, 0.2, 0.3, 4.5e-10, 1e-6  # K^ read as k/mu


def _operators(n_el, height=H):
    """P2 (u) and P1 (p) values/derivatives at 3 Gauss points per element, with dof maps."""
    xg, wg = np.polynomial.legendre.leggauss(3)
    s = 0.5 * (xg + 1)  # reference coordinate in [0, 1]
    h = height / n_el
    y = (np.arange(n_el)[:, None] + s[None, :]) * h  # (n_el, 3)
    w = np.broadcast_to(0.5 * wg * h, y.shape).ravel()
    n2 = np.stack([(1 - s) * (1 - 2 * s), 4 * s * (1 - s), s * (2 * s - 1)], axis=1)
    d2 = np.stack([4 * s - 3, 4 - 8 * s, 4 * s - 1], axis=1) / h
    n1 = np.stack([1 - s, s], axis=1)
    d1 = np.stack([-np.ones_like(s), np.ones_like(s)], axis=1) / h
    dof_u = 2 * np.arange(n_el)[:, None] + np.arange(3)
    dof_p = np.arange(n_el)[:, None] + np.arange(2)
    return y.ravel(), w, (n2, d2, dof_u), (n1, d1, dof_p)


def _scatter(n, dof, vals):
    """Sum element-point contributions vals (n_el, nqe, nloc) into a vector of length n."""
    out = np.zeros(n)
    np.add.at(out, np.repeat(dof[:, None, :], vals.shape[1], axis=1).ravel(), vals.ravel())
    return out


def _solve_column(n_el, dt, t_end, P, beta_w, rate="small"):
    finite = rate != "small"
    y, w, (n2, d2, du_), (n1, d1, dp_) = _operators(n_el)
    nu_, np_ = 2 * n_el + 1, n_el + 1
    nq = y.size
    nqe = n2.shape[0]
    law = Hooke(E, NU)
    params = BiotParameters(rho=0.0, gravity=(0.0, 0.0), n0=N0, beta_w=beta_w, mobility=K_HAT)
    scheme = Newmark(theta=1.0)

    def at_points(U, Pv):
        ue, pe = U[du_], Pv[dp_]  # (n_el, 3), (n_el, 2)
        return (
            np.einsum("qa,ea->eq", d2, ue).ravel(),
            np.einsum("qa,ea->eq", n1, pe).ravel(),
            np.einsum("qa,ea->eq", d1, pe).ravel(),
        )

    def grad2(e_yy):
        g = np.zeros((nq, 2, 2))
        g[:, 1, 1] = e_yy
        return g

    U, Pv, Ud, Pd = np.zeros(nu_), np.zeros(np_), np.zeros(nu_), np.zeros(np_)
    sigma_n = np.zeros((nq, 3, 3))
    free_u = np.arange(1, nu_)  # u(0) = 0
    free_p = np.arange(np_ - 1)  # p(H) = 0
    times, hist, newton = [], [], []
    for k in range(round(t_end / dt)):
        Ut, Pt = gn11_predict(U, Ud, dt), gn11_predict(Pv, Pd, dt)
        U_new, P_new = U.copy(), Pv.copy()
        gu_n = grad2(at_points(U, Pv)[0])
        for it in range(8):
            Ud_new = gn11_correct(U_new, Ut, Ud, dt, scheme)
            Pd_new = gn11_correct(P_new, Pt, Pd, dt, scheme)
            eyy, p, gp = at_points(U_new, P_new)
            vyy = at_points(Ud_new, Pd_new)[0]
            pdot = at_points(U_new, Pd_new)[1]
            st = update_stress(gu_n, grad2(eyy), sigma_n, {}, law, rate)
            mom = momentum_forms(st, params, p=p, finite=finite)
            mass = mass_forms(
                grad2(eyy),
                grad2(vyy),
                p,
                pdot,
                np.stack([0 * gp, gp], 1),
                params,
                c_damping=1 / dt,
                c_storage=1 / dt,
                finite=finite,
            )
            wq = w.reshape(-1, nqe)
            f1u = (mom.f1[:, 1, 1] * w).reshape(-1, nqe)
            f0p = (mass.f0[:, 0] * w).reshape(-1, nqe)
            f1p = (mass.f1[:, 0, 1] * w).reshape(-1, nqe)
            Ru = _scatter(nu_, du_, f1u[:, :, None] * d2[None])
            Ru[-1] -= -P  # total traction T_y = -P at the top
            Rp = _scatter(np_, dp_, f0p[:, :, None] * n1[None] + f1p[:, :, None] * d1[None])
            # tangent blocks from the pointwise derivatives
            a_uu = (mom.du.d1g[:, 1, 1, 1, 1]).reshape(-1, nqe) * wq
            a_up = (mom.dp.d1[:, 1, 1, 0]).reshape(-1, nqe) * wq
            a_pu = (mass.du.d0g[:, 0, 1, 1]).reshape(-1, nqe) * wq
            a_pu1 = (mass.du.d1g[:, 0, 1, 1, 1]).reshape(-1, nqe) * wq
            a_pp0 = (mass.dp.d0[:, 0, 0]).reshape(-1, nqe) * wq
            a_pp1 = (mass.dp.d1g[:, 0, 1, 0, 1]).reshape(-1, nqe) * wq
            K = np.zeros((nu_ + np_, nu_ + np_))
            blocks = [
                (du_, du_, np.einsum("eq,qa,qb->eab", a_uu, d2, d2)),
                (du_, dp_ + nu_, np.einsum("eq,qa,qb->eab", a_up, d2, n1)),
                (dp_ + nu_, du_, np.einsum("eq,qa,qb->eab", a_pu, n1, d2)),
                (dp_ + nu_, du_, np.einsum("eq,qa,qb->eab", a_pu1, d1, d2)),
                (dp_ + nu_, dp_ + nu_, np.einsum("eq,qa,qb->eab", a_pp0, n1, n1)),
                (dp_ + nu_, dp_ + nu_, np.einsum("eq,qa,qb->eab", a_pp1, d1, d1)),
            ]
            for rows, cols, Ke in blocks:
                np.add.at(K, (rows[:, :, None], cols[:, None, :]), Ke)
            free = np.concatenate([free_u, free_p + nu_])
            R = np.concatenate([Ru, Rp])[free]
            scale = np.concatenate([np.full(free_u.size, P), np.full(free_p.size, K_HAT * P)])
            r = np.abs(R / scale).max()  # residual in load units (force, flux)
            newton.append((k, it, r))
            if r <= 1e-10:
                break
            assert it < 7, f"Newton did not converge at step {k}: {r}"
            dx = np.linalg.solve(K[np.ix_(free, free)], -R)
            U_new[free_u] += dx[: free_u.size]
            P_new[free_p] += dx[free_u.size :]
        Ud, Pd = gn11_correct(U_new, Ut, Ud, dt, scheme), gn11_correct(P_new, Pt, Pd, dt, scheme)
        U, Pv, sigma_n = U_new, P_new, st.sigma
        times.append((k + 1) * dt)
        hist.append(Pv.copy())
    return np.array(times), np.array(hist), newton


@pytest.mark.parametrize("beta_w", [BETA_W, 4.5e-7])  # digest ch4 §2.2 rows 3 and 4: B = 1, 0.18
def test_consolidation_column_matches_terzaghi(beta_w):
    P, n_el = 1e3, 20
    M = E * (1 - NU) / ((1 + NU) * (1 - 2 * NU))
    cv = cf.consolidation_coefficient(K_HAT, M, N0, beta_w)
    p0 = cf.terzaghi_initial_pressure(P, M, N0, beta_w)
    t50 = 0.197 * H**2 / cv
    t, p, _ = _solve_column(n_el, t50 / 100, 3 * t50, P, beta_w)
    nodes = np.linspace(0, H, n_el + 1)  # y of the p nodes
    late = t > 0.25 * t50  # backward Euler: the early, steep profile needs smaller steps
    for y in (0.9 * H, 0.5 * H, 0.0):  # 0.1H below the top, mid-depth, base
        i = np.argmin(np.abs(nodes - y))
        exact = cf.terzaghi_pressure(H - nodes[i], t[late], H, cv, p0)
        assert np.abs(p[late, i] - exact).max() < 0.01 * p0, y


def test_finite_strain_column_dissipates_faster_with_quadratic_newton():
    """Thesis §4.3.1.2 (Fig. 4.17): under P = 1 MPa (3 % strain) the pore pressure falls faster
    in finite strain (J < 1 shortens the drainage path); full Newton converges quadratically."""
    P, n_el = 1e6, 10
    M = E * (1 - NU) / ((1 + NU) * (1 - 2 * NU))
    cv = cf.consolidation_coefficient(K_HAT, M, N0, BETA_W)
    t50 = 0.197 * H**2 / cv
    dt = t50 / 20
    t, p_small, _ = _solve_column(n_el, dt, 2 * t50, P, BETA_W)
    _, p_finite, newton = _solve_column(n_el, dt, 2 * t50, P, BETA_W, rate="jaumann")
    mid = (t > 0.5 * t50) & (t < 2 * t50)
    assert (p_finite[mid, 0] < p_small[mid, 0]).all()  # base pressure
    assert (p_finite[mid, 0] > 0.9 * p_small[mid, 0]).all()  # ... by a few per cent
    # quadratic convergence in the first step: r_{i+1} <~ C r_i^2
    r = np.array([res for k, it, res in newton if k == 0])
    assert 2 <= len(r) <= 6 and r[-1] <= 1e-10
    assert r[2] < 10 * r[1] ** 2 / r[0]


def test_drained_dynamic_column_period():
    """Thesis §4.3.1.1: drained elastic column, step load at the top, Newmark (1/4, 1/2),
    dt = 0.01 s. The top displacement oscillates about P H / M with period 4 H / c."""
    Hd, Ed, nud, rho, P, dt, n_el = 10.0, 1e6, 0.4, 1820.0, 200.0, 0.01, 20
    y, w, (n2, d2, du_), _ = _operators(n_el, Hd)
    nu_, nq, nqe = 2 * n_el + 1, y.size, n2.shape[0]
    law, scheme = Hooke(Ed, nud), Newmark(0.25, 0.5)
    params = BiotParameters(rho=rho, gravity=(0.0, 0.0))
    co = tangent_coefficients(dt, scheme)
    free = np.arange(1, nu_)

    def grad2(e_yy):
        g = np.zeros((nq, 2, 2))
        g[:, 1, 1] = e_yy
        return g

    def at(U, basis):
        return np.einsum("qa,ea->eq", basis, U[du_]).ravel()

    U, V, A = np.zeros(nu_), np.zeros(nu_), np.zeros(nu_)
    sigma_n = np.zeros((nq, 3, 3))
    top = []
    for _ in range(300):
        Ut, Vt = gn22_predict(U, V, A, dt)
        U_new = Ut.copy()
        for _it in range(3):
            V_new, A_new = gn22_correct(U_new, Ut, Vt, A, dt, scheme)
            st = update_stress(grad2(at(U, d2)), grad2(at(U_new, d2)), sigma_n, {}, law, "small")
            accel = np.stack([0 * y, at(A_new, n2)], axis=1)
            mom = momentum_forms(st, params, accel=accel, c_mass=co.mass, finite=False)
            f0 = (mom.f0[:, 1] * w).reshape(-1, nqe)
            f1 = (mom.f1[:, 1, 1] * w).reshape(-1, nqe)
            R = _scatter(nu_, du_, f0[:, :, None] * n2[None] + f1[:, :, None] * d2[None])
            R[-1] -= -P
            a0 = (mom.du.d0[:, 1, 1] * w).reshape(-1, nqe)
            a1 = (mom.du.d1g[:, 1, 1, 1, 1] * w).reshape(-1, nqe)
            Ke = np.einsum("eq,qa,qb->eab", a0, n2, n2) + np.einsum("eq,qa,qb->eab", a1, d2, d2)
            K = np.zeros((nu_, nu_))
            np.add.at(K, (du_[:, :, None], du_[:, None, :]), Ke)
            if np.abs(R[free]).max() <= 1e-9 * P:
                break
            U_new[free] -= np.linalg.solve(K[np.ix_(free, free)], R[free])
        V, A = gn22_correct(U_new, Ut, Vt, A, dt, scheme)
        U, sigma_n = U_new, st.sigma
        top.append(U[-1])
    top = np.array(top)
    M = Ed * (1 - nud) / ((1 + nud) * (1 - 2 * nud))
    u_static, T = -P * Hd / M, 4 * Hd / np.sqrt(M / rho)  # compression: downward
    t = dt * np.arange(1, top.size + 1)
    x = top - u_static
    i = np.flatnonzero(np.sign(x[:-1]) != np.sign(x[1:]))
    tz = t[i] + x[i] / (x[i] - x[i + 1]) * dt
    period = 2 * np.mean(np.diff(tz))
    assert abs(period / T - 1) < 0.02
    assert abs(top.min() / (2 * u_static) - 1) < 0.1  # undamped step response peaks at 2x
