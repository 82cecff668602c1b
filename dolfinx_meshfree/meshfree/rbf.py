"""RBF shape functions: RPIM, plain CSRBF interpolation and MLS/RBF.

Thesis Ch. 1 section 1.7 and Tabl. 1.3-1.4:

* **RPIM** (1.165)-(1.173): u^h = sum_J alpha_J B_J(x) + sum_j beta_j p_j(x) with the moment
  constraints sum_J alpha_J p_j(x_J) = 0, i.e. G = [[B, P], [P^T, 0]] and
  phi_I(x) = sum_J B_J(x) [G^-1]_JI + sum_j p_j(x) [G^-1]_(N+j)I.
  **Deviation:** the thesis writes G over all N nodes (dense G^-1 even for CSRBF).  Here G is
  built *locally* per evaluation point from its neighbour list, so the global operators stay
  sparse (this is Liu's RPIM; the functions are discontinuous where the neighbour set changes,
  as PIM's are).
* **CSRBF** ("RBF" in Tabl. 1.4, (1.180)): phi_I(x) = sum_J B_J(x) [B^-1]_JI, local as above,
  i.e. RPIM without polynomial.  Interpolating, *not* a partition of unity.
* **MLS/RBF** (Fasshauer, (1.181)-(1.184)): RKPM with a CSRBF window W_I = B(||x-x_I||/h_I).
* **Multilevel CSRBF** (Tabl. 1.2): ``multiscale.multilevel_csrbf_fit`` / ``_eval`` (they
  evaluate the dispatcher at several levels, so they live above it).

Local frame: each evaluation point x_c is the origin of a frozen frame y = (x' - x_c) / h_c with
one scale h_c per point (the largest support radius among its neighbours).  Polynomial spaces
spanned by downward-closed monomial sets are translation and scaling invariant, so the shape
functions do not depend on the frame; derivatives are taken with the frame frozen.  The same
single scale is the RBF width of compactly supported kernels in RPIM/CSRBF (so B is symmetric and
positive definite); global RBFs use the absolute distance (kernels_rbf.py).

RPIM solves the saddle system by the null-space method (QR of P), so the partition of unity
and the polynomial reproduction hold to rounding even when B is badly conditioned (GSRBFs).

Each method returns ``(phi (nb, m), dphi (nb, m, d), cond (nb,))`` in neighbour-slot order;
``cond`` is the 1-norm condition number, in the scaled frame, of the matrix actually factorised
(np.inf if singular): RPIM max(cond(Q2^T B Q2), cond(R1)^2), CSRBF cond(B), MLS/RBF the
Jacobi-scaled M.  The dispatcher (api.py) raises SingularMomentError above ``max_condition``.
:func:`rpim_matrix_condition` gives the textbook cond(G) of (1.171) for stability studies.

RPIM and plain CSRBF run in a compiled twin of :func:`rpim_local` (``_rbf_jit.py``: the same
frame, kernels, null-space method and ``cond``) when numba is installed, unless
``backend="numpy"``; :func:`rpim_local` is the reference the tests compare it with.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshfree.kernels import window
from dolfinx_meshfree.meshfree.kernels_rbf import COMPACT_RBFS, RBF_KERNELS, get_kernel

if TYPE_CHECKING:
    from dolfinx_meshfree.meshfree.neighbors import Neighbors
    from dolfinx_meshfree.meshfree.settings import MeshfreeSettings

__all__ = [
    "METHODS",
    "csrbf",
    "inverse_with_condition",
    "mlsrbf",
    "monomial_gradients",
    "monomials",
    "pascal_exponents",
    "point_scale",
    "rpim",
    "rpim_local",
    "rpim_matrix_condition",
]

Array = npt.NDArray[np.float64]


# --------------------------------------------------------------------------- polynomial basis
def pascal_exponents(d: int, nterms: int) -> npt.NDArray[np.int64]:
    """The first ``nterms`` monomials of the Pascal triangle/tetrahedron, thesis (1.4).

    Ordered by degree, then x-power descending: 1, x, y, x^2, xy, y^2, ... (2D);
    1, x, y, z, x^2, xy, xz, y^2, yz, z^2, ... (3D).  Every prefix is downward closed, so its
    span is invariant under translation and scaling.

    Returns:
        Exponents, shape (nterms, d).
    """
    out: list[tuple[int, ...]] = []
    deg = 0
    while len(out) < nterms:
        if d == 1:
            out.append((deg,))
        elif d == 2:
            out.extend((deg - k, k) for k in range(deg + 1))
        else:
            out.extend(
                (a, b, deg - a - b) for a in range(deg, -1, -1) for b in range(deg - a, -1, -1)
            )
        deg += 1
    return np.array(out[:nterms], dtype=np.int64).reshape(nterms, d)


def complete_size(order: int, d: int) -> int:
    """Number of monomials of total degree <= order in d dimensions (0 for order < 0)."""
    if order < 0:
        return 0
    return {1: order + 1, 2: (order + 1) * (order + 2) // 2}.get(
        d, (order + 1) * (order + 2) * (order + 3) // 6
    )


def monomials(y: Array, exps: npt.NDArray[np.int64]) -> Array:
    """p_j(y) = prod_i y_i^exps[j, i]; y (..., d) -> (..., k)."""
    return np.prod(y[..., None, :] ** exps, axis=-1)


def monomial_gradients(y: Array, exps: npt.NDArray[np.int64]) -> Array:
    """Gradients d p_j / d y_i; y (..., d) -> (..., k, d)."""
    d = y.shape[-1]
    out = np.empty(y.shape[:-1] + (exps.shape[0], d))
    for i in range(d):  # d <= 3
        e = exps.copy()
        coef = e[:, i].astype(float)
        e[:, i] = np.maximum(e[:, i] - 1, 0)
        out[..., i] = coef * monomials(y, e)
    return out


def basis_at_origin(exps: npt.NDArray[np.int64], h: Array) -> Array:
    """[p(0), dp/dx_1(0), ..., dp/dx_d(0)] in the frame y = (x - x_c)/h: shape (nb, k, 1 + d)."""
    k, d = exps.shape
    out = np.zeros((h.shape[0], k, 1 + d))
    out[:, np.all(exps == 0, axis=1), 0] = 1.0
    for i in range(d):  # d <= 3
        unit = np.zeros(d, dtype=np.int64)
        unit[i] = 1
        out[:, np.all(exps == unit, axis=1), 1 + i] = 1.0 / h[:, None]
    return out


# --------------------------------------------------------------------------- batched algebra
def inverse_with_condition(a: Array) -> tuple[Array, Array]:
    """Batched inverse and 1-norm condition number of stacked square matrices.

    Args:
        a: Matrices, shape (nb, n, n).

    Returns:
        (inverse (nb, n, n), cond (nb,)); exactly singular matrices get cond = inf and a zero
        inverse (they are reported by the caller, never used silently).
    """
    nb = a.shape[0]
    if nb == 0:
        return np.zeros_like(a), np.zeros(0)
    try:
        inv = np.linalg.inv(a)
        bad = np.zeros(nb, dtype=bool)
    except np.linalg.LinAlgError:
        s = np.linalg.svd(a, compute_uv=False)
        bad = ~(s[:, -1] > 1e-300 * np.maximum(s[:, 0], 1e-300))
        safe = np.where(bad[:, None, None], np.eye(a.shape[1]), a)
        try:
            inv = np.linalg.inv(safe)
        except np.linalg.LinAlgError:  # LU breakdown on a numerically rank-deficient matrix
            bad |= s[:, -1] <= 1e-15 * s[:, 0]
            inv = np.linalg.pinv(np.where(bad[:, None, None], np.eye(a.shape[1]), a))
        inv[bad] = 0.0
    norm1 = np.abs(a).sum(axis=1).max(axis=-1)
    with np.errstate(over="ignore", invalid="ignore"):
        cond = norm1 * np.abs(inv).sum(axis=1).max(axis=-1)
    cond = np.where(bad | ~np.isfinite(cond), np.inf, cond)
    return inv, cond


def point_scale(radii: Array, nbr: Neighbors) -> Array:
    """One length per evaluation point: the largest support radius among its neighbours.

    Args:
        radii: (N,) radial or (N, d) rectangular (largest half-width used).
        nbr: Padded neighbours.

    Returns:
        h, shape (nb,); 1 where a point has no neighbour.
    """
    hn = radii if radii.ndim == 1 else radii.max(axis=1)
    h = np.where(nbr.mask, hn[nbr.safe_index], 0.0).max(axis=1, initial=0.0)
    return np.where(h > 0, h, 1.0)


def _rbf_kernel(settings: MeshfreeSettings, d: int):  # noqa: ANN202
    if settings.kernel not in RBF_KERNELS:
        raise InputError(
            f"kernel={settings.kernel!r} is not a radial basis function; for method "
            f"{settings.method!r} choose one of {', '.join(RBF_KERNELS)} (e.g. --set kernel=mq)"
        )
    return get_kernel(settings.kernel, settings, dim=d), settings.kernel in COMPACT_RBFS


# --------------------------------------------------------------------------- RPIM and CSRBF
def _rpim_dense(
    points: Array,
    xn: Array,
    h: Array,
    kernel,
    compact: bool,
    aug_order: int,  # noqa: ANN001
) -> tuple[Array, Array, Array]:
    """RPIM (1.167)-(1.173) for points that all have exactly c neighbours xn (nb, c, d)."""
    nb, c, d = xn.shape
    a = h if compact else np.ones(nb)
    delta = xn - points[:, None, :]  # x_I - x
    y = delta / h[:, None, None]  # O(1) local coordinates
    sq = np.einsum("qid,qid->qi", y, y)
    gram = np.maximum(sq[:, :, None] + sq[:, None, :] - 2.0 * (y @ np.swapaxes(y, 1, 2)), 0.0)
    gram[:, np.arange(c), np.arange(c)] = 0.0
    bmat, _ = kernel(np.sqrt(gram) * (h / a)[:, None, None])  # B_IJ = B(||x_I - x_J|| / a)
    dist = np.sqrt(sq) * h[:, None]
    b, db = kernel(dist / a[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        fac = np.where(dist > 0, -db / (a[:, None] * dist), 0.0)  # dB_I/dx = fac * delta
    rhs_b = np.concatenate([b[..., None], fac[..., None] * delta], axis=-1)  # (nb, c, 1 + d)
    exps = pascal_exponents(d, complete_size(aug_order, d))
    k = exps.shape[0]
    if k == 0:  # plain RBF interpolation, B z = rhs
        binv, cond = inverse_with_condition(bmat)
        z = np.einsum("qji,qjc->qic", binv, rhs_b)
        return z[..., 0], z[..., 1:], cond
    if c < k:  # fewer nodes than polynomial terms: G is singular
        return np.zeros((nb, c)), np.zeros((nb, c, d)), np.full(nb, np.inf)
    # Null-space solution of the saddle system G^T z = [b; p]: P^T z = p exactly (to rounding),
    # whatever the conditioning of B.  P = Q1 R1, Q2 spans null(P^T); z = Q1 R1^-T p + Q2 w,
    # (Q2^T B Q2) w = Q2^T (b - B Q1 R1^-T p).  Equal to (1.172)-(1.173) in exact arithmetic.
    q, r = np.linalg.qr(monomials(y, exps), mode="complete")  # P (nb, c, k)
    q1, q2 = q[..., :k], q[..., k:]
    rinv, cond_r = inverse_with_condition(r[:, :k, :])
    z = q1 @ np.einsum("qji,qjc->qic", rinv, basis_at_origin(exps, h))  # Q1 R1^-T p
    cond = cond_r**2
    if c > k:
        q2t = np.swapaxes(q2, 1, 2)
        ainv, cond_a = inverse_with_condition(q2t @ bmat @ q2)
        z = z + q2 @ (ainv @ (q2t @ (rhs_b - bmat @ z)))
        cond = np.maximum(cond, cond_a)
    return z[..., 0], z[..., 1:], cond


def rpim_local(
    points: Array,
    nodes: Array,
    nbr: Neighbors,
    radii: Array,
    kernel,  # noqa: ANN001 - r -> (B, dB/dr)
    compact: bool,
    aug_order: int,
) -> tuple[Array, Array, Array]:
    """Local RPIM shape functions, thesis (1.167)-(1.173), G built per evaluation point.

    The batch is split into groups of points with the same neighbour count (a handful of
    groups, each fully vectorised), so no matrix is padded.

    Args:
        points: Evaluation points, shape (nb, d).
        nodes: Nodes, shape (N, d).
        nbr: Padded neighbours, index (nb, m).
        radii: Support radii (N,) or (N, d); they give the frame scale and CSRBF width.
        kernel: r -> (B, dB/dr).
        compact: True: r = distance / h_c (CSRBF); False: r = distance (GSRBF).
        aug_order: Order of the complete polynomial appended (-1: none, i.e. plain CSRBF).

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,): the larger of cond(Q2^T B Q2), the matrix
        actually factorised, and cond(P^T P) (inf if P is rank-deficient).
    """
    nb, d = points.shape
    m = nbr.index.shape[1]
    h = point_scale(radii, nbr)
    slots = np.argsort(~nbr.mask, axis=1, kind="stable")  # used slots first
    count = nbr.count
    phi = np.zeros((nb, m))
    dphi = np.zeros((nb, m, d))
    cond = np.full(nb, np.inf)
    for c in np.unique(count[count > 0]):  # neighbour counts: a small set, not the points
        rows = np.flatnonzero(count == c)
        sl = slots[rows, :c]
        xn = nodes[nbr.index[rows[:, None], sl]]
        phi[rows[:, None], sl], dphi[rows[:, None], sl], cond[rows] = _rpim_dense(
            points[rows], xn, h[rows], kernel, compact, aug_order
        )
    return phi, dphi, cond


def _rpim_dispatch(
    points: Array,
    nodes: Array,
    nbr: Neighbors,
    radii: Array,
    settings: MeshfreeSettings,
    kernel,  # noqa: ANN001
    compact: bool,
    aug_order: int,
) -> tuple[Array, Array, Array]:
    """:func:`rpim_local`, or its compiled twin (``_rbf_jit.py``) unless ``backend="numpy"``."""
    from dolfinx_meshfree.meshfree.mls import use_jit  # the EFGM/RKPM back-end choice

    if not use_jit(settings):
        return rpim_local(points, nodes, nbr, radii, kernel, compact, aug_order)
    from dolfinx_meshfree.meshfree import _rbf_jit

    d = points.shape[1]
    kid, par = _rbf_jit.kernel_parameters(
        settings.kernel, settings.wendland_dim or d, settings.rbf_c, settings.rbf_beta,
        settings.rbf_b,
    )  # fmt: skip
    exps = pascal_exponents(d, complete_size(aug_order, d))
    h = point_scale(radii, nbr)
    return _rbf_jit.rpim_core(points, nodes, nbr.index, nbr.mask, h, compact, kid, par, exps)


def rpim(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """RPIM with a global or compactly supported RBF and local polynomial augmentation.

    Kernel ``settings.kernel`` (an RBF), augmentation order ``settings.rbf_augment``
    (-1: none; MQ beta=1 and TPS beta=1 need >= 0, TPS beta=2 needs >= 1).  With an augmentation
    order >= 0 the functions are a partition of unity and reproduce that polynomial order
    exactly; they are interpolating, phi_I(x_J) = delta_IJ, at the point's own neighbours.

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,).
    """
    kernel, compact = _rbf_kernel(settings, points.shape[1])
    aug = settings.rbf_augment
    return _rpim_dispatch(points, nodes, nbr, radii, settings, kernel, compact, aug)


def csrbf(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """Plain CSRBF interpolation phi_I = sum_J B_J(x) [B^-1]_JI, thesis (1.180), Tabl. 1.4.

    Requires a compactly supported kernel (wendland-*, buhmann).  Interpolating at the point's
    neighbours but **not** a partition of unity and with no polynomial reproduction (the thesis's
    "lower accuracy", L5325); the deficiency is measured in tests/meshfree/test_rbf_methods.py.

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,) of B.
    """
    kernel, compact = _rbf_kernel(settings, points.shape[1])
    if not compact:
        raise InputError(
            f"method 'csrbf' needs a compactly supported RBF, got kernel={settings.kernel!r}; "
            f"choose one of {', '.join(sorted(COMPACT_RBFS))}, or use method 'rpim'"
        )
    return _rpim_dispatch(points, nodes, nbr, radii, settings, kernel, True, -1)


# --------------------------------------------------------------------------- MLS/RBF
def _refined_solve(a: Array, inv: Array, b: Array) -> Array:
    """Solve a x = b for stacks: x = inv b plus one step of iterative refinement."""
    x = np.einsum("qij,qj->qi", inv, b)
    return x + np.einsum("qij,qj->qi", inv, b - np.einsum("qij,qj->qi", a, x))


def mlsrbf(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """MLS/RBF (Fasshauer [FAS 02]), thesis (1.181)-(1.184): RKPM with a CSRBF window.

    phi_I = W_I(x) p^T((x_I - x)/h) M^-1(x) p(0), M = sum_I W_I p p^T, W_I = B(r_I) with the
    node's own support (radial, or the tensor product (1.8) for rectangular supports), basis
    ``settings.basis_order``.  Derivatives by the LU identity (1.61)-(1.62) with the frame
    frozen.  Equal to RKPM (Tabl. 1.3) with the same window.

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,) of the Jacobi-scaled M.
    """
    d = points.shape[1]
    kernel, compact = _rbf_kernel(settings, d)
    if not compact:
        raise InputError(
            f"method 'mlsrbf' needs a compactly supported RBF window, got {settings.kernel!r}; "
            f"choose one of {', '.join(sorted(COMPACT_RBFS))}"
        )
    w, dw = window(points, nodes, nbr, radii, kernel)
    h = point_scale(radii, nbr)
    exps = pascal_exponents(d, complete_size(settings.basis_order, d))
    pm = monomials((nodes[nbr.safe_index] - points[:, None, :]) / h[:, None, None], exps)
    pm = pm * nbr.mask[..., None]
    # Jacobi scaling p_j -> D_j p_j (D = diag(M)^-1/2): the same span, so the same phi, but a
    # much better conditioned M for fast-decaying windows and quadratic bases.
    diag = np.einsum("qm,qmi->qi", w, pm * pm)
    jac = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))
    pm = pm * jac[:, None, :]
    mmat = np.einsum("qm,qmi,qmj->qij", w, pm, pm)
    minv, cond = inverse_with_condition(mmat)
    p0 = basis_at_origin(exps, h) * jac[..., None]  # (nb, k, 1 + d)
    v = _refined_solve(mmat, minv, p0[..., 0])
    phi = w * np.einsum("qmi,qi->qm", pm, v)
    dphi = np.empty(w.shape + (d,))
    for i in range(d):  # d <= 3: (1.61) M V_,i = p_,i - M_,i V ; (1.62)
        dm_v = np.einsum("qm,qmi,qmj,qj->qi", dw[..., i], pm, pm, v)
        vi = _refined_solve(mmat, minv, p0[..., 1 + i] - dm_v)
        dphi[..., i] = (
            w * np.einsum("qmi,qi->qm", pm, vi) + dw[..., i] * (pm @ v[..., None])[..., 0]
        )
    return phi, dphi, cond


def rpim_matrix_condition(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> Array:
    """2-norm condition number of the full local RPIM matrix G = [[B, P], [P^T, 0]] (1.171).

    For stability studies (the thesis's "ill-conditioned GSRBF matrices", L5319-5325): the
    methods report the condition of the matrix they actually factorise (see :func:`rpim_local`),
    this is the textbook G of each point, in the scaled local frame.  Not for hot paths (SVD).

    Returns:
        cond, shape (nb,); inf where G is singular.
    """
    kernel, compact = _rbf_kernel(settings, points.shape[1])
    d = points.shape[1]
    exps = pascal_exponents(d, complete_size(settings.rbf_augment, d))
    k = exps.shape[0]
    h = point_scale(radii, nbr)
    count = nbr.count
    slots = np.argsort(~nbr.mask, axis=1, kind="stable")
    cond = np.full(points.shape[0], np.inf)
    for c in np.unique(count[count > 0]):  # neighbour counts, not points
        rows = np.flatnonzero(count == c)
        xn = nodes[nbr.index[rows[:, None], slots[rows, :c]]]
        y = (xn - points[rows, None, :]) / h[rows, None, None]
        a = h[rows] if compact else np.ones(rows.size)
        pair = np.linalg.norm(y[:, :, None] - y[:, None], axis=-1) * (h[rows] / a)[:, None, None]
        g = np.zeros((rows.size, c + k, c + k))
        g[:, :c, :c] = kernel(pair)[0]
        if k:
            pm = monomials(y, exps)
            g[:, :c, c:] = pm
            g[:, c:, :c] = np.swapaxes(pm, 1, 2)
        with np.errstate(divide="ignore"):
            cond[rows] = np.linalg.cond(g)
    return np.where(np.isfinite(cond), cond, np.inf)


#: Methods of this module for the dispatcher (api.py).
METHODS = {"rpim": rpim, "csrbf": csrbf, "mlsrbf": mlsrbf}
