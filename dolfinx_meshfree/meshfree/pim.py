"""PIM, the Point Interpolation Method (Liu and Gu), with its singularity remedies.

Thesis Ch. 1 section 1.6, (1.158)-(1.163): with n nodes around the evaluation point and n
polynomial terms, P_Ij = p_j(x_I) is square, phi^T(x) = p^T(x) P^-1 and
d phi^T / dx_i = p_,i^T(x) P^-1.  The functions interpolate (phi_I(x_J) = delta_IJ) and
reproduce span(p) exactly; they are discontinuous where the node set changes.

Node and basis choice (``settings.pim_basis``):

* ``"complete"`` (default): the complete basis of order ``basis_order`` (m terms) on the m
  nearest nodes of the point's neighbour list; the other neighbours get phi = 0.
* ``"pascal"``: the thesis's m = N_xi (1.158): all n neighbours and the first n terms of the
  Pascal triangle (1.4) (1, x, y, x^2, xy, ...).  This is Liu's original PIM; its basis is
  incomplete, hence not rotation invariant, and singular on e.g. the four corners of a
  rectangle (x^2 = x on {0, 1}).

P is singular for singular layouts (Fig. 1.21; Ch. 2 section 2.2.4, Tabl. 2.5).  The remedies of
Ch. 2 section 2.2.4 (``settings.pim_remedy``) are applied **only at the points whose P is
singular** (condition > ``max_condition``); without a remedy the point is reported with its
condition number and the dispatcher raises SingularMomentError:

* ``"rpim"``: switch to RPIM at that point (all its neighbours, ``settings.kernel`` if it is an
  RBF, else MQ, the thesis's best choice), augmented with the PIM basis (``basis_order``) so
  that the remedy keeps the reproduction order (``rbf_augment`` for the ``pascal`` basis).
* ``"perturb"``: move each selected node I by d_I = eps * min_J ||x_I - x_J|| (2.20) in a
  random direction (one seeded unit vector per node, so the result does not depend on
  batching).  P is built on the moved nodes, so the functions interpolate and reproduce span(p)
  *at the moved positions* only.  On an exactly singular layout the defect at the true nodes
  does **not** vanish as eps -> 0 (the coefficient of the offending monomial grows like 1/eps
  while the move shrinks like eps; cond(P) ~ 1/eps): tests/meshfree/test_pim.py measures an
  O(1) linear-reproduction defect on the P5 corners -- the thesis's "very sensitive to eps",
  and why it found rotation better.
* ``"rotate"``: build P in axes rotated about the evaluation point (random seeded angles, up to
  8 tries, the first that gives a regular P is kept); derivatives through the rotation.  It can
  only help incomplete (``pascal``) bases: a complete basis spans a rotation-invariant space, so
  e.g. collinear nodes stay singular, and 1D has no rotation.  Even then it may fail at every
  angle (3 x 3 grid nodes with the 9 Pascal terms: a product of three grid lines of each
  family combines into a cubic without the y^3 term that vanishes at all 9 nodes).
* ``"mta"``: matrix triangularisation algorithm (Tabl. 2.2, as rebuilt in the digest): Gaussian
  elimination of P (rows = all neighbours by distance, columns = monomials in Pascal order) with
  threshold pivoting that prefers near nodes; a column whose pivot vanishes is deleted (that
  monomial is dropped) and rows never chosen as pivots are deleted (those nodes get phi = 0).
  The reduced square P' gives phi^T = p'^T P'^-1; the constant and, when the layout allows, the
  linear terms survive, so the partition of unity always holds.

The thesis's own singular case (Tabl. 2.5, the 5-node patch P5 at 2x2 Gauss points with a
0.6 x 0.8 rectangular support) cannot be rebuilt from the digest (with m = N_xi every Gauss point
sees 3 non-collinear nodes there); the tests use two P5-derived singular layouts instead: the
four P5 corners with the Pascal basis, and three collinear P5 nodes with the linear basis.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.meshfree.kernels_rbf import COMPACT_RBFS, RBF_KERNELS, get_kernel
from dolfinx_meshfree.meshfree.neighbors import Neighbors
from dolfinx_meshfree.meshfree.rbf import (
    basis_at_origin,
    complete_size,
    inverse_with_condition,
    monomials,
    pascal_exponents,
    point_scale,
    rpim_local,
)

if TYPE_CHECKING:
    from dolfinx_meshfree.meshfree.settings import MeshfreeSettings

__all__ = ["METHODS", "mta_select", "pim", "pim_local", "random_rotations", "solve_subset"]

log = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Number of random rotations tried by the "rotate" remedy.
ROTATION_TRIES = 8


def _by_distance(points: Array, nodes: Array, nbr: Neighbors) -> npt.NDArray[np.int64]:
    """Per point, neighbour slots sorted by distance (padded slots last), shape (nb, m)."""
    dist = np.linalg.norm(nodes[nbr.safe_index] - points[:, None, :], axis=-1)
    return np.argsort(np.where(nbr.mask, dist, np.inf), axis=1, kind="stable")


def solve_subset(p: Array, row_keep: BoolArray, col_keep: BoolArray, rhs: Array):  # noqa: ANN202
    """Solve P[rows, cols]^T z = rhs[cols] per point; equal row and column counts per point.

    Args:
        p: (nb, n, k) matrix, rows = nodes, columns = monomials.
        row_keep: (nb, n) rows used.
        col_keep: (nb, k) columns used.
        rhs: (nb, k, c) right-hand sides indexed by monomial.

    Returns:
        z (nb, n, c), zero in unused rows, and cond (nb,).
    """
    nb, n, k = p.shape
    ro = np.argsort(~row_keep, axis=1, kind="stable")
    co = np.argsort(~col_keep, axis=1, kind="stable")
    cnt = row_keep.sum(axis=1)
    size = max(int(cnt.max(initial=0)), 1)
    ro, co = ro[:, :size], co[:, :size]
    pc = np.take_along_axis(np.take_along_axis(p, ro[:, :, None], 1), co[:, None, :], 2)
    used = np.arange(size)[None, :] < cnt[:, None]
    pc = np.where(used[:, :, None] & used[:, None, :], pc, np.eye(size))
    rc = np.where(used[..., None], np.take_along_axis(rhs, co[:, :, None], 1), 0.0)
    inv, cond = inverse_with_condition(pc)
    zc = np.einsum("qji,qjc->qic", inv, rc)  # P'^-T rhs'
    z = np.zeros((nb, n, rhs.shape[2]))
    np.put_along_axis(z, ro[:, :, None], np.where(used[..., None], zc, 0.0), axis=1)
    return z, np.where(cnt > 0, cond, np.inf)


def random_rotations(d: int, count: int, seed: int) -> Array:
    """``count`` seeded random rotation matrices (count, d, d); identity in 1D."""
    rng = np.random.default_rng(seed)
    if d == 1:
        return np.ones((count, 1, 1))
    if d == 2:
        t = rng.uniform(0.0, 2.0 * np.pi, count)
        c, s = np.cos(t), np.sin(t)
        return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    q, r = np.linalg.qr(rng.standard_normal((count, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    q[np.linalg.det(q) < 0, :, 0] *= -1.0
    return q


def _node_directions(n: int, d: int, seed: int) -> Array:
    """One seeded random unit vector per node (N, d) for the perturbation remedy (2.20)."""
    v = np.random.default_rng(seed).standard_normal((n, d))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def pim_local(
    y: Array, count: npt.NDArray[np.int64], exps: npt.NDArray[np.int64], h: Array, rot: Array
) -> tuple[Array, Array, Array]:
    """PIM (1.161)-(1.163) on the first ``count`` nodes and monomials, in a local frame.

    Args:
        y: Node positions (x_I - x) / h in the point's frame, nodes sorted, shape (nb, n, d).
        count: Nodes (= monomials) used per point, shape (nb,).
        exps: Monomial exponents, shape (k, d), k >= count.
        h: Frame scale, shape (nb,).
        rot: Rotation of the frame, (nb, d, d) or (d, d): monomials of rot @ y.

    Returns:
        phi (nb, n), dphi (nb, n, d) (x-derivatives) and cond (nb,).
    """
    nb, n, d = y.shape
    k = exps.shape[0]
    yr = np.einsum("...ij,qnj->qni", rot, y)
    p = monomials(yr, exps)[:, :, :k]
    if n < k:
        p = np.concatenate([p, np.zeros((nb, k - n, k))], axis=1)
    rows = np.arange(p.shape[1])[None, :] < count[:, None]
    cols = np.arange(k)[None, :] < count[:, None]
    rhs = basis_at_origin(exps, h)  # derivatives w.r.t. the rotated axes
    rhs[..., 1:] = np.einsum("qjk,...ki->qji", rhs[..., 1:], rot)  # d/dx_i = sum_k d/dy_k R_ki
    z, cond = solve_subset(p, rows, cols, rhs)
    return z[:, :n, 0], z[:, :n, 1:], cond


def mta_select(p: Array, valid: BoolArray, tol: float = 1e-8) -> tuple[BoolArray, BoolArray]:
    """Matrix triangularisation (Ch. 2 Tabl. 2.2): which nodes (rows) and monomials to keep.

    Column-by-column Gaussian elimination (monomials in Pascal order), vectorised over points.
    Among the unused valid rows the pivot is the first (nearest) row whose entry is at least
    0.1 times the largest; a column whose largest remaining entry is <= tol (relative to the
    column's original size) is deleted.

    Args:
        p: (nb, n, k) basis values at the nodes (scaled local frame), rows sorted by distance.
        valid: (nb, n) real neighbour rows.
        tol: Relative pivot tolerance.

    Returns:
        row_keep (nb, n) and col_keep (nb, k), with equal counts per point.
    """
    nb, n, k = p.shape
    a = np.where(valid[..., None], p, 0.0).copy()
    scale = np.maximum(np.abs(a).max(axis=1), 1e-300)  # (nb, k)
    used = np.zeros((nb, n), dtype=bool)
    keep = np.zeros((nb, k), dtype=bool)
    q = np.arange(nb)
    for j in range(k):  # monomials: a small fixed axis
        cand = np.where(used | ~valid, 0.0, np.abs(a[:, :, j]))
        big = cand.max(axis=1)
        ok = big > tol * scale[:, j]
        piv = np.argmax(cand >= 0.1 * big[:, None], axis=1)
        keep[:, j] = ok
        used[q[ok], piv[ok]] = True
        prow = a[q, piv, :]  # (nb, k)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(ok[:, None] & ~used, a[:, :, j] / prow[:, j, None], 0.0)
        a -= f[:, :, None] * prow[:, None, :]
    return used, keep


def pim(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """PIM shape functions (1.161)-(1.163) with the remedy ``settings.pim_remedy``.

    Returns:
        phi (nb, m), dphi (nb, m, d), cond (nb,) in neighbour-slot order; cond of the matrix
        finally used (inf if still singular: the dispatcher then raises SingularMomentError).
    """
    nb, d = points.shape
    m = nbr.index.shape[1]
    order = _by_distance(points, nodes, nbr)
    idx = np.take_along_axis(nbr.safe_index, order, 1)
    mask = np.take_along_axis(nbr.mask, order, 1)
    h = point_scale(radii, nbr)
    y = (nodes[idx] - points[:, None, :]) / h[:, None, None]
    count = mask.sum(axis=1)
    if settings.pim_basis == "pascal":
        exps = pascal_exponents(d, max(int(count.max(initial=1)), 1))
        use = count
    else:
        exps = pascal_exponents(d, complete_size(settings.basis_order, d))
        use = np.full(nb, exps.shape[0])
    k = exps.shape[0]
    short = count < use  # fewer nodes than basis terms: singular by construction
    eye = np.eye(d)
    phi_s, dphi_s, cond = pim_local(y[:, :k], np.minimum(use, count), exps, h, eye)
    phi_s, dphi_s = _widen(phi_s, m), _widen(dphi_s, m)
    cond = np.where(short, np.inf, cond)
    bad = ~(cond <= settings.max_condition)
    remedy = settings.pim_remedy
    if remedy != "none" and bad.any():
        b = np.flatnonzero(bad)
        log.info("PIM: %d singular points, remedy %r", b.size, remedy)
        if remedy == "rpim":
            name = settings.kernel if settings.kernel in RBF_KERNELS else "mq"
            sub = Neighbors(index=nbr.index[b], mask=nbr.mask[b])
            aug = settings.basis_order if settings.pim_basis == "complete" else settings.rbf_augment
            ph, dph, cb = rpim_local(
                points[b], nodes, sub, radii, get_kernel(name, settings, dim=d),
                name in COMPACT_RBFS, aug,
            )  # fmt: skip
            ob = order[b]  # RPIM works in neighbour-slot order; go to sorted-slot order
            phi_s[b] = np.take_along_axis(ph, ob, 1)
            dphi_s[b] = np.take_along_axis(dph, ob[..., None], 1)
            cond[b] = cb
        elif remedy == "perturb":
            yb = y[b, :k].copy()
            mb = mask[b, :k]
            gap = np.linalg.norm(yb[:, :, None] - yb[:, None, :], axis=-1)
            gap = np.where(mb[:, :, None] & mb[:, None, :] & ~np.eye(k, dtype=bool), gap, np.inf)
            step = settings.pim_epsilon * np.where(mb, gap.min(axis=2), 0.0)
            yb += step[..., None] * _node_directions(nodes.shape[0], d, settings.seed)[idx[b, :k]]
            ph, dph, cb = pim_local(yb, np.minimum(use, count)[b], exps, h[b], eye)
            phi_s[b], dphi_s[b] = _widen(ph, m), _widen(dph, m)
            cond[b] = np.where(short[b], np.inf, cb)
        elif remedy == "rotate":
            if d == 1:
                log.warning("PIM remedy 'rotate' cannot act in 1D; points stay singular")
            todo = b[~short[b]]
            for rot in random_rotations(d, ROTATION_TRIES, settings.seed) if d > 1 else []:
                if todo.size == 0:
                    break
                ph, dph, cb = pim_local(y[todo, :k], use[todo], exps, h[todo], rot)
                fixed = cb <= settings.max_condition
                t = todo[fixed]
                phi_s[t], dphi_s[t] = _widen(ph[fixed], m), _widen(dph[fixed], m)
                cond[t] = cb[fixed]
                todo = todo[~fixed]
        elif remedy == "mta":
            pb = monomials(y[b], exps)  # all neighbours as candidate rows
            rows, cols = mta_select(pb, mask[b])
            z, cb = solve_subset(pb, rows, cols, basis_at_origin(exps, h[b]))
            phi_s[b], dphi_s[b], cond[b] = z[..., 0], z[..., 1:], cb
    phi = np.zeros((nb, m))
    dphi = np.zeros((nb, m, d))
    np.put_along_axis(phi, order, np.where(mask, phi_s, 0.0), axis=1)
    np.put_along_axis(dphi, order[..., None], np.where(mask[..., None], dphi_s, 0.0), axis=1)
    return phi, dphi, cond


def _widen(a: Array, m: int) -> Array:
    """Pad the slot axis (axis 1) of ``a`` with zeros to length m."""
    if a.shape[1] >= m:
        return a
    pad = [(0, 0)] * a.ndim
    pad[1] = (0, m - a.shape[1])
    return np.pad(a, pad)


#: Methods of this module for the dispatcher (api.py).
METHODS = {"pim": pim}
