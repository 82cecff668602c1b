"""Optional numba back end for RPIM and plain CSRBF: the local saddle systems, one per point.

Compiled twin of :func:`dolfinx_meshfree.meshfree.rbf.rpim_local` (thesis (1.167)-(1.173),
(1.180)), which stays the reference: the tests compare the two.  Per evaluation point, fused so
that no (nb, c, c) temporaries are formed:

1. the frozen local frame y = (x_I - x_c) / h_c and the RBF matrix B_IJ = B(||x_I - x_J|| / a)
   (a = h_c for compactly supported RBFs, 1 for global ones, as in ``rbf.py``);
2. the right-hand sides [B_I(x), dB_I/dx] (derivatives with the frame frozen) and
   [p(0), dp/dx(0)];
3. the null-space solution of the saddle system: P = Q [R1; 0] by Householder reflectors
   with LAPACK's conventions (``dgeqr2``: beta = -sign(alpha) ||x||), so Q2 spans the same
   null(P^T) *with the same basis* as ``np.linalg.qr(mode="complete")`` -- the 1-norm
   condition of Q2^T B Q2 depends on that basis, and it must equal the numpy path's for the
   SingularMomentError decisions to be identical.  Q^T B Q is formed by applying the k
   reflectors from both sides (Q is never formed); z = Q [R1^-T p; w],
   (Q2^T B Q2) w = Q2^T b - (Q2^T B Q1) R1^-T p;
4. cond = max(cond_1(R1)^2, cond_1(Q2^T B Q2)), or cond_1(B) without polynomial (CSRBF);
   inf (and zero inverse) where a pivot is exactly zero, as ``rbf.inverse_with_condition``.

numba is a declared dependency; this module is imported only when it is installed
(:func:`dolfinx_meshfree.meshfree.mls.use_jit`), and ``settings.backend="numpy"`` forces the
numpy path.  Compiled code is cached on disk by numba (``cache=True``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

__all__ = ["KERNEL_IDS", "kernel_parameters", "rbf_values", "rpim_core"]

Array = npt.NDArray[np.float64]

#: RBF kernels of :mod:`kernels_rbf` with a compiled twin here (every one of them).
KERNEL_IDS = {
    "wendland-c0": 0,
    "wendland-c2": 1,
    "wendland-c4": 2,
    "wendland-c6": 3,
    "buhmann": 4,
    "mq": 5,
    "imq": 6,
    "gaussian-rbf": 7,
    "tps": 8,
}


def kernel_parameters(
    name: str, wendland_dim: int, c: float, beta: float, b: float
) -> tuple[int, Array]:
    """Kernel id and parameter vector of RBF ``name`` for :func:`rpim_core`.

    Args:
        name: One of :data:`KERNEL_IDS`.
        wendland_dim: Dimension giving the Wendland exponent l = floor(d/2) + s + 1
            (``settings.wendland_dim or d``, as ``kernels_rbf.get_kernel``).
        c: MQ / IMQ shape parameter.
        beta: MQ / IMQ / TPS exponent.
        b: Gaussian RBF factor.

    Returns:
        (kid, par): par = [l] (Wendland), [c, beta] (MQ, IMQ), [b] (Gaussian),
        [beta, even, sign] (TPS, (1.176)); padded to length 3.
    """
    kid = KERNEL_IDS[name]
    par = np.zeros(3)
    if kid <= 3:
        par[0] = wendland_dim // 2 + kid + 1  # kernels_rbf.wendland_l(s = kid, dim)
    elif name in ("mq", "imq"):
        par[:2] = c, beta
    elif name == "gaussian-rbf":
        par[0] = b
    elif name == "tps":
        even = float(beta).is_integer() and int(beta) % 2 == 0
        sign = (-1.0) ** (1 + int(beta) // 2) if even else (-1.0) ** math.ceil(beta / 2.0)
        par[:] = beta, float(even), sign
    return kid, par


@numba.njit(cache=True)
def _ipow(t, n):  # noqa: ANN001, ANN202
    """t**n by repeated squaring (the multiplication order of ``kernels_rbf._ipow``)."""
    out = 1.0
    base = t
    while n:
        if n & 1:
            out = out * base
        n >>= 1
        if n:
            base = base * base
    return out


@numba.njit(cache=True)
def _rbf(kid, r, par):  # noqa: ANN001, ANN202
    """(B, dB/dr) of kernel ``kid`` (see KERNEL_IDS), thesis (1.174)-(1.194), kernels_rbf.py."""
    if kid <= 3:  # Wendland B_{l,s}, s = kid, (1.186)-(1.193)
        if r >= 1.0:  # the formulas give exactly 0 at r = min(r, 1) = 1
            return 0.0, 0.0
        t = 1.0 - r
        l = int(par[0])  # noqa: E741
        if kid == 0:
            tl1 = _ipow(t, l - 1)
            if l > 1:
                return tl1 * t, -l * tl1
            return tl1 * t, -1.0 if r < 1.0 else 0.0
        tl = _ipow(t, l)
        if kid == 1:
            return tl * t * ((l + 1) * r + 1.0), -(l + 1) * (l + 2) * r * tl
        p1 = (l + 1) * r + 1.0
        p2 = 1.0 + (l + 2) * r + (l * l + 4 * l + 3) * r * r / 3.0
        if kid == 2:
            tl1 = tl * t
            return tl1 * t * p2, -(l + 3) * (l + 4) / 3.0 * r * tl1 * p1
        p3 = 1.0 + r * (
            (l + 3)
            + r * ((2 * l * l + 12 * l + 15) / 5.0 + r * (l**3 + 9 * l * l + 23 * l + 15) / 15.0)
        )
        tl2 = tl * t * t
        return tl2 * t * p3, -(l + 5) * (l + 6) / 5.0 * r * tl2 * p2
    if kid == 4:  # Buhmann (1.194)
        r = min(r, 1.0)
        logr = np.log(r) if r > 0.0 else 0.0
        r2 = r * r
        r3 = r2 * r
        r4 = r2 * r2
        b = 1.0 / 6.0 - 2.0 * r2 + 16.0 / 3.0 * r3 - 3.5 * r4 + 2.0 * r4 * logr
        return b, -4.0 * r + 16.0 * r2 - 12.0 * r3 + 8.0 * r3 * logr
    if kid == 5:  # MQ (1.175)
        q = r * r + par[0] * par[0]
        return q ** (0.5 * par[1]), par[1] * r * q ** (0.5 * par[1] - 1.0)
    if kid == 6:  # IMQ (1.175)
        q = r * r + par[0] * par[0]
        return q ** (-0.5 * par[1]), -par[1] * r * q ** (-0.5 * par[1] - 1.0)
    if kid == 7:  # Gaussian (1.174)
        e = np.exp(-par[0] * r * r)
        return e, -2.0 * par[0] * r * e
    beta, sign = par[0], par[2]  # TPS / polyharmonic (1.176)
    if par[1] > 0.0:
        logr = np.log(r) if r > 0.0 else 0.0
        return sign * r**beta * logr, sign * r ** (beta - 1.0) * (beta * logr + 1.0)
    if beta == 1.0:
        return sign * r, sign
    return sign * r**beta, sign * beta * r ** (beta - 1.0)


@numba.njit(cache=True)
def _rbf_many(kid, par, r, n, tl, out):  # noqa: ANN001, ANN202
    """out[:n] = B(r[:n]), values only, with the arithmetic of :func:`_rbf`.

    Array-at-a-time with the kernel switch outside the loops, so that the Wendland loops
    vectorise; ``r`` is clamped in place, ``tl`` is workspace (length >= n).
    """
    if kid > 3:  # global RBFs and Buhmann: pow / exp / log per entry anyway
        for i in range(n):
            out[i] = _rbf(kid, r[i], par)[0]
        return
    l = int(par[0])  # noqa: E741
    for i in range(n):
        r[i] = min(r[i], 1.0)
        out[i] = 1.0 - r[i]
        tl[i] = 1.0
    e = l - 1 if kid == 0 else l  # tl = t**e by the repeated squaring of _ipow (base: out)
    while e:
        if e & 1:
            for i in range(n):
                tl[i] *= out[i]
        e >>= 1
        if e:
            for i in range(n):
                out[i] *= out[i]
    if kid == 0:  # (1.186)
        for i in range(n):
            out[i] = tl[i] * (1.0 - r[i])
    elif kid == 1:  # (1.187)
        for i in range(n):
            out[i] = tl[i] * (1.0 - r[i]) * ((l + 1) * r[i] + 1.0)
    elif kid == 2:  # (1.188)
        for i in range(n):
            t, ri = 1.0 - r[i], r[i]
            p2 = 1.0 + (l + 2) * ri + (l * l + 4 * l + 3) * ri * ri / 3.0
            out[i] = tl[i] * t * t * p2
    else:  # (1.189)
        for i in range(n):
            t, ri = 1.0 - r[i], r[i]
            p3 = 1.0 + ri * (
                (l + 3)
                + ri
                * ((2 * l * l + 12 * l + 15) / 5.0 + ri * (l**3 + 9 * l * l + 23 * l + 15) / 15.0)
            )
            out[i] = tl[i] * t * t * t * p3


@numba.njit(cache=True)
def _inverse(A, n, Ainv, perm):  # noqa: ANN001, ANN202
    """Ainv[:n, :n] = A[:n, :n]^-1 by in-place Gauss-Jordan with partial pivoting.

    ``perm`` (>= n ints) is workspace.  Returns the 1-norm condition ||A||_1 ||A^-1||_1
    (unscaled, as ``rbf.inverse_with_condition``); inf and a zero inverse where a pivot is
    exactly zero (LAPACK's singular case) or the result is not finite.
    """
    norm_a = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            Ainv[i, j] = A[i, j]
            col += abs(A[i, j])
        norm_a = max(norm_a, col)
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(Ainv[r, c]) > abs(Ainv[piv, c]):
                piv = r
        perm[c] = piv
        if Ainv[piv, c] == 0.0:
            for a in range(n):
                for b in range(n):
                    Ainv[a, b] = 0.0
            return np.inf
        if piv != c:
            for j in range(n):
                Ainv[c, j], Ainv[piv, j] = Ainv[piv, j], Ainv[c, j]
        inv_p = 1.0 / Ainv[c, c]
        Ainv[c, c] = 1.0
        for j in range(n):
            Ainv[c, j] *= inv_p
        for r in range(n):
            if r != c:
                f = Ainv[r, c]
                if f != 0.0:
                    Ainv[r, c] = 0.0
                    for j in range(n):
                        Ainv[r, j] -= f * Ainv[c, j]
    for c in range(n - 1, -1, -1):  # (P A)^-1 = A^-1 P^T: undo the row swaps on the columns
        piv = perm[c]
        if piv != c:
            for i in range(n):
                Ainv[i, c], Ainv[i, piv] = Ainv[i, piv], Ainv[i, c]
    norm_x = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(Ainv[i, j])
        norm_x = max(norm_x, col)
    cond = norm_a * norm_x
    if not np.isfinite(cond):
        for a in range(n):
            for b in range(n):
                Ainv[a, b] = 0.0
        return np.inf
    return cond


@numba.njit(cache=True)
def _definite_inverse(A, n, Ainv, L, W):  # noqa: ANN001, ANN202
    """Ainv[:n, :n] = A[:n, :n]^-1 for a symmetric definite A (either sign), by Cholesky.

    Half the work of :func:`_inverse` and no pivoting: L L^T = s A (s = sign of A[0, 0]),
    W = L^-1, A^-1 = s W^T W.  ``L``, ``W`` are workspace.  Returns the 1-norm condition
    ||A||_1 ||A^-1||_1, or -1 if s A is not numerically positive definite (the caller then
    uses :func:`_inverse`, which decides singularity as LAPACK's LU does).
    """
    s = 1.0 if A[0, 0] > 0.0 else -1.0
    for j in range(n):
        acc = s * A[j, j]
        for t in range(j):
            acc -= L[j, t] * L[j, t]
        if not acc > 0.0:
            return -1.0
        ljj = np.sqrt(acc)
        L[j, j] = ljj
        inv = 1.0 / ljj
        for i in range(j + 1, n):
            acc = s * A[i, j]
            for t in range(j):
                acc -= L[i, t] * L[j, t]
            L[i, j] = acc * inv
    for i in range(n):  # W = L^-1 (lower triangular), row by row
        W[i, i] = 1.0 / L[i, i]
        for j in range(i):
            acc = 0.0
            for t in range(j, i):
                acc -= L[i, t] * W[t, j]
            W[i, j] = acc * W[i, i]
    for a in range(n):  # A^-1 = s W^T W; row a of W^T W = sum_{t >= a} W[t, a] W[t, :]
        for b in range(a + 1):
            acc = 0.0
            for t in range(a, n):
                acc += W[t, a] * W[t, b]
            Ainv[a, b] = s * acc
            Ainv[b, a] = s * acc
    norm_a = 0.0
    norm_x = 0.0
    for j in range(n):
        ca = 0.0
        cx = 0.0
        for i in range(n):
            ca += abs(A[i, j])
            cx += abs(Ainv[i, j])
        norm_a = max(norm_a, ca)
        norm_x = max(norm_x, cx)
    cond = norm_a * norm_x
    return cond if np.isfinite(cond) else -1.0


@numba.njit(cache=True)
def _householder(V, c, k, tau, R):  # noqa: ANN001, ANN202
    """QR of P[:c, :k] = V[:k, :c]^T in place, LAPACK ``dgeqr2`` conventions (dlarfg).

    On return V[j, :c] is the full reflector v_j (zeros before j, 1 at j), H_j = I - tau_j
    v_j v_j^T, Q = H_0 H_1 ... H_{k-1}, and R[:k, :k] = R1 (upper triangular).  The
    transposed storage keeps every loop contiguous.
    """
    for j in range(k):
        alpha = V[j, j]
        xnorm = 0.0
        for i in range(j + 1, c):
            xnorm += V[j, i] * V[j, i]
        xnorm = np.sqrt(xnorm)
        if xnorm == 0.0:  # dlarfg: H = I
            tau[j] = 0.0
            beta = alpha
        else:
            beta = -math.copysign(math.hypot(alpha, xnorm), alpha)
            tau[j] = (beta - alpha) / beta
            s = 1.0 / (alpha - beta)
            for i in range(j + 1, c):
                V[j, i] *= s
        V[j, j] = 1.0
        for i in range(j):
            V[j, i] = 0.0
        for i in range(k):
            R[j, i] = 0.0
        R[j, j] = beta
        for col in range(j + 1, k):  # apply H_j to the remaining columns
            w = 0.0
            for i in range(j, c):
                w += V[j, i] * V[col, i]
            w *= tau[j]
            for i in range(j, c):
                V[col, i] -= w * V[j, i]
            R[j, col] = V[col, j]


@numba.njit(cache=True)
def _reflect_vectors(v, tau, c, X, nvec):  # noqa: ANN001, ANN202
    """X[col, :c] <- H X[col, :c] for col < nvec: vectors stored as rows (contiguous)."""
    if tau == 0.0:
        return
    for col in range(nvec):
        w = 0.0
        for i in range(c):
            w += v[i] * X[col, i]
        w *= tau
        for i in range(c):
            X[col, i] -= w * v[i]


@numba.njit(cache=True)
def _reflect_both(v, tau, c, X, p):  # noqa: ANN001, ANN202
    """X[:c, :c] <- H X H for symmetric X, H = I - tau v v^T (p: workspace, length >= c).

    H X H = X - v w^T - w v^T with p = tau X v, w = p - (tau / 2)(v^T p) v: one product and a
    symmetric rank-2 update instead of two one-sided reflections.
    """
    if tau == 0.0:
        return
    vp = 0.0
    for a in range(c):
        acc = 0.0
        for i in range(c):
            acc += X[a, i] * v[i]
        p[a] = tau * acc
        vp += v[a] * p[a]
    half = 0.5 * tau * vp
    for a in range(c):
        p[a] -= half * v[a]
    for a in range(c):
        va, pa = v[a], p[a]
        for b in range(c):
            X[a, b] -= va * p[b] + pa * v[b]


@numba.njit(cache=True)
def _rpim(points, nodes, index, mask, h, compact, kid, par, exps, phi, dphi, cond):  # noqa: ANN001, ANN202, C901
    nb, m = index.shape
    d = points.shape[1]
    k = exps.shape[0]
    k1 = max(k, 1)
    nr = 1 + d  # right-hand sides: value and d derivatives
    # [p(0), h dp/dx(0)] in the frame y = (x - x_c)/h: which monomial is 1, which is y_j
    p0 = np.zeros((nr, k1))
    for t in range(k):
        e_sum = 0
        for j in range(d):
            e_sum += exps[t, j]
        if e_sum == 0:
            p0[0, t] = 1.0
        elif e_sum == 1:
            for j in range(d):
                if exps[t, j] == 1:
                    p0[1 + j, t] = 1.0
    slot = np.empty(m, np.int64)
    Dt = np.empty((d, m))  # x_I - x, one row per axis
    Yt = np.empty((d, m))  # frozen local frame
    sq = np.empty(m)
    Bm = np.empty((m, m))
    rhs = np.empty((nr, m))  # [B_I(x); dB_I/dx_j], one row per right-hand side
    Z = np.empty((nr, m))  # solution z, rows as rhs
    V = np.empty((k1, m))  # P^T, then the reflectors
    tau = np.empty(k1)
    R = np.zeros((k1, k1))
    Rinv = np.empty((k1, k1))
    u = np.empty((nr, k1))
    A = np.empty((m, m))
    Ainv = np.empty((m, m))
    L = np.empty((m, m))
    W = np.empty((m, m))
    perm = np.empty(m, np.int64)
    work = np.empty(m)
    npmax = m * (m - 1) // 2 + 1
    rp = np.empty(npmax)  # pair radii, kernel values, workspace
    bp = np.empty(npmax)
    tp = np.empty(npmax)
    b0 = _rbf(kid, 0.0, par)[0]
    for q in range(nb):
        c = 0
        for a in range(m):
            if mask[q, a]:
                slot[c] = a
                c += 1
        if c == 0 or c < k:  # no node, or G singular (fewer nodes than polynomial terms)
            cond[q] = np.inf
            continue
        hq = h[q]
        aq = hq if compact else 1.0
        scale = hq / aq
        for i in range(c):
            node = index[q, slot[i]]
            for j in range(d):
                Dt[j, i] = nodes[node, j] - points[q, j]
                Yt[j, i] = Dt[j, i] / hq
        for i in range(c):
            sq[i] = 0.0
        for j in range(d):
            for i in range(c):
                sq[i] += Yt[j, i] * Yt[j, i]
        npair = 0  # B_IJ = B(||x_I - x_J|| / a), J < I, via the Gram form of rbf.py
        for i in range(c):
            for jj in range(i):
                work[jj] = sq[i] + sq[jj]
            for jj in range(i):
                dot = 0.0
                for j in range(d):
                    dot += Yt[j, i] * Yt[j, jj]
                rp[npair + jj] = np.sqrt(max(work[jj] - 2.0 * dot, 0.0)) * scale
            npair += i
        _rbf_many(kid, par, rp, npair, tp, bp)
        npair = 0
        for i in range(c):
            for jj in range(i):
                Bm[i, jj] = bp[npair + jj]
                Bm[jj, i] = bp[npair + jj]
            Bm[i, i] = b0
            npair += i
        for i in range(c):  # [B_I(x), dB_I/dx], frame frozen
            dist = np.sqrt(sq[i]) * hq
            bv, dbv = _rbf(kid, dist / aq, par)
            fac = -dbv / (aq * dist) if dist > 0.0 else 0.0
            rhs[0, i] = bv
            for j in range(d):
                rhs[1 + j, i] = fac * Dt[j, i]
        if k == 0:  # plain CSRBF: B z = rhs, z = B^-T rhs as rbf.py
            cq = _definite_inverse(Bm, c, Ainv, L, W)
            if cq < 0.0:
                cq = _inverse(Bm, c, Ainv, perm)
            for col in range(nr):
                for i in range(c):
                    acc = 0.0
                    for jj in range(c):
                        acc += Ainv[jj, i] * rhs[col, jj]
                    Z[col, i] = acc
        else:
            for t in range(k):  # P_It = p_t(y_I), thesis (1.4), stored transposed
                for i in range(c):
                    V[t, i] = 1.0
                for j in range(d):
                    for _ in range(exps[t, j]):
                        for i in range(c):
                            V[t, i] *= Yt[j, i]
            _householder(V, c, k, tau, R)
            cr = _inverse(R, k, Rinv, perm)
            cq = cr * cr
            inv_h = 1.0 / hq
            for col in range(nr):  # u = R1^-T [p(0), dp/dx(0)]
                f = 1.0 if col == 0 else inv_h
                for i in range(k):
                    acc = 0.0
                    for t in range(k):
                        acc += Rinv[t, i] * p0[col, t]
                    u[col, i] = acc * f
            for col in range(nr):
                for i in range(c):
                    Z[col, i] = u[col, i] if i < k else 0.0
            if c > k:
                for t in range(k):  # Q^T B Q = H_{k-1} .. H_0 B H_0 .. H_{k-1}, in place
                    _reflect_both(V[t], tau[t], c, Bm, work)
                for t in range(k):  # rhs <- Q^T rhs
                    _reflect_vectors(V[t], tau[t], c, rhs, nr)
                n2 = c - k
                for col in range(nr):  # t2 = Q2^T b - (Q2^T B Q1) u, stored in rhs[:, k:]
                    for t in range(k):
                        f = u[col, t]
                        for i in range(n2):
                            rhs[col, k + i] -= Bm[k + i, t] * f
                for i in range(n2):  # A2 = Q2^T B Q2, moved to the top-left corner of A
                    for j in range(n2):
                        A[i, j] = Bm[k + i, k + j]
                ca = _definite_inverse(A, n2, Ainv, L, W)
                if ca < 0.0:
                    ca = _inverse(A, n2, Ainv, perm)
                cq = max(cq, ca)
                for col in range(nr):  # w = A2^-1 t2 into Z[:, k:]
                    for i in range(n2):
                        acc = 0.0
                        for j in range(n2):
                            acc += Ainv[i, j] * rhs[col, k + j]
                        Z[col, k + i] = acc
            for t in range(k - 1, -1, -1):  # z = Q [u; w] = H_0 (H_1 (... H_{k-1} [u; w]))
                _reflect_vectors(V[t], tau[t], c, Z, nr)
        cond[q] = cq
        for i in range(c):
            phi[q, slot[i]] = Z[0, i]
            for j in range(d):
                dphi[q, slot[i], j] = Z[1 + j, i]


def rpim_core(
    points: Array,
    nodes: Array,
    index: npt.NDArray[np.int64],
    mask: npt.NDArray[np.bool_],
    h: Array,
    compact: bool,
    kid: int,
    par: Array,
    exps: npt.NDArray[np.int64],
) -> tuple[Array, Array, Array]:
    """Local RPIM (1.167)-(1.173) / CSRBF (1.180) shape functions, compiled.

    Args:
        points: Evaluation points, shape (nb, d).
        nodes: Nodes, shape (N, d).
        index: Neighbour node indices, shape (nb, m) (any value in unused slots).
        mask: True in used slots, shape (nb, m).
        h: Frame scale of each point (``rbf.point_scale``), shape (nb,).
        compact: True: B of distance / h (CSRBF); False: of the distance (GSRBF).
        kid: Kernel id (:data:`KERNEL_IDS`).
        par: Its parameters (:func:`kernel_parameters`).
        exps: Exponents of the appended monomials (``rbf.pascal_exponents``), shape (k, d);
            k = 0 gives plain CSRBF interpolation.

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,), exactly as ``rbf.rpim_local``.
    """
    nb, m = index.shape
    d = points.shape[1]
    phi, dphi, cond = np.zeros((nb, m)), np.zeros((nb, m, d)), np.empty(nb)
    cc = np.ascontiguousarray
    _rpim(
        cc(points, dtype=float),
        cc(nodes, dtype=float),
        cc(index, dtype=np.int64),
        cc(mask, dtype=np.bool_),
        cc(h, dtype=float),
        bool(compact),
        int(kid),
        cc(par, dtype=float),
        cc(np.asarray(exps, dtype=np.int64).reshape(-1, d)),
        phi,
        dphi,
        cond,
    )
    return phi, dphi, cond


@numba.njit(cache=True)
def _rbf_array(kid, r, par, b, db):  # noqa: ANN001, ANN202
    for i in range(r.shape[0]):
        b[i], db[i] = _rbf(kid, r[i], par)


def rbf_values(kid: int, r: Array, par: Array) -> tuple[Array, Array]:
    """The compiled kernel at radii ``r`` (1D): (B, dB/dr), for tests against kernels_rbf."""
    r = np.ascontiguousarray(r, dtype=float)
    b, db = np.empty_like(r), np.empty_like(r)
    _rbf_array(int(kid), r, np.ascontiguousarray(par, dtype=float), b, db)
    return b, db
