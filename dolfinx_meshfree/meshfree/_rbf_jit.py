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
        r = min(r, 1.0)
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
def _inverse(A, n, Ainv, L):  # noqa: ANN001, ANN202
    """Ainv[:n, :n] = A[:n, :n]^-1 by Gauss-Jordan with partial pivoting; L is workspace.

    Returns the 1-norm condition ||A||_1 ||A^-1||_1 (unscaled, as
    ``rbf.inverse_with_condition``); inf and a zero inverse where a pivot is exactly zero or
    the result is not finite.
    """
    norm_a = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            L[i, j] = A[i, j]
            Ainv[i, j] = 1.0 if i == j else 0.0
            col += abs(A[i, j])
        norm_a = max(norm_a, col)
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(L[r, c]) > abs(L[piv, c]):
                piv = r
        if L[piv, c] == 0.0:
            for a in range(n):
                for b in range(n):
                    Ainv[a, b] = 0.0
            return np.inf
        if piv != c:
            for j in range(n):
                L[c, j], L[piv, j] = L[piv, j], L[c, j]
                Ainv[c, j], Ainv[piv, j] = Ainv[piv, j], Ainv[c, j]
        inv_p = 1.0 / L[c, c]
        for j in range(n):
            L[c, j] *= inv_p
            Ainv[c, j] *= inv_p
        for r in range(n):
            if r != c:
                f = L[r, c]
                if f != 0.0:
                    for j in range(c, n):
                        L[r, j] -= f * L[c, j]
                    for j in range(n):
                        Ainv[r, j] -= f * Ainv[c, j]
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
def _householder(P, c, k, tau):  # noqa: ANN001, ANN202
    """In place QR of P[:c, :k] (LAPACK dgeqr2): R in the upper triangle, reflectors below.

    H_j = I - tau_j v_j v_j^T, v_j = (0, .., 0, 1, P[j+1:c, j]); Q = H_0 H_1 ... H_{k-1}.
    """
    for j in range(k):
        alpha = P[j, j]
        xnorm = 0.0
        for i in range(j + 1, c):
            xnorm += P[i, j] * P[i, j]
        xnorm = np.sqrt(xnorm)
        if xnorm == 0.0:  # dlarfg: H = I
            tau[j] = 0.0
            continue
        beta = -math.copysign(math.hypot(alpha, xnorm), alpha)
        tau[j] = (beta - alpha) / beta
        s = 1.0 / (alpha - beta)
        for i in range(j + 1, c):
            P[i, j] *= s
        P[j, j] = beta
        for col in range(j + 1, k):  # apply H_j to the remaining columns
            w = P[j, col]
            for i in range(j + 1, c):
                w += P[i, j] * P[i, col]
            w *= tau[j]
            P[j, col] -= w
            for i in range(j + 1, c):
                P[i, col] -= w * P[i, j]


@numba.njit(cache=True)
def _reflect_rows(P, j, tau, c, X, ncol):  # noqa: ANN001, ANN202
    """X[:c, :ncol] <- H_j X (H_j symmetric, so also H_j^T X)."""
    if tau == 0.0:
        return
    for col in range(ncol):
        w = X[j, col]
        for i in range(j + 1, c):
            w += P[i, j] * X[i, col]
        w *= tau
        X[j, col] -= w
        for i in range(j + 1, c):
            X[i, col] -= w * P[i, j]


@numba.njit(cache=True)
def _reflect_cols(P, j, tau, c, X):  # noqa: ANN001, ANN202
    """X[:c, :c] <- X H_j."""
    if tau == 0.0:
        return
    for row in range(c):
        w = X[row, j]
        for i in range(j + 1, c):
            w += X[row, i] * P[i, j]
        w *= tau
        X[row, j] -= w
        for i in range(j + 1, c):
            X[row, i] -= w * P[i, j]


@numba.njit(cache=True)
def _rpim(points, nodes, index, mask, h, compact, kid, par, exps, phi, dphi, cond):  # noqa: ANN001, ANN202, C901
    nb, m = index.shape
    d = points.shape[1]
    k = exps.shape[0]
    nr = 1 + d  # right-hand sides: value and d derivatives
    slot = np.empty(m, np.int64)
    D = np.empty((m, d))  # x_I - x
    Y = np.empty((m, d))  # frozen local frame
    sq = np.empty(m)
    Bm = np.empty((m, m))
    rhs = np.empty((m, nr))
    P = np.empty((m, max(k, 1)))
    tau = np.empty(max(k, 1))
    R = np.zeros((max(k, 1), max(k, 1)))
    Rinv = np.empty((max(k, 1), max(k, 1)))
    u = np.empty((max(k, 1), nr))
    A = np.empty((m, m))
    Ainv = np.empty((m, m))
    L = np.empty((m, m))
    Z = np.empty((m, nr))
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
            s2 = 0.0
            for j in range(d):
                D[i, j] = nodes[node, j] - points[q, j]
                Y[i, j] = D[i, j] / hq
                s2 += Y[i, j] * Y[i, j]
            sq[i] = s2
        b0 = _rbf(kid, 0.0, par)[0]
        for i in range(c):  # B_IJ = B(||x_I - x_J|| / a), via the Gram form of rbf.py
            Bm[i, i] = b0
            for jj in range(i):
                dot = 0.0
                for j in range(d):
                    dot += Y[i, j] * Y[jj, j]
                g = max(sq[i] + sq[jj] - 2.0 * dot, 0.0)
                bij = _rbf(kid, np.sqrt(g) * scale, par)[0]
                Bm[i, jj] = bij
                Bm[jj, i] = bij
        for i in range(c):  # [B_I(x), dB_I/dx], frame frozen
            dist = np.sqrt(sq[i]) * hq
            bv, dbv = _rbf(kid, dist / aq, par)
            fac = -dbv / (aq * dist) if dist > 0.0 else 0.0
            rhs[i, 0] = bv
            for j in range(d):
                rhs[i, 1 + j] = fac * D[i, j]
        if k == 0:  # plain CSRBF: B z = rhs, z = B^-T rhs as rbf.py
            cq = _inverse(Bm, c, Ainv, L)
            for i in range(c):
                for col in range(nr):
                    acc = 0.0
                    for jj in range(c):
                        acc += Ainv[jj, i] * rhs[jj, col]
                    Z[i, col] = acc
        else:
            for i in range(c):  # P_Ij = p_j(y_I), thesis (1.4)
                for t in range(k):
                    v = 1.0
                    for j in range(d):
                        for _ in range(exps[t, j]):
                            v *= Y[i, j]
                    P[i, t] = v
            _householder(P, c, k, tau)
            for i in range(k):
                for j in range(k):
                    R[i, j] = P[i, j] if j >= i else 0.0
            cr = _inverse(R, k, Rinv, L)
            cq = cr * cr
            for i in range(k):  # u = R1^-T [p(0), dp/dx(0)] in the frame y = (x - x_c)/h
                for col in range(nr):
                    acc = 0.0
                    for t in range(k):
                        e_sum = 0
                        for j in range(d):
                            e_sum += exps[t, j]
                        if col == 0:
                            pt = 1.0 if e_sum == 0 else 0.0
                        else:
                            pt = 1.0 / hq if e_sum == 1 and exps[t, col - 1] == 1 else 0.0
                        acc += Rinv[t, i] * pt
                    u[i, col] = acc
            for i in range(c):
                for col in range(nr):
                    Z[i, col] = u[i, col] if i < k else 0.0
            if c > k:
                for i in range(c):
                    for j in range(c):
                        A[i, j] = Bm[i, j]
                for t in range(k):  # A = Q^T B Q
                    _reflect_rows(P, t, tau[t], c, A, c)
                for t in range(k):
                    _reflect_cols(P, t, tau[t], c, A)
                for t in range(k):  # rhs <- Q^T rhs (rhs is not needed afterwards)
                    _reflect_rows(P, t, tau[t], c, rhs, nr)
                n2 = c - k
                for i in range(n2):  # t2 = Q2^T b - (Q2^T B Q1) u, stored in Z[k:]
                    for col in range(nr):
                        acc = rhs[k + i, col]
                        for t in range(k):
                            acc -= A[k + i, t] * u[t, col]
                        Z[k + i, col] = acc
                for i in range(n2):  # A2 = Q2^T B Q2 moved to the top-left corner
                    for j in range(n2):
                        L[i, j] = A[k + i, k + j]
                for i in range(n2):
                    for j in range(n2):
                        A[i, j] = L[i, j]
                ca = _inverse(A, n2, Ainv, L)
                cq = max(cq, ca)
                for i in range(n2):  # w = A2^-1 t2, in place of t2 (rhs as scratch)
                    for col in range(nr):
                        acc = 0.0
                        for j in range(n2):
                            acc += Ainv[i, j] * Z[k + j, col]
                        rhs[i, col] = acc
                for i in range(n2):
                    for col in range(nr):
                        Z[k + i, col] = rhs[i, col]
            for t in range(k - 1, -1, -1):  # z = Q [u; w] = H_0 (H_1 (... H_{k-1} [u; w]))
                _reflect_rows(P, t, tau[t], c, Z, nr)
        cond[q] = cq
        for i in range(c):
            phi[q, slot[i]] = Z[i, 0]
            for j in range(d):
                dphi[q, slot[i], j] = Z[i, 1 + j]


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
