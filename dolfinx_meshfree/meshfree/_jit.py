"""Optional numba back end for the EFGM (fast derivatives) and RKPM/MLS-RK moment solves.

Same arithmetic as the numpy path of :mod:`mls` and :mod:`rk` (moments, Jacobi-scaled inverse
with its 1-norm condition, (1.58)-(1.62) resp. (1.100)-(1.102)), fused per point so that no
(nb, m, k, k) temporaries are formed.  The numpy path remains the reference: the tests compare
the two.  numba is a declared dependency; this module is imported only when it is installed
(:func:`dolfinx_meshfree.meshfree.mls.use_jit`), and ``settings.backend="numpy"`` forces the
numpy path.  Compiled code is cached on disk by numba (``cache=True``).
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

__all__ = ["WINDOW_IDS", "efgm_core", "radial_window", "rk_core"]

#: Window kernels of :mod:`kernels` with a compiled twin here (radial supports).
WINDOW_IDS = {
    "gauss1": 0,
    "gauss2": 1,
    "conic": 2,
    "sinusoidal": 3,
    "spline1": 4,
    "spline2": 5,
    "quartic": 6,
}

Array = npt.NDArray[np.float64]


@numba.njit(cache=True)
def _kernel(kid, r, k, c):  # noqa: ANN001, ANN202
    """(W, dW/dr) of window ``kid`` (see WINDOW_IDS), thesis (1.21)-(1.28); 0 for r >= 1."""
    if r >= 1.0:
        return 0.0, 0.0
    if kid == 0:  # gauss1, k, c
        s = (r / c) ** (2 * k)
        w = np.exp(-s)
        return w, -(2 * k / c) * (r / c) ** (2 * k - 1) * w
    if kid == 1:  # gauss2, k, gamma = c
        tail = np.exp(-(c ** (2 * k)))
        e = np.exp(-((c * r) ** (2 * k)))
        return (e - tail) / (1.0 - tail), -2 * k * c ** (2 * k) * r ** (2 * k - 1) * e / (
            1.0 - tail
        )
    if kid == 2:  # conic, k
        return 1.0 - r**k, -k * r ** (k - 1)
    if kid == 3:
        return 0.5 * (1.0 + np.cos(np.pi * r)), -0.5 * np.pi * np.sin(np.pi * r)
    if kid == 4:
        if r <= 0.5:
            return 1.0 - 6.0 * r * r + 6.0 * r**3, 6.0 * r * (3.0 * r - 2.0)
        return 2.0 * (1.0 - r) ** 3, -6.0 * (1.0 - r) ** 2
    if kid == 5:
        if r <= 0.5:
            return 2.0 / 3.0 - 4.0 * r * r + 4.0 * r**3, 12.0 * r * r - 8.0 * r
        return 4.0 / 3.0 * (1.0 - r) ** 3, -4.0 * (1.0 - r) ** 2
    return (1.0 - r) ** 3 * (1.0 + 3.0 * r), -12.0 * r * (1.0 - r) ** 2


@numba.njit(cache=True)
def _radial_window(points, nodes, index, radii, kid, k, c, w, dw):  # noqa: ANN001, ANN202
    nb, m = index.shape
    d = points.shape[1]
    for q in range(nb):
        for a in range(m):
            node = index[q, a]
            if node < 0:
                w[q, a] = 0.0
                for j in range(d):
                    dw[q, a, j] = 0.0
                continue
            h = radii[node]
            dist2 = 0.0
            for j in range(d):
                t = points[q, j] - nodes[node, j]
                dist2 += t * t
            r = np.sqrt(dist2) / h
            wv, dv = _kernel(kid, r, k, c)
            w[q, a] = wv
            fac = dv / (h * h * r) if r > 0.0 else 0.0
            for j in range(d):
                dw[q, a, j] = fac * (points[q, j] - nodes[node, j])


@numba.njit(cache=True)
def _scaled_inverse(M, Minv):  # noqa: ANN001, ANN202
    """Minv = M^-1 by Jacobi-scaled Gauss-Jordan; returns the scaled 1-norm condition."""
    k = M.shape[0]
    s = np.empty(k)
    for i in range(k):
        if not (M[i, i] > 0.0) or not np.isfinite(M[i, i]):
            for a in range(k):
                for b in range(k):
                    Minv[a, b] = 1.0 if a == b else 0.0
            return np.inf
        s[i] = 1.0 / np.sqrt(M[i, i])
    A = np.empty((k, k))
    X = np.zeros((k, k))
    norm_a = 0.0
    for j in range(k):
        col = 0.0
        for i in range(k):
            A[i, j] = s[i] * M[i, j] * s[j]
            col += abs(A[i, j])
        norm_a = max(norm_a, col)
        X[j, j] = 1.0
    for c in range(k):  # Gauss-Jordan with partial pivoting
        piv = c
        for r in range(c + 1, k):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if abs(A[piv, c]) <= 1e-300:
            for a in range(k):
                for b in range(k):
                    Minv[a, b] = 1.0 if a == b else 0.0
            return np.inf
        if piv != c:
            for j in range(k):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
                X[c, j], X[piv, j] = X[piv, j], X[c, j]
        inv_p = 1.0 / A[c, c]
        for j in range(k):
            A[c, j] *= inv_p
            X[c, j] *= inv_p
        for r in range(k):
            if r != c:
                f = A[r, c]
                if f != 0.0:
                    for j in range(k):
                        A[r, j] -= f * A[c, j]
                        X[r, j] -= f * X[c, j]
    norm_x = 0.0
    for j in range(k):
        col = 0.0
        for i in range(k):
            col += abs(X[i, j])
            Minv[i, j] = s[i] * X[i, j] * s[j]
        norm_x = max(norm_x, col)
    c = norm_a * norm_x
    return c if np.isfinite(c) else np.inf


@numba.njit(cache=True)
def _fill_basis(y, q, e, P):  # noqa: ANN001, ANN202
    """P[a, i] = prod_j y[q, a, j] ** e[i, j] (monomials (1.4) of the point's neighbours)."""
    m, d = y.shape[1], y.shape[2]
    k = e.shape[0]
    for a in range(m):
        for i in range(k):
            v = 1.0
            for j in range(d):
                for _ in range(e[i, j]):
                    v *= y[q, a, j]
            P[a, i] = v


@numba.njit(cache=True)
def _jacobi_scale(P, w, q, sc):  # noqa: ANN001, ANN202
    """Rescale the basis columns, P[:, i] *= sc[i] = diag(M)_i^(-1/2) (see mls.jacobi_basis)."""
    m, k = P.shape
    for i in range(k):
        diag = 0.0
        for a in range(m):
            diag += w[q, a] * P[a, i] * P[a, i]
        sc[i] = 1.0 / np.sqrt(diag) if diag > 0.0 else 1.0
        for a in range(m):
            P[a, i] *= sc[i]


@numba.njit(cache=True)
def _moments(P, w, dw, q, M, dM):  # noqa: ANN001, ANN202
    m, k = P.shape[0], P.shape[1]
    d = dw.shape[2]
    M[:] = 0.0
    dM[:] = 0.0
    for a in range(m):
        wa = w[q, a]
        for i in range(k):
            for j in range(i, k):
                pp = P[a, i] * P[a, j]
                M[i, j] += wa * pp
                for l in range(d):  # noqa: E741
                    dM[l, i, j] += dw[q, a, l] * pp
    for i in range(k):
        for j in range(i + 1, k):
            M[j, i] = M[i, j]
            for l in range(d):  # noqa: E741
                dM[l, j, i] = dM[l, i, j]


@numba.njit(cache=True)
def _efgm(y, e, w, dw, p0, dp0, phi, dphi, cond):  # noqa: ANN001, ANN202
    nb, m = w.shape
    k = e.shape[0]
    d = dw.shape[2]
    P = np.empty((m, k))
    M = np.empty((k, k))
    dM = np.empty((d, k, k))
    Minv = np.empty((k, k))
    V = np.empty(k)
    Vd = np.empty((d, k))
    r = np.empty(k)
    sc = np.empty(k)
    for q in range(nb):
        _fill_basis(y, q, e, P)
        _jacobi_scale(P, w, q, sc)
        _moments(P, w, dw, q, M, dM)
        cond[q] = _scaled_inverse(M, Minv)
        for i in range(k):
            V[i] = 0.0
            for j in range(k):
                V[i] += Minv[i, j] * sc[j] * p0[j]
        for l in range(d):  # (1.61): M V_l = p_l - M_l V  # noqa: E741
            for i in range(k):
                r[i] = sc[i] * dp0[i, l]
                for j in range(k):
                    r[i] -= dM[l, i, j] * V[j]
            for i in range(k):
                Vd[l, i] = 0.0
                for j in range(k):
                    Vd[l, i] += Minv[i, j] * r[j]
        for a in range(m):  # (1.62)
            pv = 0.0
            for i in range(k):
                pv += P[a, i] * V[i]
            phi[q, a] = w[q, a] * pv
            for l in range(d):  # noqa: E741
                pvd = 0.0
                for i in range(k):
                    pvd += P[a, i] * Vd[l, i]
                dphi[q, a, l] = w[q, a] * pvd + dw[q, a, l] * pv


@numba.njit(cache=True)
def _rk(y, e, w, dw, D, scale, phi, dphi, cond):  # noqa: ANN001, ANN202
    nb, m = w.shape
    k = e.shape[0]
    d = dw.shape[2]
    P = np.empty((m, k))
    M = np.empty((k, k))
    dM = np.empty((d, k, k))
    Minv = np.empty((k, k))
    b = np.empty(k)
    g = np.empty((d, k))
    r = np.empty(k)
    sc = np.empty(k)
    for q in range(nb):
        _fill_basis(y, q, e, P)
        _jacobi_scale(P, w, q, sc)  # p^ = S p, so d p^/dx = (S D S^-1 / scale) p^
        _moments(P, w, dw, q, M, dM)
        inv_s = 1.0 / scale[q]
        for l in range(d):  # M_{,l} += (D^_l M + M D^_l^T) / scale  # noqa: E741
            for i in range(k):
                for j in range(k):
                    acc = 0.0
                    for t in range(k):
                        acc += sc[i] * D[l, i, t] / sc[t] * M[t, j]
                        acc += M[i, t] * sc[j] * D[l, j, t] / sc[t]
                    dM[l, i, j] += acc * inv_s
        cond[q] = _scaled_inverse(M, Minv)
        for i in range(k):
            b[i] = Minv[i, 0] * sc[0]  # b = M^-1 p^(0), p^(0) = s_0 e_1
        for l in range(d):  # noqa: E741 - g_l = D_l^T b / scale + b_{,l}
            for i in range(k):
                r[i] = 0.0
                for j in range(k):
                    r[i] -= dM[l, i, j] * b[j]
            for i in range(k):
                acc = 0.0
                for j in range(k):
                    acc += Minv[i, j] * r[j] + sc[j] * D[l, j, i] / sc[i] * b[j] * inv_s
                g[l, i] = acc
        for a in range(m):  # (1.100)-(1.102)
            C = 0.0
            for i in range(k):
                C += P[a, i] * b[i]
            phi[q, a] = C * w[q, a]
            for l in range(d):  # noqa: E741
                dC = 0.0
                for i in range(k):
                    dC += P[a, i] * g[l, i]
                dphi[q, a, l] = dC * w[q, a] + C * dw[q, a, l]


def efgm_core(
    y: Array, exps: npt.NDArray[np.int64], w: Array, dw: Array, p0: Array, dp0: Array
) -> tuple[Array, Array, Array]:
    """EFGM values and (1.58)-(1.62) derivatives.

    Args:
        y: x_I - x_q of the neighbours, (nb, m, d) (0 in padding).
        exps: Basis exponents (k, d) (:func:`mls.exponents`).
        w: Weights (nb, m).
        dw: Their gradients (nb, m, d).
        p0: p(0), (k,).
        dp0: Gradient of p at 0, (k, d).

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,).
    """
    nb, m = w.shape
    phi, dphi, cond = np.empty((nb, m)), np.empty((nb, m, dw.shape[2])), np.empty(nb)
    c = np.ascontiguousarray
    _efgm(c(y), c(exps, dtype=np.int64), c(w), c(dw), c(p0), c(dp0), phi, dphi, cond)
    return phi, dphi, cond


def rk_core(
    z: Array, exps: npt.NDArray[np.int64], w: Array, dw: Array, D: Array, scale: Array
) -> tuple[Array, Array, Array]:
    """RKPM / MLS-RK values and derivatives (1.100)-(1.102).

    Args:
        z: (x_q - x_I) / scale of the neighbours, (nb, m, d) (0 in padding).
        exps: Basis exponents (k, d).
        w: Weights (nb, m).
        dw: Their gradients (nb, m, d).
        D: Differentiation matrices (d, k, k) (:func:`rk.derivative_matrices`).
        scale: Per-point basis scale (nb,).

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,).
    """
    nb, m = w.shape
    phi, dphi, cond = np.empty((nb, m)), np.empty((nb, m, dw.shape[2])), np.empty(nb)
    c = np.ascontiguousarray
    _rk(c(z), c(exps, dtype=np.int64), c(w), c(dw), c(D), c(scale, dtype=float), phi, dphi, cond)
    return phi, dphi, cond


def radial_window(
    points: Array,
    nodes: Array,
    index: npt.NDArray[np.int64],
    radii: Array,
    name: str,
    k: float,
    c: float,
) -> tuple[Array, Array]:
    """Compiled twin of :func:`kernels.window` for radial supports.

    For the windows of :data:`WINDOW_IDS`; ``k``, ``c`` are the gauss/conic exponent and the
    gauss width parameter (c or gamma).
    """
    nb, m = index.shape
    w, dw = np.empty((nb, m)), np.empty((nb, m, points.shape[1]))
    cc = np.ascontiguousarray
    _radial_window(
        cc(points),
        cc(nodes),
        cc(index),
        cc(radii, dtype=float),
        WINDOW_IDS[name],
        float(k),
        float(c),
        w,
        dw,
    )
    return w, dw
