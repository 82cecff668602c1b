"""Numba kernels of the u-p integrands (3.115), (3.117) in the assembler's slot layout.

Compiled twins of :func:`~dolfinx_meshfree.physics.biot.momentum_forms` and
:func:`~dolfinx_meshfree.physics.biot.mass_forms` followed by ``packed()`` /
``packed_tangent()``: the same formulas per quadrature point, written straight into the arrays
the assembler reads (``f (nq, c, 1 + d)``, ``a (nq, c, 1 + d, c_b, 1 + d)``), without the
(nq, 3, 3, 3, 3) derivative temporaries, einsums and copies of the numpy path, which stays the
reference the tests compare against (``backend="numpy"`` of
:func:`~dolfinx_meshfree.physics.biot.momentum_packed` and
:func:`~dolfinx_meshfree.physics.biot.mass_packed`). The mass kernel sums in another order
than the numpy einsums and inverts F in closed form: equal to round-off.

Momentum, test function u^ (components i, reference gradient index K)::

    f0_i  = rho0 (a_i - g_i),               d f0_i / d u_j = rho0 c_mass delta_ij
    f1_iK = P'_iK - p J F^-T_iK,            d f1_iK / d H_jL = A_iKjL - p d(J F^-T)_iK / dH_jL
                                            d f1_iK / d p = -J F^-T_iK

with d(J F^-T)_iK / dH_jL = J (Fi_Lj Fi_Ki - Fi_Kj Fi_Li) and, in small strain
(``finite=False``), J F^-T = 1. Without a pressure (drained) the products are the numpy
path's, in the same order (equal bit for bit); with one, F^-1 and J come from the closed-form
inverse (:func:`~dolfinx_meshfree.physics._stress_jit.inv3`) instead of LAPACK, equal to
round-off.
"""

from __future__ import annotations

import numba
import numpy as np

from dolfinx_meshfree.physics._stress_jit import inv3

__all__ = ["mass_point", "momentum_residual", "momentum_tangent"]


@numba.njit(cache=True)
def momentum_residual(P, F, rho, g, accel, use_accel, p, use_p, finite, f):  # noqa: ANN001, ANN201
    """Write f (nq, d, 1 + d): f0 = rho (a - g), f1 = P' - p J F^-T (module docstring).

    ``rho`` (nq,) (a scalar broadcast), ``accel`` (nq, d) read if ``use_accel``, ``p`` (nq,)
    read if ``use_p``; ``F`` (nq, 3, 3) read if ``use_p and finite``. ``f`` is overwritten.
    """
    nq, d, _ = f.shape
    Fi = np.empty((3, 3))
    for q in range(nq):
        r = rho[q]
        for i in range(d):
            v = -r * g[i]
            if use_accel:
                v += r * accel[q, i]
            f[q, i, 0] = v
        for i in range(d):
            for k in range(d):
                f[q, i, 1 + k] = P[q, i, k]
        if use_p:
            if finite:
                J = inv3(F[q], Fi)
                for i in range(d):
                    for k in range(d):
                        f[q, i, 1 + k] -= p[q] * (J * Fi[k, i])
            else:
                for i in range(d):
                    f[q, i, 1 + i] -= p[q]
    return f


@numba.njit(cache=True)
def momentum_tangent(A, F, rho_c, use_accel, p, use_p, finite, a_u, a_p):  # noqa: ANN001, ANN201
    """Write the tangent blocks a_u (nq, d, 1 + d, d, 1 + d) and a_p (nq, d, 1 + d, 1, 1 + d).

    ``rho_c`` (nq,) = rho c_mass (read if ``use_accel``); ``A`` (nq, 3, 3, 3, 3) = dP'/dH;
    ``a_p`` is written only if ``use_p``. Both must be zero on entry (only the non-zero slots
    are written).
    """
    nq, d = a_u.shape[0], a_u.shape[1]
    Fi = np.empty((3, 3))
    for q in range(nq):
        if use_accel:
            for i in range(d):
                a_u[q, i, 0, i, 0] = rho_c[q]
        for i in range(d):
            for k in range(d):
                for j in range(d):
                    for ll in range(d):
                        a_u[q, i, 1 + k, j, 1 + ll] = A[q, i, k, j, ll]
        if not use_p:
            continue
        if finite:
            J = inv3(F[q], Fi)
            for i in range(d):
                for k in range(d):
                    for j in range(d):
                        for ll in range(d):
                            dJ = J * (Fi[ll, j] * Fi[k, i] - Fi[k, j] * Fi[ll, i])
                            a_u[q, i, 1 + k, j, 1 + ll] -= p[q] * dJ
                    a_p[q, i, 1 + k, 0, 0] = -(J * Fi[k, i])
        else:
            for i in range(d):
                a_p[q, i, 1 + i, 0, 0] = -1.0
    return a_u, a_p


@numba.njit(cache=True)
def mass_point(H, Hv, gp, pdot, n0, beta_w, K, rho_w, g, c_damping, c_storage, finite,  # noqa: ANN001, ANN201, PLR0913
               tangent, f, a_pu, a_pp):
    """Fluid mass integrands (3.117) and, if ``tangent``, their blocks, point by point.

    The formulas of :func:`~dolfinx_meshfree.physics.biot.mass_forms` (its docstring and
    comments give the derivatives): with F = 1 + H (plane strain embedded, F_zz = 1; F = 1 if
    not ``finite``), J n^ = J - 1 + n0, w = C^-1 Grad p,

        f0 = J F^-T : Grad v + J n^ beta_w pdot,   f1 = J K^ (w - rho_w F^-1 g).

    ``H``, ``Hv`` (nq, d, d), ``gp`` (nq, d), ``pdot`` and the material fields (nq,) (scalars
    broadcast), ``g`` (d,). Writes ``f`` (nq, 1, 1 + d) and, if ``tangent``, ``a_pu``
    (nq, 1, 1 + d, d, 1 + d) and ``a_pp`` (nq, 1, 1 + d, 1, 1 + d), which must be zero on entry.
    """
    nq, d = H.shape[0], H.shape[1]
    F = np.zeros((3, 3))
    Fi = np.zeros((3, 3))
    Ci = np.zeros((3, 3))
    Gv = np.zeros((3, 3))
    Gp = np.zeros(3)
    gg = np.zeros(3)
    w = np.zeros(3)
    Fig = np.zeros(3)
    d0g = np.zeros((3, 3))
    for i in range(d):
        gg[i] = g[i]
    for q in range(nq):
        for i in range(3):
            for j in range(3):
                F[i, j] = 1.0 if i == j else 0.0
                Gv[i, j] = 0.0
            Gp[i] = 0.0
        for i in range(d):
            Gp[i] = gp[q, i]
            for j in range(d):
                Gv[i, j] = Hv[q, i, j]
                if finite:
                    F[i, j] += H[q, i, j]
        J = inv3(F, Fi)
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += Fi[i, k] * Fi[j, k]
                Ci[i, j] = s
        Jn = J - 1.0 + n0[q]
        s = 0.0
        for i in range(3):
            for j in range(3):
                s += (J * Fi[j, i]) * Gv[i, j]
        f[q, 0, 0] = s + Jn * beta_w[q] * pdot[q]
        for i in range(3):
            s = 0.0
            t = 0.0
            for j in range(3):
                s += Ci[i, j] * Gp[j]
                t += Fi[i, j] * gg[j]
            w[i] = s
            Fig[i] = t
        JK = J * K[q]
        for i in range(d):
            f[q, 0, 1 + i] = JK * (w[i] - rho_w[q] * Fig[i])
        if not tangent:
            continue
        # d/du through Grad u and, via the time scheme, Grad v
        for k in range(3):
            for ll in range(3):
                JFiT = J * Fi[ll, k]
                v = c_damping * JFiT
                if finite:
                    v += beta_w[q] * pdot[q] * JFiT
                    s = 0.0
                    for i in range(3):
                        for j in range(3):
                            s += Gv[i, j] * (J * (Fi[ll, k] * Fi[j, i] - Fi[j, k] * Fi[ll, i]))
                    v += s
                d0g[k, ll] = v
        for j in range(d):
            for ll in range(d):
                a_pu[q, 0, 0, j, 1 + ll] = d0g[j, ll]
        if finite:
            for i in range(d):
                for k in range(d):
                    for ll in range(d):
                        s = 0.0
                        for j in range(3):
                            s += Ci[i, ll] * Fi[j, k] * Gp[j]
                        dci = Fi[ll, k] * w[i] - Fi[i, k] * w[ll] - s
                        dfi = Fi[ll, k] * Fig[i] - Fi[i, k] * Fig[ll]
                        a_pu[q, 0, 1 + i, k, 1 + ll] = JK * (dci - rho_w[q] * dfi)
        a_pp[q, 0, 0, 0, 0] = Jn * beta_w[q] * c_storage
        for i in range(d):
            for ll in range(d):
                a_pp[q, 0, 1 + i, 0, 1 + ll] = JK * Ci[i, ll]
    return f
