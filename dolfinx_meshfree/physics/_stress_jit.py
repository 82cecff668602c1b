"""Numba kernels of the finite-strain stress update, thesis (3.53)-(3.55) and [HUG 80b].

Compiled twin of the numpy path of :mod:`dolfinx_meshfree.physics.stress_update` for the rates
``"small"``, ``"jaumann"`` and ``"hughes-winget"``: the same formulas, written per quadrature
point on 3x3 blocks so that the (nq, 3, 3, 3, 3) chain-rule temporaries of the numpy path
(``_lmul``/``_rmul``/``_ddot``, einsum, batched ``inv``) are never formed; only the returned
tangent ``A`` is (nq, 3, 3, 3, 3). The numpy path stays the reference and the tests compare the
two (``backend="numpy"`` of :func:`~dolfinx_meshfree.physics.stress_update.update_stress`).

The law is a Python object called on the whole batch, so each rate is split in two stages
around it:

1. ``*_inputs(F_n, F, sigma_n)``: the law inputs (rotated start stress, strain increment) and a
   small per-point kinematic pack ``kin`` (nq, m, 3, 3) (a few 3x3 matrices, not derivatives);
2. ``*_tangent(F, kin, sigma_n, sigma, T, Cinv, use_C, S, use_S)``: per point, the
   derivative pieces ``dd_eps = d(Delta eps)/dH`` and ``dsig_rot = d(sigma_rot)/dH`` in
   local 9x9 buffers, ``dsigma/dH = T : dd_eps + S : dsig_rot`` with the law's per-point S
   (``use_S``), ``S = T : C^-1`` (``use_C``) or the identity (see the tangent note of
   :mod:`~dolfinx_meshfree.physics.stress_update`), and the
   first Piola ``P = J sigma F^-T`` with ``A = dP/dH``.

The derivative pieces are formed in stage 2 from ``kin`` rather than in stage 1, so no
(nq, 3, 3, 3, 3) array other than A is ever allocated. For fixed (k, L) the spin derivative
is a rank-two matrix, which the tangents use to form ``dsig_rot`` from a few products (see
their docstrings); the sums are the numpy path's, regrouped.

Accuracy: for the same law output, P, A and sigma agree with the numpy path to ~1e-15
relative. The law inputs do too, except that the strain increment f - 1 (Jaumann) or sym G
under a large spin (Hughes-Winget) cancels in both paths: they differ by round-off of |F|,
eps |F| / |Delta eps| relative, and a law as sensitive as Hujeux (sub-stepping, mechanism
switches) amplifies that (measured ~1e-11 at |Delta eps| ~ 2e-4).

Derivative arrays hold ``X_ij / dH_kL`` (H = Grad u = dF). Compiled code is cached on disk by
numba (``cache=True``).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = [
    "first_piola",
    "hughes_winget_inputs",
    "inv3",
    "hughes_winget_tangent",
    "jaumann_inputs",
    "jaumann_tangent",
    "small_tangent",
]


@numba.njit(cache=True)
def _inv3(A, out):  # noqa: ANN001, ANN202
    """Write A^-1 (3x3) into ``out`` by the adjugate; return det A.

    Closed form instead of LAPACK: no call overhead per point; for the well-conditioned F,
    F_{n+1/2} and 1 - d_omega/2 met here it agrees with ``np.linalg.inv`` to round-off.
    """
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    r = 1.0 / det
    out[0, 0] = c00 * r
    out[1, 0] = c01 * r
    out[2, 0] = c02 * r
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) * r
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) * r
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) * r
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) * r
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) * r
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) * r
    return det


@numba.njit(cache=True)
def _mm(A, B, out):  # noqa: ANN001, ANN202
    """Write A B (3x3) into ``out``."""
    for i in range(3):
        for j in range(3):
            s = 0.0
            for a in range(3):
                s += A[i, a] * B[a, j]
            out[i, j] = s


@numba.njit(cache=True)
def _mmt(A, B, out):  # noqa: ANN001, ANN202
    """Write A B^T (3x3) into ``out``."""
    for i in range(3):
        for j in range(3):
            s = 0.0
            for a in range(3):
                s += A[i, a] * B[j, a]
            out[i, j] = s


@numba.njit(cache=True)
def _piola(q, F, sigma, Fi, Pq, P):  # noqa: ANN001, ANN202
    """P[q] = Pq = J sigma F^-T at point q (Fi = F^-1 on exit); returns J = det F."""
    J = _inv3(F[q], Fi)
    for i in range(3):
        for j in range(3):
            v = 0.0
            for m in range(3):
                v += sigma[q, i, m] * Fi[j, m]
            Pq[i, j] = J * v
            P[q, i, j] = Pq[i, j]
    return J


@numba.njit(cache=True)
def _finish(q, F, sigma, T, E, R, Cinv, use_C, S, use_S, Tq, W, Fi, Pq, P, A):  # noqa: ANN001, ANN202
    """dsigma/dH from the pieces, then P[q] = J sigma F^-T and A[q] = dP/dH (``_first_piola``).

    Every fourth-order quantity is a 9x9 matrix X[3i+j, 3k+L] (local, C-contiguous), so the
    double contractions are 9x9 products whose inner loop runs over the contiguous kL index
    (an axpy per row: vectorisable without reordering any sum). ``E`` = dd_eps and ``R`` = dsig_rot
    (overwritten), ``Tq``, ``W`` (9, 9), ``Fi``, ``Pq`` (3, 3) work buffers (allocated once
    by the caller, not per point), ``A`` (nq, 9, 9). With a constant C the chain
    rule T : dd_eps + (T : C^-1) : dsig_rot is evaluated as T : (dd_eps + C^-1 : dsig_rot):
    C^-1 is the same for every point, so T : C^-1 is never formed (one product fewer). With
    a per-point S (``use_S``, (nq, 3, 3, 3, 3): the law's d sigma / d sigma_start) the
    start term is S[q] : dsig_rot instead (it takes precedence over C).
    """
    for i in range(3):  # local copy: T may be a broadcast (stride 0) or strided view
        for j in range(3):
            for a in range(3):
                for b in range(3):
                    Tq[3 * i + j, 3 * a + b] = T[q, i, j, a, b]
    if use_C and not use_S:
        for r in range(9):
            for c in range(9):
                cv = Cinv[r, c]
                for s in range(9):
                    E[r, s] += cv * R[c, s]
    for r in range(9):  # W = dsigma = T : E (+ dsig_rot when S is the identity, S : dsig_rot)
        for s in range(9):
            W[r, s] = 0.0 if (use_C or use_S) else R[r, s]
        if use_S:
            for c in range(9):
                sv = S[q, r // 3, r % 3, c // 3, c % 3]
                for s in range(9):
                    W[r, s] += sv * R[c, s]
        for c in range(9):
            tv = Tq[r, c]
            for s in range(9):
                W[r, s] += tv * E[c, s]
    J = _piola(q, F, sigma, Fi, Pq, P)
    # A_iJkL = P_iJ Fi_Lk - P_iL Fi_Jk + J dsigma_imkL Fi_Jm  (dJ = J Fi : dH, d(F^-T))
    for i in range(3):
        for j in range(3):
            r = 3 * i + j
            for k in range(3):
                for L in range(3):
                    A[q, r, 3 * k + L] = Pq[i, j] * Fi[L, k] - Pq[i, L] * Fi[j, k]
            for m in range(3):
                c = J * Fi[j, m]
                for s in range(9):
                    A[q, r, s] += c * W[3 * i + m, s]


@numba.njit(cache=True)
def _finish_plane(q, F, sigma, T, E, R, Cinv, use_C, S, use_S, Tq, W, Fi, Pq, P, A):  # noqa: ANN001, ANN202
    """:func:`_finish` for plane strain: only the entries A_iJkL with i, J, k, L < 2.

    The driver reads ``A[:, :2, :2, :2, :2]`` of a 2D run, which needs only the columns
    kL with k, L < 2 (s = 0, 1, 3, 4) of E, R and W, and the rows 3i + m (i < 2) of W: 24
    of the 81 entries of each 9x9 product. Every entry formed is the same sum in the same
    order as in :func:`_finish` (the bounds are constants, so the loops unroll as there), so
    the in-plane entries are identical bit for bit; the caller zeroes the others. ``E`` and
    ``R`` need only those columns on entry.
    """
    for i in range(2):  # local copy of the rows W reads (T may be a broadcast view)
        for j in range(3):
            for a in range(3):
                for b in range(3):
                    Tq[3 * i + j, 3 * a + b] = T[q, i, j, a, b]
    if use_C and not use_S:
        for r in range(9):
            for c in range(9):
                cv = Cinv[r, c]
                for k3 in range(0, 6, 3):
                    for s in range(k3, k3 + 2):
                        E[r, s] += cv * R[c, s]
    for r in range(6):  # the rows 3i + m, i < 2, of W = dsigma (as in _finish)
        for k3 in range(0, 6, 3):
            for s in range(k3, k3 + 2):
                W[r, s] = 0.0 if (use_C or use_S) else R[r, s]
        if use_S:
            for c in range(9):
                sv = S[q, r // 3, r % 3, c // 3, c % 3]
                for k3 in range(0, 6, 3):
                    for s in range(k3, k3 + 2):
                        W[r, s] += sv * R[c, s]
        for c in range(9):
            tv = Tq[r, c]
            for k3 in range(0, 6, 3):
                for s in range(k3, k3 + 2):
                    W[r, s] += tv * E[c, s]
    J = _piola(q, F, sigma, Fi, Pq, P)
    for i in range(2):
        for j in range(2):
            r = 3 * i + j
            for k in range(2):
                for L in range(2):
                    A[q, r, 3 * k + L] = Pq[i, j] * Fi[L, k] - Pq[i, L] * Fi[j, k]
            for m in range(3):
                c = J * Fi[j, m]
                for k3 in range(0, 6, 3):
                    for s in range(k3, k3 + 2):
                        A[q, r, s] += c * W[3 * i + m, s]


@numba.njit(cache=True)
def first_piola(F, sigma):  # noqa: ANN001, ANN201
    """P = J sigma F^-T (nq, 3, 3) alone: the ``P`` of the tangent kernels, bit for bit.

    (:func:`_piola`, as in :func:`_finish`; a caller that defers A computes P with this.)
    """
    nq = F.shape[0]
    P = np.empty((nq, 3, 3))
    Fi = np.empty((3, 3))
    Pq = np.empty((3, 3))
    for q in range(nq):
        _piola(q, F, sigma, Fi, Pq, P)
    return P


@numba.njit(cache=True)
def jaumann_inputs(F_n, F, sigma_n):  # noqa: ANN001, ANN201
    """Law inputs of the Jaumann update (3.53)-(3.55) on Omega_n.

    ``f = F F_n^-1``, ``h = f - 1``, ``Delta E = (h + h^T + h^T h)/2`` (3.46)-(3.48),
    ``dw = skew h`` (3.55), ``sig_rot = sigma_n + dw sigma_n - sigma_n dw`` (3.54).

    Returns:
        sig_rot (nq, 3, 3), d_eps (nq, 3, 3),
        kin (nq, 4, 3, 3) = (f, Fni = F_n^-1, sigma_n Fni^T, sigma_n^T Fni^T).
    """
    nq = F.shape[0]
    sig_rot = np.empty((nq, 3, 3))
    d_eps = np.empty((nq, 3, 3))
    kin = np.empty((nq, 4, 3, 3))
    Fni = np.empty((3, 3))
    f = np.empty((3, 3))
    h = np.empty((3, 3))
    w = np.empty((3, 3))
    for q in range(nq):
        _inv3(F_n[q], Fni)
        _mm(F[q], Fni, f)
        for i in range(3):
            for j in range(3):
                h[i, j] = f[i, j] - (1.0 if i == j else 0.0)
        for i in range(3):
            for j in range(3):
                hth = 0.0
                for a in range(3):
                    hth += h[a, i] * h[a, j]
                d_eps[q, i, j] = 0.5 * (h[i, j] + h[j, i] + hth)
                w[i, j] = 0.5 * (h[i, j] - h[j, i])
        for i in range(3):
            for j in range(3):
                v = sigma_n[q, i, j]
                sn = 0.0
                stn = 0.0
                for a in range(3):
                    v += w[i, a] * sigma_n[q, a, j] - sigma_n[q, i, a] * w[a, j]
                    sn += sigma_n[q, i, a] * Fni[j, a]
                    stn += sigma_n[q, a, i] * Fni[j, a]
                sig_rot[q, i, j] = v
                kin[q, 0, i, j] = f[i, j]
                kin[q, 1, i, j] = Fni[i, j]
                kin[q, 2, i, j] = sn
                kin[q, 3, i, j] = stn
    return sig_rot, d_eps, kin


@numba.njit(cache=True)
def jaumann_tangent(F, kin, sigma_n, sigma, T, Cinv, use_C, S, use_S, dim=3):  # noqa: ANN001, ANN201
    """P and A = dP/dH of the Jaumann update from the law's sigma and T.

    ``dh_ijkL = delta_ik Fni_Lj``; ``dd_eps = sym(f^T dh)``, ``dd_omega = skew dh``,
    ``dsig_rot = dd_omega sigma_n - sigma_n dd_omega`` (derivatives of (3.54)-(3.55)). With
    n = row L of Fni, dd_omega = (e_k n^T - n e_k^T)/2 is rank two, so
    ``dsig_rot_ij = (delta_ik (s^T n)_j - n_i s_kj - s_ik n_j + (s n)_i delta_jk)/2``.

    ``dim = 2`` (plane strain): A only for the indices < 2, zero elsewhere
    (:func:`_finish_plane`); the in-plane entries equal those of ``dim = 3`` bit for bit.

    Returns:
        P (nq, 3, 3), A (nq, 3, 3, 3, 3).
    """
    nq = F.shape[0]
    P = np.empty((nq, 3, 3))
    A = np.empty((nq, 9, 9)) if dim == 3 else np.zeros((nq, 9, 9))
    E = np.empty((9, 9))
    R = np.empty((9, 9))
    Tq = np.empty((9, 9))
    W = np.empty((9, 9))
    Fi = np.empty((3, 3))
    Pq = np.empty((3, 3))
    for q in range(nq):
        if dim == 3:
            for i in range(3):
                for j in range(3):
                    r = 3 * i + j
                    for k in range(3):
                        for L in range(3):
                            c = 3 * k + L
                            # (f^T dh)_ij = f_ki Fni_Lj: only row k of dh is non-zero
                            E[r, c] = 0.5 * (kin[q, 0, k, i] * kin[q, 1, L, j]
                                             + kin[q, 0, k, j] * kin[q, 1, L, i])  # fmt: skip
                            v = (-kin[q, 1, L, i] * sigma_n[q, k, j]
                                 - sigma_n[q, i, k] * kin[q, 1, L, j])
                            if i == k:
                                v += kin[q, 3, j, L]
                            if j == k:
                                v += kin[q, 2, i, L]
                            R[r, c] = 0.5 * v
        else:  # plane strain: the columns kL, k, L < 2
            for i in range(3):
                for j in range(3):
                    r = 3 * i + j
                    for k in range(2):
                        for L in range(2):
                            c = 3 * k + L
                            # (f^T dh)_ij = f_ki Fni_Lj: only row k of dh is non-zero
                            E[r, c] = 0.5 * (kin[q, 0, k, i] * kin[q, 1, L, j]
                                             + kin[q, 0, k, j] * kin[q, 1, L, i])  # fmt: skip
                            v = (-kin[q, 1, L, i] * sigma_n[q, k, j]
                                 - sigma_n[q, i, k] * kin[q, 1, L, j])
                            if i == k:
                                v += kin[q, 3, j, L]
                            if j == k:
                                v += kin[q, 2, i, L]
                            R[r, c] = 0.5 * v
        if dim == 3:
            _finish(q, F, sigma, T, E, R, Cinv, use_C, S, use_S, Tq, W, Fi, Pq, P, A)
        else:
            _finish_plane(q, F, sigma, T, E, R, Cinv, use_C, S, use_S, Tq, W, Fi, Pq, P, A)
    return P, A.reshape((nq, 3, 3, 3, 3))


@numba.njit(cache=True)
def hughes_winget_inputs(F_n, F, sigma_n):  # noqa: ANN001, ANN201
    """Law inputs of the Hughes-Winget update [HUG 80b] (``hughes_winget_increment``).

    ``M = F_{n+1/2}^-1``, ``G = (F - F_n) M``, ``d_eps = sym G``, ``dw = skew G``,
    ``Q = (1 - dw/2)^-1 (1 + dw/2)`` (Cayley), ``sig_rot = Q sigma_n Q^T``.

    Returns:
        sig_rot (nq, 3, 3), d_eps (nq, 3, 3), kin (nq, 6, 3, 3) = (B, M, U, V, YB, YM) with
        ``B = 1 - G/2``, ``Ainv = (1 - dw/2)^-1``, ``Y = (Q + 1) sigma_n Q^T``, ``U = Ainv B``,
        ``V = Ainv M^T``, ``YB = B^T Y``, ``YM = M Y`` (see :func:`hughes_winget_tangent`).
    """
    nq = F.shape[0]
    sig_rot = np.empty((nq, 3, 3))
    d_eps = np.empty((nq, 3, 3))
    kin = np.empty((nq, 6, 3, 3))
    Fm = np.empty((3, 3))
    M = np.empty((3, 3))
    G = np.empty((3, 3))
    B = np.empty((3, 3))
    Am = np.empty((3, 3))
    Ap = np.empty((3, 3))
    Ainv = np.empty((3, 3))
    Q = np.empty((3, 3))
    Q1 = np.empty((3, 3))
    SQt = np.empty((3, 3))
    Y = np.empty((3, 3))
    for q in range(nq):
        for i in range(3):
            for j in range(3):
                Fm[i, j] = 0.5 * (F_n[q, i, j] + F[q, i, j])
        _inv3(Fm, M)
        for i in range(3):
            for j in range(3):
                v = 0.0
                for a in range(3):
                    v += (F[q, i, a] - F_n[q, i, a]) * M[a, j]
                G[i, j] = v
        for i in range(3):
            for j in range(3):
                one = 1.0 if i == j else 0.0
                d_eps[q, i, j] = 0.5 * (G[i, j] + G[j, i])
                w = 0.5 * (G[i, j] - G[j, i])
                Am[i, j] = one - 0.5 * w
                Ap[i, j] = one + 0.5 * w
                # dG_ijkL = delta_ik M_Lj - G_ik M_Lj / 2 = B_ik M_Lj (dM = -M dH M / 2)
                B[i, j] = one - 0.5 * G[i, j]
        _inv3(Am, Ainv)
        _mm(Ainv, Ap, Q)
        _mmt(sigma_n[q], Q, SQt)
        for i in range(3):
            for j in range(3):
                Q1[i, j] = Q[i, j] + (1.0 if i == j else 0.0)
        _mm(Q1, SQt, Y)
        _mm(Q, SQt, sig_rot[q])
        for i in range(3):
            for j in range(3):
                kin[q, 0, i, j] = B[i, j]
                kin[q, 1, i, j] = M[i, j]
        _mm(Ainv, B, kin[q, 2])
        _mmt(Ainv, M, kin[q, 3])
        _mm(B.T, Y, kin[q, 4])
        _mm(M, Y, kin[q, 5])
    return sig_rot, d_eps, kin


@numba.njit(cache=True)
def hughes_winget_tangent(F, kin, sigma_n, sigma, T, Cinv, use_C, S, use_S, dim=3):  # noqa: ANN001, ANN201
    """P and A = dP/dH of the Hughes-Winget update from the law's sigma and T (``_mid_step``).

    ``dG_ijkL = B_ik M_Lj``, ``dd_eps = sym dG``, ``dd_omega = skew dG``,
    ``dQ = Ainv dd_omega (Q + 1) / 2`` (derivative of the Cayley transform),
    ``X = dQ sigma_n Q^T`` and ``dsig_rot = X + X^T``. For fixed (k, L),
    dd_omega = (b m^T - m b^T)/2 with b = column k of B and m = row L of M is rank two, so
    ``X_ij = (U_ik YM_Lj - V_iL YB_kj) / 4`` with the matrices of :func:`hughes_winget_inputs`
    (36 products per (k, L) instead of three 3x3 matrix products).

    ``dim = 2`` (plane strain): A only for the indices < 2, zero elsewhere
    (:func:`_finish_plane`); the in-plane entries equal those of ``dim = 3`` bit for bit.

    Returns:
        P (nq, 3, 3), A (nq, 3, 3, 3, 3).
    """
    nq = F.shape[0]
    P = np.empty((nq, 3, 3))
    A = np.empty((nq, 9, 9)) if dim == 3 else np.zeros((nq, 9, 9))
    E = np.empty((9, 9))
    R = np.empty((9, 9))
    Tq = np.empty((9, 9))
    W = np.empty((9, 9))
    Fi = np.empty((3, 3))
    Pq = np.empty((3, 3))
    for q in range(nq):
        B, M, U, V, YB, YM = kin[q, 0], kin[q, 1], kin[q, 2], kin[q, 3], kin[q, 4], kin[q, 5]
        if dim == 3:
            for i in range(3):
                for j in range(3):
                    r = 3 * i + j
                    for k in range(3):
                        for L in range(3):
                            c = 3 * k + L
                            E[r, c] = 0.5 * (B[i, k] * M[L, j] + B[j, k] * M[L, i])
                            R[r, c] = 0.25 * (
                                U[i, k] * YM[L, j] - V[i, L] * YB[k, j]
                                + U[j, k] * YM[L, i] - V[j, L] * YB[k, i]
                            )  # fmt: skip
        else:  # plane strain: the columns kL, k, L < 2
            for i in range(3):
                for j in range(3):
                    r = 3 * i + j
                    for k in range(2):
                        for L in range(2):
                            c = 3 * k + L
                            E[r, c] = 0.5 * (B[i, k] * M[L, j] + B[j, k] * M[L, i])
                            R[r, c] = 0.25 * (
                                U[i, k] * YM[L, j] - V[i, L] * YB[k, j]
                                + U[j, k] * YM[L, i] - V[j, L] * YB[k, i]
                            )  # fmt: skip
        if dim == 3:
            _finish(q, F, sigma, T, E, R, Cinv, use_C, S, use_S, Tq, W, Fi, Pq, P, A)
        else:
            _finish_plane(q, F, sigma, T, E, R, Cinv, use_C, S, use_S, Tq, W, Fi, Pq, P, A)
    return P, A.reshape((nq, 3, 3, 3, 3))


@numba.njit(cache=True)
def small_tangent(T):  # noqa: ANN001, ANN201
    """A_ijkl = (T_ijkl + T_ijlk)/2: d sigma / d Grad u of the linearised update (sym Grad)."""
    nq = T.shape[0]
    A = np.empty((nq, 3, 3, 3, 3))
    for q in range(nq):
        for i in range(3):
            for j in range(3):
                for k in range(3):
                    for L in range(3):
                        A[q, i, j, k, L] = 0.5 * (T[q, i, j, k, L] + T[q, i, j, L, k])
    return A


#: The closed-form 3x3 inverse of the kernels, for the other compiled physics
#: (:mod:`~dolfinx_meshfree.physics._biot_jit`).
inv3 = _inv3
