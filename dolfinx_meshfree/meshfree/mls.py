"""MLS family: Shepard (1.29), EFGM (1.14)-(1.18), DEM (1.57) and the weight modifications.

EFGM has full (1.54)-(1.56) or LU-fast (1.58)-(1.62) derivatives, DEM diffuse derivatives
(1.57); weights may be modified by Breitkopf (1.44, all nodes) or Laouar (1.43, boundary nodes).

Shared helpers used by the other method modules: the Pascal-ordered monomial basis
(:func:`exponents`, :func:`basis`), the batched moment solve (:func:`solve_moments`) and the
method weights (:func:`weights`).

Numerics (not in the thesis): EFGM is evaluated in coordinates centred at the evaluation point
x_q, held fixed while differentiating.  For a complete polynomial basis this is an affine
change of basis, so phi and its derivatives are exactly the thesis's; it only removes the
cancellation of p(x_I) with large coordinates.  Moment matrices are solved after a Jacobi
(diagonal) scaling, whose condition number is the reported diagnostic.
"""

from __future__ import annotations

import importlib.util
import itertools
from functools import cache
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshfree.kernels import (
    COMPACT_KERNELS,
    WINDOW_KERNELS,
    Kernel,
    get_kernel,
    window,
)
from dolfinx_meshfree.meshfree.neighbors import Neighbors

if TYPE_CHECKING:
    from dolfinx_meshfree.meshfree.settings import MeshfreeSettings

__all__ = [
    "METHODS",
    "basis",
    "boundary_nodes",
    "dem",
    "efgm",
    "exponents",
    "jacobi_basis",
    "laouar_weights",
    "linear_closed_form",
    "modified_weights",
    "moment_terms",
    "shepard",
    "solve_moments",
    "use_jit",
    "weighted_moments",
    "weights",
    "window_kernel",
    "window_peak",
]

Array = npt.NDArray[np.float64]

#: Floor of 1 - W (Breitkopf) and of r^power (Laouar): keeps nodes finite (a ~ 1e100 there).
_TINY = 1e-100


@cache
def exponents(order: int, d: int) -> npt.NDArray[np.int64]:
    """Monomial exponents of the complete basis of ``order`` in d variables, shape (k, d).

    Pascal-triangle order (1.4): by total degree, then decreasing power of x: 1, x, y, x^2,
    xy, y^2, ...  In 1D the terms are x^(i-1) (the thesis's x^i is an off-by-one).
    k = (order+1)(order+2)/2 in 2D, (order+1)(order+2)(order+3)/6 in 3D.
    """
    rows = [
        e
        for deg in range(order + 1)
        for e in sorted(
            (e for e in itertools.product(range(deg + 1), repeat=d) if sum(e) == deg),
            reverse=True,
        )
    ]
    out = np.array(rows, dtype=np.int64).reshape(-1, d)
    out.flags.writeable = False
    return out


def basis(y: Array, order: int) -> tuple[Array, Array]:
    """Monomials p(y) and their gradients, (1.4).

    Args:
        y: Coordinates, shape (..., d).
        order: Basis order m~ (0, 1, 2, ...).

    Returns:
        p (..., k) and dp (..., k, d) with dp[..., i, j] = d p_i / d y_j.
    """
    d = y.shape[-1]
    e = exponents(order, d)
    k = e.shape[0]
    lead = y.shape[:-1]
    # powers[j][n] = y_j^n, built by multiplication (loops over d <= 3 and n <= order)
    one = np.ones(lead)
    powers = [[one] for _ in range(d)]
    for j in range(d):
        for _ in range(order):
            powers[j].append(powers[j][-1] * y[..., j])
    p = np.empty(lead + (k,))
    dp = np.zeros(lead + (k, d))
    for i, ei in enumerate(e):  # basis terms: a small fixed axis (k <= 35)
        nz = [j for j in range(d) if ei[j]]
        term = one
        for j in nz:
            term = term * powers[j][ei[j]]
        p[..., i] = term
        for j in nz:
            g = ei[j] * powers[j][ei[j] - 1]
            for other in nz:
                if other != j:
                    g = g * powers[other][ei[other]]
            dp[..., i, j] = g
    return p, dp


def jacobi_basis(P: Array, M: Array, dM: Array) -> tuple[Array, Array, Array, Array]:
    """Rescale the basis per point, p^ = S p with S = diag(M)^(-1/2) held fixed in x.

    A constant (in x) rescaling of a complete basis leaves the shape functions and their
    derivatives unchanged; it makes M^ = S M S unit-diagonal, so the derivative products
    (M^-1 M_{,i} M^-1 ...) no longer cancel large numbers (near-singular weights, e.g. (1.44)
    close to a node, otherwise lose ~ eps * cond digits).

    Returns:
        s (nb, k), P^ (nb, m, k), M^ (nb, k, k), M^_{,i} (nb, d, k, k).
    """
    diag = np.einsum("qii->qi", M)
    s = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))
    return (
        s,
        P * s[:, None, :],
        s[:, :, None] * M * s[:, None, :],
        s[:, None, :, None] * dM * s[:, None, None, :],
    )


def solve_moments(M: Array) -> tuple[Array, Array]:
    """Batched inverse of moment matrices with Jacobi scaling, and the condition estimate.

    With s = diag(M)^(-1/2), M^-1 = S (S M S)^-1 S; the reported condition is the 1-norm
    condition of S M S, which ignores the scale of the basis terms but not degenerate node
    layouts.  Singular matrices (zero pivot or a zero diagonal) get condition inf and an
    identity inverse; the caller (the dispatcher) raises on them.

    Args:
        M: Moment matrices, shape (nb, k, k), symmetric positive semi-definite.

    Returns:
        Minv (nb, k, k) and cond (nb,).
    """
    diag = np.einsum("qii->qi", M)
    ok = np.all(diag > 0, axis=1) & np.all(np.isfinite(M), axis=(1, 2))
    s = np.where(ok[:, None], 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0)), 1.0)
    Ms = s[:, :, None] * M * s[:, None, :]
    eye = np.eye(M.shape[1])
    Ms[~ok] = eye
    try:
        inv = np.linalg.inv(Ms)
    except np.linalg.LinAlgError:
        sv = np.linalg.svd(Ms, compute_uv=False)
        sing = sv[:, -1] <= 1e-15 * sv[:, 0]
        ok &= ~sing
        Ms[sing] = eye
        inv = np.linalg.inv(Ms)
    cond = np.abs(Ms).sum(axis=1).max(axis=1) * np.abs(inv).sum(axis=1).max(axis=1)
    cond = np.where(ok & np.isfinite(cond), cond, np.inf)
    return s[:, :, None] * inv * s[:, None, :], cond


def boundary_nodes(nodes: Array, tol: float = 1e-9) -> npt.NDArray[np.bool_]:
    """Nodes on the boundary of the node set's convex hull, shape (N,) bool.

    The thesis's domains are convex (L954), so these are the boundary nodes.
    """
    n, d = nodes.shape
    span = float(np.ptp(nodes, axis=0).max()) or 1.0
    if d == 1:
        x = nodes[:, 0]
        return (np.abs(x - x.min()) <= tol * span) | (np.abs(x - x.max()) <= tol * span)
    eq = ConvexHull(nodes).equations  # (nf, d+1): n.x + c <= 0 inside
    dist = nodes @ eq[:, :-1].T + eq[:, -1]
    return dist.max(axis=1) >= -tol * span


def modified_weights(w: Array, dw: Array, w0: float) -> tuple[Array, Array]:
    """Breitkopf modified (interpolating) weights, thesis (1.44).

    W~_I = a_I / sum_J a_J with a_I = W_I / (1 - W_I) and W normalised to W(0) = 1 (the
    thesis needs W(0) = 1; Spline2 has 2/3, so we divide by ``w0``).  1 - W is floored at 1e-100
    so that at a node a_J ~ 1e100 and W~ = delta_IJ to round-off.  Properties (1.45):
    0 <= W~ <= 1, sum W~ = 1, W~_I(x_J) = delta_IJ.

    Args:
        w: Weights (nb, m), zero in padded slots.
        dw: Gradients (nb, m, d).
        w0: W(0) of the kernel.

    Returns:
        (W~ (nb, m), dW~ (nb, m, d)).
    """
    wn, dwn = w / w0, dw / w0
    g = np.maximum(1.0 - wn, _TINY)
    a = wn / g
    da = dwn / (g * g)[..., None]
    S = a.sum(axis=1)
    dS = da.sum(axis=1)
    # d(a_I / S) = (da_I sum_{K!=I} a_K - a_I sum_{K!=I} da_K) / S^2, with the leave-one-out
    # sums of the dominant slot (the node x is close to) summed directly: S - a_J and
    # dS - da_J would cancel catastrophically near x_J (error ~ eps / r^2).
    dom = np.arange(a.shape[1])[None, :] == np.argmax(a, axis=1)[:, None]
    rest_a = np.where(dom, np.where(dom, 0.0, a).sum(axis=1)[:, None], S[:, None] - a)
    rest_da = np.where(
        dom[..., None],
        np.where(dom[..., None], 0.0, da).sum(axis=1)[:, None, :],
        dS[:, None, :] - da,
    )
    wt = a / S[:, None]
    dwt = (da * rest_a[..., None] - a[..., None] * rest_da) / (S * S)[:, None, None]
    return wt, dwt


def laouar_weights(
    w: Array,
    dw: Array,
    delta: Array,
    h: Array,
    on_boundary: npt.NDArray[np.bool_],
    power: float,
) -> tuple[Array, Array]:
    """Laouar singular weights on boundary nodes, thesis (1.43): W~_I = W_I / r^power.

    The extracted (1.43) reads W / ||x - x_I|| (power 1, [R?]); power 1 leaves a kink at the
    node, so we default to power 2 (Lancaster-Salkauskas) and use the normalised distance
    r = ||(x - x_I) / h_I||, which only rescales W~_I by a constant.  r^power is floored at
    1e-100, so at the node the weight dominates and phi_I(x_I) = 1 to round-off (the thesis
    sets phi_I(x_I) directly, L1778).

    Args:
        w: Weights (nb, m).
        dw: Their gradients (nb, m, d).
        delta: x - x_I, shape (nb, m, d).
        h: Radii of the neighbours, (nb, m) or (nb, m, d).
        on_boundary: Boundary flag of each slot, (nb, m).
        power: Exponent.

    Returns:
        Modified (w, dw).
    """
    hh = h[..., None] if h.ndim == delta.ndim - 1 else h
    u = delta / hh
    r = np.linalg.norm(u, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        dr = np.where(r[..., None] > 0, u / hh / np.where(r > 0, r, 1.0)[..., None], 0.0)
    rp = np.maximum(r**power, _TINY)
    ws = w / rp
    dws = dw / rp[..., None] - (power * w * r ** (power - 1) / (rp * rp))[..., None] * dr
    return np.where(on_boundary, ws, w), np.where(on_boundary[..., None], dws, dw)


def window_peak(kernel: Kernel, d: int, rectangular: bool) -> float:
    """The window's value at its node, W(0) (radial) or W(0)^d (tensor product (1.8)).

    This is the normalisation the modified weights (1.44) and Chen's primitive (1.113) need.
    """
    w0 = float(kernel(np.zeros(1))[0][0])
    return w0**d if rectangular else w0


def window_kernel(settings: MeshfreeSettings, dim: int) -> Kernel:
    """The settings' kernel as an MLS/RKM window; InputError for a global RBF (no support)."""
    if settings.kernel not in COMPACT_KERNELS:
        raise InputError(
            f"kernel {settings.kernel!r} has no compact support and cannot be the window of "
            f"method {settings.method!r}; choose one of {', '.join(COMPACT_KERNELS)}"
        )
    return get_kernel(settings.kernel, settings, dim)


def weights(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array]:
    """Method weights W_I(x_q) and gradients: (w (nb, m), dw (nb, m, d)).

    The kernel window, then the optional Laouar (1.43) and Breitkopf (1.44) modifications.
    """
    kernel = window_kernel(settings, points.shape[1])
    if radii.ndim == 1 and settings.kernel in WINDOW_KERNELS and use_jit(settings):
        from dolfinx_meshfree.meshfree import _jit

        k, c = {
            "gauss1": (settings.gauss_k, settings.gauss_c),
            "gauss2": (settings.gauss_k, settings.gauss_gamma),
            "conic": (settings.conic_k, 0.0),
        }.get(settings.kernel, (0, 0.0))
        w, dw = _jit.radial_window(points, nodes, nbr.index, radii, settings.kernel, k, c)
    else:
        w, dw = window(points, nodes, nbr, radii, kernel)
    if settings.singular_weights == "laouar":
        idx = nbr.safe_index
        on_b = boundary_nodes(nodes)[idx] & nbr.mask
        delta = points[:, None, :] - nodes[idx]
        w, dw = laouar_weights(w, dw, delta, radii[idx], on_b, settings.laouar_power)
    if settings.interpolating:
        w0 = window_peak(kernel, points.shape[1], radii.ndim == 2)
        w, dw = modified_weights(w, dw, w0)
    return w, dw


def use_jit(settings: MeshfreeSettings) -> bool:
    """Use the numba back end (:mod:`_jit`) for this evaluation?"""
    have = importlib.util.find_spec("numba") is not None
    if settings.backend == "numba" and not have:
        raise InputError("backend=numba but numba is not installed; use backend=numpy")
    return settings.backend == "numba" or (settings.backend == "auto" and have)


def moment_terms(
    points: Array, nodes: Array, nbr: Neighbors, w: Array, dw: Array, order: int
) -> tuple[Array, Array, Array, Array, Array]:
    """EFGM building blocks in coordinates centred at x_q: P_I = p(x_I - x_q), thesis (1.14).

    Returns:
        P (nb, m, k), M (nb, k, k), dM (nb, d, k, k) = M_{,i}, p0 (k,) = p(0), dp0 (k, d).
    """
    d = points.shape[1]
    y = np.where(nbr.mask[..., None], nodes[nbr.safe_index] - points[:, None, :], 0.0)
    P, _ = basis(y, order)
    M, dM = weighted_moments(P, w, dw)
    p0, dp0 = basis(np.zeros((1, d)), order)
    return P, M, dM, p0[0], dp0[0]


def weighted_moments(P: Array, w: Array, dw: Array) -> tuple[Array, Array]:
    """M = sum_I W_I P_I P_I^T (nb, k, k) and M_{,j} = sum_I W_{I,j} P_I P_I^T (nb, d, k, k).

    One batched matmul of the stacked weights [w; dw] (nb, 1+d, m) with the outer products
    P_I P_I^T (nb, m, k*k) (the fastest of the numpy formulations we timed).
    """
    nb, m, k = P.shape
    PP = (P[..., :, None] * P[..., None, :]).reshape(nb, m, k * k)
    stacked = np.concatenate([w[:, None, :], dw.transpose(0, 2, 1)], axis=1)
    A = np.matmul(stacked, PP).reshape(nb, -1, k, k)
    return A[:, 0], A[:, 1:]


def efgm(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """EFGM shape functions phi_I = p^T M^-1 b_I, b_I = W_I p(x_I), thesis (1.15)-(1.18).

    Derivatives: ``settings.derivatives == "full"``: (1.54)-(1.56) with
    d(M^-1) = -M^-1 M_{,i} M^-1; ``"fast"``: Belytschko's technique (1.58)-(1.62),
    M V = p, M V_{,i} = p_{,i} - M_{,i} V, phi_{I,i} = V_{,i}^T b_I + V^T b_{I,i}, reusing the
    factorisation of M (here its batched inverse).  Both give the same numbers.  The fast
    mode runs in the numba back end (:mod:`_jit`) unless ``backend="numpy"``.
    """
    w, dw = weights(points, nodes, nbr, radii, settings)
    if settings.derivatives == "fast" and use_jit(settings):
        d = points.shape[1]
        y = np.where(nbr.mask[..., None], nodes[nbr.safe_index] - points[:, None, :], 0.0)
        p0, dp0 = basis(np.zeros((1, d)), settings.basis_order)
        from dolfinx_meshfree.meshfree import _jit

        exps = exponents(settings.basis_order, d)
        return _jit.efgm_core(y, exps, w, dw, p0[0], dp0[0])
    P, M, dM, p0, dp0 = moment_terms(points, nodes, nbr, w, dw, settings.basis_order)
    s, P, M, dM = jacobi_basis(P, M, dM)
    p0, dp0 = s * p0, s[..., None] * dp0  # (nb, k), (nb, k, d)
    Minv, cond = solve_moments(M)
    b = w[..., None] * P  # (nb, m, k)
    V = np.matmul(Minv, p0[..., None])[..., 0]  # (nb, k)
    PV = np.matmul(P, V[..., None])  # (nb, m, 1) = p(x_I)^T V
    phi = w * PV[..., 0]
    if settings.derivatives == "fast":
        rhs = dp0.transpose(0, 2, 1) - np.matmul(dM, V[:, None, :, None])[..., 0]  # (1.61)
        Vd = np.matmul(rhs, Minv.transpose(0, 2, 1))  # rows: M^-1 rhs_i
        dphi = np.matmul(b, Vd.transpose(0, 2, 1)) + dw * PV  # (1.62)
    else:
        dMinv = -np.einsum("qij,qdjk,qkl->qdil", Minv, dM, Minv)  # (1.56)
        dphi = (
            np.einsum("qid,qij,qmj->qmd", dp0, Minv, b)  # p_{,i}^T M^-1 b_I
            + np.einsum("qi,qdij,qmj->qmd", p0, dMinv, b)  # p^T (M^-1)_{,i} b_I
            + dw * PV  # p^T M^-1 b_{I,i}, b_{I,i} = W_{I,i} p(x_I)
        )  # (1.54)
    return phi, dphi, cond


def dem(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """DEM: EFGM values with diffuse derivatives phi_{I,i} ~ p_{,i}^T M^-1 b_I, thesis (1.57).

    The diffuse derivatives are not the derivatives of phi (Aubert [AUB 97]: stiffness errors);
    they do satisfy sum_I phi_{I,i} p(x_I) = p_{,i}(x) exactly.
    """
    w, dw = weights(points, nodes, nbr, radii, settings)
    P, M, dM, p0, dp0 = moment_terms(points, nodes, nbr, w, dw, settings.basis_order)
    s, P, M, _ = jacobi_basis(P, M, dM)
    Minv, cond = solve_moments(M)
    b = w[..., None] * P
    phi = np.einsum("qmi,qi->qm", b, np.matmul(Minv, (s * p0)[..., None])[..., 0])
    dphi = np.einsum("qid,qij,qmj->qmd", s[..., None] * dp0, Minv, b)
    return phi, dphi, cond


def shepard(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """Shepard functions phi_I = W_I / sum_J W_J, thesis (1.29) (MLS with a constant basis).

    Zero-order consistent only; with ``interpolating`` the weights (1.44) make them
    interpolating.  Condition is nan except inf where no weight is positive.
    """
    w, dw = weights(points, nodes, nbr, radii, settings)
    S = w.sum(axis=1)
    dS = dw.sum(axis=1)
    good = S > 0
    Sg = np.where(good, S, 1.0)
    phi = w / Sg[:, None]
    dphi = dw / Sg[:, None, None] - phi[..., None] * (dS / Sg[:, None])[:, None, :]
    cond = np.where(good, np.nan, np.inf)
    return phi, dphi, cond


def _theta(*rows: Array) -> Array:
    """Theta_n(a, b, ...) = det[[1, x_a], [1, x_b], ...] = det[x_b - x_a, x_c - x_a, ...]."""
    return np.linalg.det(np.stack([r - rows[0] for r in rows[1:]], axis=-2))


def linear_closed_form(points: Array, nodes: Array, nbr: Neighbors, w: Array) -> Array:
    """Breitkopf et al. closed-form linear MLS functions, thesis (1.30)-(1.37).

    By Cauchy-Binet, with k = d + 1 and Theta the (d+1)-point determinant (twice / six times
    the signed simplex measure),

        phi_I = W_I / D * sum_{J<K<..} W_J W_K .. Theta(x_J, x_K, .., x_I) Theta(x_J, x_K, .., x)
        D = det M = sum_{I<J<K<..} W_I W_J W_K .. Theta(x_I, x_J, x_K, ..)^2.

    1D is (1.30)-(1.31), 2D (1.32)-(1.34).  3D: the extracted Theta_3 (1.37) has all "+"
    signs and is not a determinant; we use the 4x4 determinant (digest pitfall 17).  The sums
    are written over all ordered tuples (dividing by the number of orderings), vectorised as
    (nb, m^d) tensors: a test oracle, O(m^(d+1)) per point.

    Args:
        points: Evaluation points (nb, d).
        nodes: Nodes (N, d).
        nbr: Padded neighbours (nb, m).
        w: Weights (nb, m).

    Returns:
        phi (nb, m).
    """
    d = points.shape[1]
    X = nodes[nbr.safe_index]  # (nb, m, d)
    x = points[:, None, :]
    m = X.shape[1]
    fact = float(np.prod(np.arange(1, d + 1)))
    # index tuples J, K, .. (d of them) broadcast over axes 1..d; node I on axis d+1
    Xs = [X.reshape((-1,) + (1,) * a + (m,) + (1,) * (d - a) + (d,)) for a in range(d + 1)]
    Ws = [w.reshape((-1,) + (1,) * a + (m,) + (1,) * (d - a)) for a in range(d + 1)]
    tup_w = np.prod(np.broadcast_arrays(*Ws[:d]), axis=0)  # (nb, m.., 1)
    th_I = _theta(*np.broadcast_arrays(*Xs))  # Theta(x_J, .., x_I): (nb, m, .., m)
    xx = x.reshape((-1,) + (1,) * (d + 1) + (d,))
    th_x = _theta(*np.broadcast_arrays(*Xs[:d], xx))  # Theta(x_J, .., x): (nb, m.., 1)
    num = np.sum(tup_w * th_I * th_x, axis=tuple(range(1, d + 1))) / fact  # (nb, m)
    D = np.sum(tup_w * Ws[d] * th_I**2, axis=tuple(range(1, d + 2))) / (fact * (d + 1))
    return w * num / D[:, None]


METHODS = {"shepard": shepard, "efgm": efgm, "dem": dem}
