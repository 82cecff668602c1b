"""Numba kernels of the momentum integrands (3.115) in the assembler's slot layout.

Compiled twin of :func:`~dolfinx_meshfree.physics.biot.momentum_forms` followed by
``packed()`` / ``packed_tangent()``: the same formulas per quadrature point, written straight
into the arrays the assembler reads (``f (nq, d, 1 + d)``, ``a (nq, d, 1 + d, c, 1 + d)``),
without the intermediate (nq, 3, 3, 3, 3) pressure-term derivative and the copies of the
numpy path, which stays the reference the tests compare against
(``backend="numpy"`` of :func:`~dolfinx_meshfree.physics.biot.momentum_packed`).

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

__all__ = ["momentum_residual", "momentum_tangent"]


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
