"""RKM family: SPH, RKPM, MLS/RK, RKI and the rest of the thesis's RK toolbox.

SPH (1.85)-(1.96), RKPM (1.97)-(1.102) with derivative reproduction (1.80)-(1.84), MLS/RK
(Tabl. 1.3), RKI (1.112)-(1.115), the modified 1D windows (1.108)-(1.111) and the Gosz-Liu
dilation window (1.103)-(1.107).

The multi-scale (wavelet) decomposition (1.116)-(1.121) of an RK approximation, which
evaluates the dispatcher at several scales, is in ``multiscale.py``.

RKPM nodal volumes: the thesis writes u^h = sum_I C_I W_I dV_I u_I with dV_I absorbed into the
nodal parameter (Tabl. 1.3: phi_I = C_I W_I); we use dV_I = 1 in both M and phi, for which the
discrete RKPM functions of a complete basis equal the EFGM ones.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.meshfree.kernels import Kernel, window
from dolfinx_meshfree.meshfree.mls import (
    basis,
    efgm,
    exponents,
    jacobi_basis,
    modified_weights,
    solve_moments,
    use_jit,
    weighted_moments,
    weights,
    window_kernel,
    window_peak,
)
from dolfinx_meshfree.meshfree.neighbors import Neighbors, find_neighbors, node_spacing

if TYPE_CHECKING:
    from dolfinx_meshfree.meshfree.settings import MeshfreeSettings

__all__ = [
    "METHODS",
    "corrected_moments",
    "derivative_coefficients",
    "derivative_matrices",
    "dilation_function_1d",
    "dilation_window_1d",
    "kernel_volume",
    "mlsrk",
    "modified_window_1d",
    "rki",
    "rkpm",
    "sph",
    "sph_volumes",
]

Array = npt.NDArray[np.float64]


def derivative_matrices(order: int, d: int) -> Array:
    """Differentiation matrices D (d, k, k) with d p(z) / d z_j = D[j] p(z).

    The complete basis is closed under differentiation: D[j][i, l] = e_ij where exponent
    l = exponent i - unit_j.
    """
    e = exponents(order, d)
    index = {tuple(row): i for i, row in enumerate(e)}
    D = np.zeros((d, len(e), len(e)))
    for i, row in enumerate(e):  # basis terms: a small fixed axis
        for j in range(d):
            if row[j]:
                lower = list(row)
                lower[j] -= 1
                D[j, i, index[tuple(lower)]] = row[j]
    return D


def corrected_moments(
    z: Array, w: Array, dw: Array, order: int, scale: Array | float = 1.0
) -> tuple[Array, Array, Array, Array]:
    """RKPM discrete moments M = sum_I p(z_I) p(z_I)^T W_I, z_I = (x - x_I)/scale, (1.89).

    With d p(z)/dx_j = D_j p(z) / scale (:func:`derivative_matrices`),
    M_{,j} = (D_j M + M D_j^T) / scale + sum_I W_{I,j} p p^T.

    Args:
        z: Shifted (and scaled) coordinates (x - x_I)/scale, shape (nb, m, d); 0 in padding.
        w: Weights (nb, m).
        dw: Their x-gradients (nb, m, d).
        order: Basis order.
        scale: Per-point constant scale, shape (nb,) or scalar (dz/dx = 1/scale).

    Returns:
        P (nb, m, k), D (nb | 1, d, k, k) = D_j / scale, M (nb, k, k), dM (nb, d, k, k).
    """
    P, _ = basis(z, order)
    s = np.asarray(scale, float)
    D = derivative_matrices(order, z.shape[-1])[None] / (s[:, None, None, None] if s.ndim else s)
    M, dMw = weighted_moments(P, w, dw)
    DM = np.matmul(D, M[:, None])  # (nb, d, k, k)
    dM = DM + DM.transpose(0, 1, 3, 2) + dMw
    return P, D, M, dM


def derivative_coefficients(
    Minv: Array, dM: Array, rhs: Array, drhs: Array | None = None
) -> tuple[Array, Array]:
    """Solve the block lower-triangular system (1.84) to first order by forward substitution.

    [[M, 0], [M_{,j}, M]] [b; b_{,j}] = [g; g_{,j}]  (Leibniz expansion of D(M b) = D g), so
    b = M^-1 g and b_{,j} = M^-1 (g_{,j} - M_{,j} b).  For RKPM g = p(0) and g_{,j} = 0 (the
    reproducing conditions (1.83) of the first derivatives).

    Args:
        Minv: Inverse moment matrices (nb, k, k).
        dM: Their derivatives M_{,j} (nb, d, k, k).
        rhs: g, (k,) or (nb, k).
        drhs: g_{,j}, (nb, d, k), or None for zero.

    Returns:
        b (nb, k) and db (nb, d, k).
    """
    b = Minv @ rhs if rhs.ndim == 1 else np.matmul(Minv, rhs[..., None])[..., 0]
    r = -np.matmul(dM, b[:, None, :, None])[..., 0]  # (nb, d, k)
    if drhs is not None:
        r = r + drhs
    return b, np.matmul(r, Minv.transpose(0, 2, 1))


def _rk_shape(P: Array, D: Array, w: Array, dw: Array, b: Array, db: Array) -> tuple[Array, Array]:
    """phi_I = C_I W_I with C_I = p^T(z_I) b and its gradient, (1.100)-(1.102).

    C_{I,j} = p^T(z_I) (D_j^T b + b_{,j}).
    """
    C = np.matmul(P, b[..., None])[..., 0]  # (nb, m)
    Dtb = np.matmul(b[:, None, None, :], D)[:, :, 0, :]  # (nb, d, k) = (D_j^T b)^T
    dC = np.matmul(P, (Dtb + db).transpose(0, 2, 1))  # (nb, m, d)
    return C * w, dC * w[..., None] + C[..., None] * dw


def _rkpm_general(points, nodes, nbr, radii, settings, scaled: bool):  # noqa: ANN001, ANN202
    if settings.interpolating or settings.singular_weights != "none":
        # Near a node the singular weights (1.43)/(1.44) make the moving-basis derivative
        # (1.101)-(1.102) cancel large basis-motion and weight-change terms (we measured
        # ~1e-7 relative errors at 1e-4 h from a node); the functions are identical to the
        # fixed-centre MLS ones for a complete basis, which stay accurate there.
        return efgm(points, nodes, nbr, radii, settings)
    w, dw = weights(points, nodes, nbr, radii, settings)
    z = np.where(nbr.mask[..., None], points[:, None, :] - nodes[nbr.safe_index], 0.0)
    scale: Array | float = 1.0
    if scaled:
        h = radii[nbr.safe_index]
        h = h.max(axis=-1) if h.ndim == 3 else h
        scale = np.where(nbr.mask, h, 0.0).max(axis=1)
        scale = np.where(scale > 0, scale, 1.0)
        z = z / scale[:, None, None]
    if use_jit(settings):
        from dolfinx_meshfree.meshfree import _jit

        exps = exponents(settings.basis_order, points.shape[1])
        D0 = derivative_matrices(settings.basis_order, points.shape[1])
        s = np.broadcast_to(np.asarray(scale, float), (points.shape[0],))
        return _jit.rk_core(z, exps, w, dw, D0, s)
    P, D, M, dM = corrected_moments(z, w, dw, settings.basis_order, scale)
    s, P, M, dM = jacobi_basis(P, M, dM)
    D = s[:, None, :, None] * D / s[:, None, None, :]  # d p^/dx = S D S^-1 p^
    Minv, cond = solve_moments(M)
    p0 = basis(np.zeros((1, points.shape[1])), settings.basis_order)[0][0]
    b, db = derivative_coefficients(Minv, dM, s * p0)
    phi, dphi = _rk_shape(P, D, w, dw, b, db)
    return phi, dphi, cond


def rkpm(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """RKPM: phi_I = p^T(x - x_I) M^-1(x) p(0) W_I(x), thesis (1.97)-(1.102).

    Derivatives by (1.101)-(1.102) with b_{,j} = -M^-1 M_{,j} b, i.e. the first-order block
    system (1.84) of the derivative reproducing conditions (1.83).  With singular weights
    (``interpolating`` or Laouar) the identical functions are evaluated in the fixed-centre
    MLS form instead, which keeps full accuracy next to the nodes.
    """
    return _rkpm_general(points, nodes, nbr, radii, settings, scaled=False)


def mlsrk(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """MLS/RK [LIU 97] (Tabl. 1.3): RKPM with the scaled basis p((x - x_I)/h).

    Deviation: the thesis suggests h = the support radius of phi_I; a node-dependent h breaks
    reproduction for order >= 1, so we use one h per evaluation point, the largest support
    radius among its neighbours (piecewise constant in x, so dh/dx = 0).
    """
    return _rkpm_general(points, nodes, nbr, radii, settings, scaled=True)


def kernel_volume(kernel: Kernel, d: int, rectangular: bool) -> float:
    """mu_0 = integral of W(||r||) over the unit support in R^d (r dimensionless).

    SPH needs windows of unit integral, W_h = W(r) / (mu_0 h^d) (1.66); computed with a
    400-point Gauss-Legendre rule on [0, 1] (exact to round-off for the piecewise cubics up to
    the knot at 1/2, 1e-8 otherwise).
    """
    t, wt = np.polynomial.legendre.leggauss(200)
    r = np.concatenate([(t + 1) / 4, (t + 3) / 4])  # [0, 1/2] and [1/2, 1]
    wr = np.concatenate([wt, wt]) / 4
    W = kernel(r)[0]
    if rectangular:
        return float(2.0 * np.sum(wr * W)) ** d
    surface = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}[d]
    return float(surface * np.sum(wr * W * r ** (d - 1)))


def _normalised_window(points, nodes, nbr, radii, kernel, d):  # noqa: ANN001, ANN202
    """Window of unit integral W_h = W / (mu_0 prod h), and its gradient."""
    w, dw = window(points, nodes, nbr, radii, kernel)
    h = radii[nbr.safe_index]
    vol = np.prod(h, axis=-1) if h.ndim == 3 else h**d
    mu0 = kernel_volume(kernel, d, radii.ndim == 2)
    return w / (mu0 * vol), dw / (mu0 * vol)[..., None]


def sph_volumes(
    nodes: Array, subset: npt.NDArray[np.int64], radii: Array, settings: MeshfreeSettings
) -> Array:
    """Nodal volumes dV_I of the nodes ``subset``: (1.86) in 1D, (1.87) otherwise.

    (1.86): dV_I = (x_{I+1} - x_{I-1}) / 2 (half-cells at the two ends);
    (1.87) [BON 00]: dV_I = 1 / sum_J W_J(x_I) with the unit-integral windows.
    ``settings.sph_volume`` = "auto" picks (1.86) in 1D and (1.87) otherwise.
    """
    d = nodes.shape[1]
    mode = settings.sph_volume
    if mode == "auto":
        mode = "trapezoid" if d == 1 else "shepard"
    if mode == "trapezoid":
        if d != 1:
            from dolfinx_meshfree.errors import InputError

            raise InputError("sph_volume=trapezoid (1.86) is 1D only; use shepard (1.87)")
        x = nodes[:, 0]
        order = np.argsort(x)
        xs = x[order]
        ext = np.concatenate(([xs[0]], xs, [xs[-1]]))
        vol = np.empty_like(x)
        vol[order] = 0.5 * (ext[2:] - ext[:-2])
        return vol[subset]
    kernel = window_kernel(settings, d)
    nb = find_neighbors(nodes, nodes[subset], radii)
    w, _ = _normalised_window(nodes[subset], nodes, nb, radii, kernel, d)
    return 1.0 / w.sum(axis=1)


def sph(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """SPH: u^h = sum_I W_I(x) dV_I u_I, so phi_I = W_I dV_I with unit-integral windows (1.85).

    Not a partition of unity near boundaries (M_00 ~ 1/2 at a 1D end, Fig. 1.18) and not
    interpolating.  Derivative: phi_{I,i} = W_{I,i} dV_I, the derivative in x of (1.85); the
    minus sign of the printed (1.96) belongs to the derivative in the particle coordinate.
    Condition: nan (no matrix).
    """
    d = points.shape[1]
    kernel = window_kernel(settings, d)
    w, dw = _normalised_window(points, nodes, nbr, radii, kernel, d)
    used = np.unique(nbr.index[nbr.mask])
    vol = np.zeros(nodes.shape[0])
    vol[used] = sph_volumes(nodes, used, radii, settings)
    dv = np.where(nbr.mask, vol[nbr.safe_index], 0.0)
    cond = np.where(nbr.count > 0, np.nan, np.inf)
    return w * dv, dw * dv[..., None], cond


def rki(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """RKI [CHE 03], thesis (1.112)-(1.115), M as in RKPM.

    phi_I = N_I + W_I p^T(x - x_I) M^-1 [p(0) - sum_J p(x - x_J) N_J].

    Primitive N_I (``rki_primitive``): "breitkopf" (the thesis's proposal, L3146): the modified
    weights (1.44) of the same window; "chen" (1.113): W_I / W(0) on a support of radius the
    distance to the nearest other node (so N_I(x_J) = delta_IJ; needs ``support`` >= 1).
    Interpolating (phi_I(x_K) = delta_IK) and consistent of order ``basis_order``.
    """
    d = points.shape[1]
    kernel = window_kernel(settings, d)
    w, dw = window(points, nodes, nbr, radii, kernel)
    w0 = window_peak(kernel, points.shape[1], radii.ndim == 2)
    if settings.rki_primitive == "chen":
        c1 = node_spacing(nodes, 1)
        # rectangular: the box of half-width c1 / sqrt(d) lies inside the ball of radius c1
        rN = c1 if radii.ndim == 1 else np.repeat(c1[:, None] / np.sqrt(d), d, axis=1)
        N, dN = window(points, nodes, nbr, np.minimum(rN, radii), kernel)
        N, dN = N / w0, dN / w0
    else:
        N, dN = modified_weights(w, dw, w0)
    z = np.where(nbr.mask[..., None], points[:, None, :] - nodes[nbr.safe_index], 0.0)
    P, D, M, dM = corrected_moments(z, w, dw, settings.basis_order)
    s, P, M, dM = jacobi_basis(P, M, dM)
    D = s[:, None, :, None] * D / s[:, None, None, :]
    Minv, cond = solve_moments(M)
    p0 = s * basis(np.zeros((1, d)), settings.basis_order)[0][0]
    PN = np.einsum("qmi,qm->qi", P, N)
    g = p0 - PN
    dg = -np.matmul(D, PN[:, None, :, None])[..., 0] - np.einsum("qmi,qmd->qdi", P, dN)
    c, dc = derivative_coefficients(Minv, dM, g, dg)
    enr, denr = _rk_shape(P, D, w, dw, c, dc)
    return N + enr, dN + denr, cond


def modified_window_1d(r: Array, kernel: Kernel, name: str, order: int) -> tuple[Array, Array]:
    """Liu's modified 1D windows W_bar = c(r) W reproducing {1..x^order}, (1.108)-(1.111).

    ``name`` "gauss" (base window exp(-4 r^2), implied by the coefficients, untruncated) or
    "spline2"; ``order`` 2 or 4.  The coefficients were re-derived from the moment conditions
    int r^(2k) W_bar = delta_k0 int W (Spline2 moments 1/2, 1/24, 3/320, 17/5376, 31/23040).

    Returns:
        (W_bar, dW_bar/dr) on the signed coordinate r in [-1, 1].
    """
    coef = {
        ("gauss", 2): (1.5, -4.0, 0.0),  # (1.108)
        ("gauss", 4): (15 / 8, -10.0, 8.0),  # (1.110)
        ("spline2", 2): (27 / 17, -120 / 17, 0.0),  # (1.109)
        ("spline2", 4): tuple(30 / 80347 * c for c in (5667.0, -57260.0, 95088.0)),  # (1.111)
    }[(name, order)]
    a = np.abs(r)
    W, dW = kernel(a)
    dW = dW * np.sign(r)
    c = coef[0] + coef[1] * r**2 + coef[2] * r**4
    dc = 2 * coef[1] * r + 4 * coef[2] * r**3
    return c * W, dc * W + c * dW


def dilation_function_1d(x: Array, knots: Array, values: Array) -> tuple[Array, Array]:
    """Dilation function h_I(x) = sum_K N_K(x) dh_K, thesis (1.103)-(1.104), 1D.

    N_K are the piecewise-linear Lagrange interpolants on the sorted abscissae ``knots``
    (constant extrapolation outside), so h_I follows given dilations ``values`` towards a
    boundary (Fig. 1.19).

    Returns:
        h (n,) and dh/dx (n,) at ``x``.
    """
    h = np.interp(x, knots, values)
    slope = np.diff(values) / np.diff(knots)
    cell = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, len(knots) - 2)
    inside = (x >= knots[0]) & (x <= knots[-1])
    return h, np.where(inside, slope[cell], 0.0)


def dilation_window_1d(
    x: Array, xI: float, h: Array, dh: Array, kernel: Kernel
) -> tuple[Array, Array]:
    """Gosz-Liu window with a dilation function h_I(x), thesis (1.105)-(1.107), 1D.

    W~_I(x) = E W(|s|), s = (x - x_I) / h_I(x), ds/dx = 1/h - (x - x_I) h'/h^2 (1.106), with
    E = 1 / integral W(|s|) dx over the support (the window has unit area; (1.107) as
    reconstructed normalises by the measure of s).  E is computed by quadrature on ``x``
    (trapezoid; pass a fine grid covering the support).

    Args:
        x: Sorted abscissae covering the support, shape (n,).
        xI: Node position.
        h: h_I(x) at ``x`` (from the (1.103)-(1.104) interpolation of dilations).
        dh: dh_I/dx at ``x``.
        kernel: r -> (W, dW/dr).

    Returns:
        (W~, dW~/dx) at ``x``.
    """
    s = (x - xI) / h
    ds = 1.0 / h - (x - xI) * dh / h**2
    W, dW = kernel(np.abs(s))
    E = 1.0 / np.trapezoid(W, x)
    return E * W, E * dW * np.sign(s) * ds


METHODS = {"sph": sph, "rkpm": rkpm, "mlsrk": mlsrk, "rki": rki}
