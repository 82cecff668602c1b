"""C-PUM: the corrected partition of unity of Krysl and Belytschko, and the thesis's any order.

Thesis Ch. 1 section 1.5, (1.141)-(1.157), Tabl. 1.5.  u^h = sum_I phi~_I(x) V_I(x) with

* phi~_I the *interpolating* Shepard functions built on Breitkopf's modified weights (1.44),
  W~_I = a_I / sum_J a_J, a_I = W_I / (1 - W_I) (W normalised to W(0) = 1);
* V_I(x) = u_I + sum_{J in star(I)} C_J^(I)(x) (u_J - u_I) (1.144), with
  C_J^(I)(x) = alpha_J^(I)T p((x - x_I) / h_J^(I)) and no constant term (1.149);
* the reproduction conditions sum_J alpha_Ji p_j(y_J) = delta_ij, y_J = (x_J - x_I)/h_J^(I),
  for the non-constant terms 2 <= i, j <= m (1.146), (1.150); m - 1 close star nodes with
  independent positions are the unknowns, the others are fixed a priori by (1.147)/(1.151)
  ``cpum_alpha="thesis"``, or all are the minimum-norm solution ``cpum_alpha="minnorm"``;
* the shape functions (1.148) phi_K = phi~_K [1 - sum_J C_J^(K)] + sum_{I: K in star(I)}
  phi~_I C_K^(I) and their derivatives (1.156)-(1.157).

The star coefficients are constant per node and computed once per call for the nodes the batch
needs (vectorised over nodes).  Scales (``cpum_scale``): ``"pair"`` is Krysl-Belytschko's
h_J = ||x_J - x_I|| (1.145), exact for the linear basis only; ``"star"`` uses one scale per star
(the node's smallest support half-width h_I), which the digest shows is needed for exact
reproduction at order >= 2 (pitfall 11).  Interpolating: phi_K(x_L) = delta_KL, since
C^(L)(x_L) = 0.

**Supports (a choice the thesis leaves open).** phi_K is non-zero wherever some phi~_I with
K in star(I) is, so it must be in the neighbour list there.  The Shepard window of node I has
radius rho_I = ``cpum_ratio`` * min(h_I, mean h_J for J near I) (default ratio 0.4; the
smallest half-width for rectangular supports), and star(I) is the set of nodes J != I with
||x_J - x_I|| + rho_I <= h_J, which guarantees exactly that.  A smaller ratio gives larger
stars (needed for ``basis_order=2``: a star must hold m - 1 nodes in general position, e.g. not
only the 4 axis neighbours of a grid node, on which xy vanishes) but narrower Shepard windows,
which must still cover every point.  Tested settings: support=2.6 (ratio 0.4) for the linear
basis and support=4.0, cpum_ratio=0.3 for the quadratic one (support factor of c_I, the
distance to the 3rd nearest node).
``basis_order`` is the order reproduced.  cond is inf at points whose stars are degenerate or
that no Shepard window covers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from dolfinx_meshfree.errors import InputError, MeshfreeError
from dolfinx_meshfree.meshfree.kernels import get_kernel
from dolfinx_meshfree.meshfree.pim import mta_select, solve_subset
from dolfinx_meshfree.meshfree.rbf import (
    complete_size,
    inverse_with_condition,
    monomial_gradients,
    monomials,
    pascal_exponents,
)

if TYPE_CHECKING:
    from dolfinx_meshfree.meshfree.neighbors import Neighbors
    from dolfinx_meshfree.meshfree.settings import MeshfreeSettings

__all__ = ["METHODS", "StarCoefficients", "cpum", "modified_shepard", "star_coefficients"]

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def modified_shepard(w: Array, dw: Array) -> tuple[Array, Array]:
    """Interpolating Shepard functions from Breitkopf's weights (1.44), (1.141)/(1.143).

    Args:
        w: Weights normalised to W(0) = 1, shape (nb, m), zero in padded slots.
        dw: Their x-gradients, shape (nb, m, d).

    Returns:
        W~ (nb, m) (sum 1 where some weight is positive, 0 elsewhere) and dW~ (nb, m, d).
        At a node (W = 1) the values are delta and the gradient 0, the limit for windows
        with W'(0) = 0 (1 - W is floored at 1e-150 there).
    """
    one_minus = np.maximum(1.0 - w, 1e-150)
    a = w / one_minus
    da = dw / (one_minus**2)[..., None]
    s = a.sum(axis=1, keepdims=True)
    safe = np.where(s > 0, s, 1.0)
    wt = a / safe
    dwt = (da - wt[..., None] * da.sum(axis=1, keepdims=True)) / safe[..., None]
    return wt, dwt


@dataclass(frozen=True)
class StarCoefficients:
    """Star of each node and its correction coefficients alpha.

    Attributes:
        nodes: The node indices I these stars belong to, sorted, shape (nu,).
        star: Star node indices, shape (nu, ns), -1 padded.
        alpha: alpha_Ji^(I), shape (nu, ns, m - 1), zero in padded slots.
        scale: h_J^(I), shape (nu, ns) (1 in padded slots).
        cond: Condition number of each star system, shape (nu,) (inf: degenerate star).
    """

    nodes: IntArray
    star: IntArray
    alpha: Array
    scale: Array
    cond: Array


def _within(nodes: Array, which: IntArray, bound: Array) -> tuple[IntArray, Array, Array]:
    """Nodes J != I with ||x_J - x_I|| < bound[k] for each I = which[k], sorted by distance.

    Returns:
        idx (nu, k) (N where unused), dist (nu, k) and keep (nu, k).
    """
    tree = cKDTree(nodes)
    n = nodes.shape[0]
    k = min(n, 16)
    top = float(bound.max(initial=0.0))
    while True:  # grow k until every ball is complete (a few passes, vectorised over nodes)
        dist, idx = tree.query(nodes[which], k=k, distance_upper_bound=top)
        dist, idx = dist.reshape(which.size, k), idx.reshape(which.size, k)
        if k == n or not np.any(dist[:, -1] < top):
            break
        k = min(n, 2 * k)
    keep = (idx < n) & (idx != which[:, None]) & (dist < bound[:, None])
    return idx, dist, keep


def shepard_radii(nodes: Array, which: IntArray, hmin: Array, ratio: float) -> Array:
    """Shepard radius rho_I = ratio * min(h_I, mean h_J over the nodes J within h_I of x_I).

    Capping by the supports around the node keeps rho_I moderate where a node with a large
    support (a corner) sits among nodes with small ones, so that its star (:func:`_stars`) is
    not starved; the mean (not the minimum) keeps the windows wide enough to cover the domain.

    Returns:
        rho for every node, shape (N,); only the entries of ``which`` are meaningful.
    """
    idx, _, keep = _within(nodes, which, hmin[which])
    near = np.where(keep, hmin[np.minimum(idx, nodes.shape[0] - 1)], 0.0)
    local = np.where(keep.any(axis=1), near.sum(axis=1) / np.maximum(keep.sum(axis=1), 1), np.inf)
    rho = np.full(nodes.shape[0], np.inf)
    rho[which] = ratio * np.minimum(hmin[which], local)
    return rho


def _stars(nodes: Array, which: IntArray, rho: Array, hmin: Array) -> tuple[IntArray, Array]:
    """Stars: nodes J != I with ||x_J - x_I|| + rho_I <= h_J, sorted by distance.

    The condition guarantees that J's support contains the whole Shepard support of I, so J is
    in the neighbour list of every point where phi~_I acts.

    Args:
        nodes: All nodes (N, d).
        which: Nodes whose stars are wanted (nu,).
        rho: Shepard radius of every node (N,).
        hmin: Smallest support half-width of every node (N,).

    Returns:
        Star indices (nu, ns), -1 padded, and distances (inf padded).
    """
    n = nodes.shape[0]
    idx, dist, keep = _within(nodes, which, np.full(which.size, float(hmin.max())))
    keep &= dist + rho[which][:, None] <= hmin[np.minimum(idx, n - 1)]
    order = np.argsort(~keep, axis=1, kind="stable")
    idx, dist, keep = (np.take_along_axis(a, order, 1) for a in (idx, dist, keep))
    ns = max(int(keep.sum(axis=1).max(initial=0)), 1)
    return np.where(keep, idx, -1)[:, :ns], np.where(keep, dist, np.inf)[:, :ns]


def star_coefficients(
    nodes: Array,
    which: IntArray,
    rho: Array,
    hmin: Array,
    order: int,
    alpha_rule: str,
    scale_rule: str,
) -> StarCoefficients:
    """Stars and coefficients alpha of nodes ``which``, thesis (1.146)-(1.155).

    Args:
        nodes: All nodes, shape (N, d).
        which: Sorted unique node indices whose stars are needed, shape (nu,).
        rho: Shepard radius of every node, shape (N,).
        hmin: Smallest support half-width of every node, shape (N,) (see :func:`_stars`).
        order: Basis order reproduced (m - 1 = number of non-constant monomials).
        alpha_rule: "thesis" ((1.151) for extra nodes, square solve for m - 1 close nodes) or
            "minnorm" (alpha = P (P^T P)^-1).
        scale_rule: "star" (h = hmin_I, one scale per star) or "pair" (h_J = ||x_J - x_I||,
            order 1 only).

    Returns:
        The star coefficients.
    """
    d = nodes.shape[1]
    star, dist = _stars(nodes, which, rho, hmin)
    valid = star >= 0
    exps = pascal_exponents(d, complete_size(order, d))[1:]  # drop the constant (1.149)
    k = exps.shape[0]
    scale = (
        np.where(valid, dist, 1.0)
        if scale_rule == "pair"
        else np.broadcast_to(rho[which][:, None], star.shape).copy()
    )
    y = (nodes[np.where(valid, star, 0)] - nodes[which][:, None, :]) / scale[..., None]
    p = monomials(y, exps) * valid[..., None]  # (nu, ns, k), rows p_j(y_J)
    if k == 0:
        return StarCoefficients(which, star, np.zeros(p.shape), scale, np.ones(which.size))
    if alpha_rule == "minnorm":
        ginv, cond = inverse_with_condition(np.einsum("qni,qnj->qij", p, p))
        return StarCoefficients(which, star, p @ ginv, scale, cond)
    close, cols = mta_select(p, valid)  # m - 1 near nodes with independent positions
    cond = np.where(cols.all(axis=1), 1.0, np.inf)
    extra = valid & ~close
    alpha_e = np.where(extra[..., None], p / np.maximum((p * p).sum(axis=1), 1e-300)[:, None], 0)
    rhs = np.eye(k) - np.einsum("qnj,qni->qji", p, alpha_e)  # B_ij (1.154), indexed [j, i]
    full = np.ones((which.size, k), dtype=bool)
    alpha_c, cond_c = solve_subset(p, close, full, rhs)  # P_I A_i = B_i (1.152)-(1.155)
    return StarCoefficients(which, star, alpha_c + alpha_e, scale, np.maximum(cond, cond_c))


def cpum(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """C-PUM shape functions (1.148) and derivatives (1.156)-(1.157).

    Window: ``settings.kernel`` (a window of kernels.py or a compact RBF), normalised to
    W(0) = 1, radial with radius rho_I = cpum_ratio * h_I (largest half-width if rectangular).

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,): the largest star-system condition among the
        nodes acting at the point, inf where no Shepard window covers it.

    Raises:
        InputError: cpum_scale="pair" with basis_order > 1, or cpum_ratio outside (0, 1).
        MeshfreeError: a star node of an acting node is missing from the point's neighbours.
    """
    if settings.cpum_scale == "pair" and settings.basis_order > 1:
        raise InputError(
            "cpum_scale='pair' (Krysl-Belytschko h_J = |x_J - x_I|) reproduces only linear "
            f"fields, but basis_order={settings.basis_order}; use cpum_scale='star'"
        )
    if not 0.0 < settings.cpum_ratio < 1.0:
        raise InputError(
            f"cpum_ratio={settings.cpum_ratio} must lie in (0, 1): it is the C-PUM Shepard "
            "radius as a fraction of the support radius (e.g. 0.4)"
        )
    nb, d = points.shape
    m = nbr.index.shape[1]
    n = nodes.shape[0]
    kernel = get_kernel(settings.kernel, settings, d)
    w0 = float(kernel(np.zeros(1))[0][0])
    hmin = radii if radii.ndim == 1 else radii.min(axis=1)
    rho = shepard_radii(nodes, np.unique(nbr.index[nbr.mask]), hmin, settings.cpum_ratio)
    idx, mask = nbr.safe_index, nbr.mask
    delta = points[:, None, :] - nodes[idx]  # x - x_I
    dist = np.linalg.norm(delta, axis=-1)
    r = dist / rho[idx]
    w, dwdr = kernel(np.minimum(r, 1.0))
    act = mask & (r < 1.0)
    w = np.where(act, w / w0, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        fac = np.where(act & (dist > 0), dwdr / (w0 * rho[idx] * dist), 0.0)
    wt, dwt = modified_shepard(w, fac[..., None] * delta)
    covered = act.any(axis=1)

    which = np.unique(idx[act])
    coef = star_coefficients(
        nodes, which, rho, hmin, settings.basis_order, settings.cpum_alpha, settings.cpum_scale
    )
    exps = pascal_exponents(d, complete_size(settings.basis_order, d))[1:]
    q, s = np.nonzero(act)  # acting (point, node I) pairs
    u = np.searchsorted(coef.nodes, idx[q, s])
    h = coef.scale[u]  # (np, ns)
    y = (points[q][:, None, :] - nodes[idx[q, s]][:, None, :]) / h[..., None]  # (x - x_I)/h
    alpha = coef.alpha[u]  # (np, ns, k)
    c = np.einsum("pti,pti->pt", alpha, monomials(y, exps))  # C_K^(I)(x)
    dc = np.einsum("pti,ptij->ptj", alpha, monomial_gradients(y, exps)) / h[..., None]
    wq, dwq = wt[q, s], dwt[q, s]

    phi = np.zeros(nb * m)
    dphi = np.zeros((nb * m, d))
    flat = q * m + s  # term 1: phi~_I [1 - sum_J C_J^(I)]
    np.add.at(phi, flat, wq * (1.0 - c.sum(axis=1)))
    np.add.at(dphi, flat, dwq * (1.0 - c.sum(axis=1))[:, None] - wq[:, None] * dc.sum(axis=1))

    star = coef.star[u]  # term 2: phi~_I C_K^(I) goes to the slot of K in row q
    pt, t = np.nonzero(star >= 0)
    key_row = np.where(mask, np.arange(nb)[:, None] * (n + 1) + idx, -1).ravel()
    sort = np.argsort(key_row, kind="stable")
    target = q[pt] * (n + 1) + star[pt, t]
    pos = np.minimum(np.searchsorted(key_row[sort], target), key_row.size - 1)
    found = key_row[sort][pos] == target
    if not np.all(found):
        miss = int(np.flatnonzero(~found)[0])
        raise MeshfreeError(
            f"C-PUM: at point {q[pt[miss]]} node {idx[q[pt[miss]], s[pt[miss]]]} acts but its "
            f"star node {star[pt[miss], t[miss]]} is not among the point's neighbours (the "
            "stars are built to prevent this; please report it)"
        )
    slot = sort[pos]
    np.add.at(phi, slot, wq[pt] * c[pt, t])
    np.add.at(dphi, slot, dwq[pt] * c[pt, t][:, None] + wq[pt][:, None] * dc[pt, t])

    cond = np.ones(nb)
    np.maximum.at(cond, q, coef.cond[u])
    cond = np.where(covered, cond, np.inf)
    return phi.reshape(nb, m), dphi.reshape(nb, m, d), cond


#: Methods of this module for the dispatcher (api.py).
METHODS = {"cpum": cpum}
