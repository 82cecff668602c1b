"""Public entry point: settings, the method registry, batching and CSR conversion.

Method contract (shared with the polynomial/RBF modules ``rbf.py``, ``pim.py``, ``cpum.py``):
each method is a function

    method(points (nb, d), nodes (N, d), nbr: Neighbors, radii, settings)
        -> (phi (nb, m), dphi (nb, m, d))  or  (phi, dphi, cond (nb,))

in neighbour-slot order (zero in padded slots).  ``radii`` is (N,) for radial supports and
(N, d) for rectangular ones.  ``cond`` is the condition estimate of the point's moment or
interpolation matrix (np.inf where singular, np.nan where not applicable); the dispatcher
raises :class:`SingularMomentError` where it exceeds ``settings.max_condition`` -- methods do
not raise inside the batch.  A method with extra nodal DOFs (h-p clouds) returns
phi (nb, m, p) and dphi (nb, m, p, d); DOF k of node I is then I * p + k.

Each method module exposes ``METHODS: dict[str, Callable]``; :data:`REGISTRY` merges them.
The settings and the name tables live in the leaf ``settings.py``.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.errors import InputError, SingularMomentError
from dolfinx_meshfree.meshfree import cpum, hpclouds, mls, pim, rbf, rk
from dolfinx_meshfree.meshfree.neighbors import (
    Neighbors,
    enlarge_to_cover,
    find_neighbors,
    radius_classes,
    support_radii,
)
from dolfinx_meshfree.meshfree.settings import METHODS, MeshfreeSettings

__all__ = ["METHODS", "REGISTRY", "MeshfreeSettings", "ShapeFunctions", "shape_functions"]

log = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]
Method = Callable[..., tuple]

REGISTRY: dict[str, Method] = {
    **mls.METHODS,
    **rk.METHODS,
    **hpclouds.METHODS,
    **rbf.METHODS,
    **pim.METHODS,
    **cpum.METHODS,
}


@dataclass(frozen=True)
class ShapeFunctions:
    """Meshfree shape functions at evaluation points.

    Attributes:
        phi: Values, CSR (nq, ndof).
        dphi: d CSR arrays (nq, ndof), d/dx_k; empty if computed without gradient.
        ndof: Number of DOFs (= number of nodes except for h-p clouds).
        neighbor_count: Nodes whose support contains each point, shape (nq,).
        condition: Jacobi-scaled moment/interpolation matrix condition, shape (nq,);
            nan where the method has no matrix (Shepard, SPH).
    """

    phi: sp.csr_array
    dphi: tuple[sp.csr_array, ...]
    ndof: int
    neighbor_count: npt.NDArray[np.int64]
    condition: Array


def method_function(name: str) -> Method:
    """The registered function of method ``name``; InputError if unknown."""
    if name in REGISTRY:
        return REGISTRY[name]
    raise InputError(f"unknown meshfree method {name!r}; choose one of {', '.join(METHODS)}")


def _basis_size(order: int, d: int) -> int:
    return int(mls.exponents(order, d).shape[0])


def settings_radii(nodes: Array, points: Array, settings: MeshfreeSettings) -> Array:
    """Support radii of ``nodes`` from ``settings`` (and ``points`` in "nearest" mode)."""
    radii = support_radii(
        nodes,
        support=settings.support,
        k=settings.support_k,
        shape=settings.support_shape,
        radius=settings.radius,
        radius_axes=settings.radius_axes,
    )
    if settings.neighbor_mode == "nearest":
        d = nodes.shape[1]
        count = settings.nearest_count or _basis_size(settings.basis_order, d) + d
        radii = enlarge_to_cover(nodes, points, radii, count)
    return radii


def _singular_message(points: Array, bad: npt.NDArray[np.int64], counts, cond, s) -> str:
    q = int(bad[0])
    k = _basis_size(s.basis_order, points.shape[1])
    return (
        f"singular or near-singular moment matrix at {bad.size} evaluation point(s); first: "
        f"point {q} at {np.array2string(points[q], precision=6)} with {int(counts[q])} "
        f"neighbour(s) (a {s.method} basis of order {s.basis_order} needs >= {k} in general "
        f"position), condition {cond[q]:.3g} > max_condition={s.max_condition:g}. Fix: "
        f"{_singular_fix(s)}"
    )


def _singular_fix(s: MeshfreeSettings) -> str:
    """Remedies that change the failing matrix (each tested in tests/cli/test_messages.py).

    PIM's moment matrix is singular for nodes on a regular grid whatever the support (the
    nodes are collinear in the basis sense), so enlarging is no remedy there: the thesis's own
    remedies (§2.2.4) are.
    """
    if s.method == "pim" and s.pim_remedy in ("none", "rotate"):
        return ("--set pim_remedy=rpim (or perturb, mta: the thesis's remedies for aligned "
                "nodes, §2.2.4), or --method rpim")
    if s.radius > 0 or s.radius_axes:
        return ("a larger absolute radius (--set radius=... / radius_axes=...; 0 uses "
                "support x spacing), or --set auto_enlarge=true")
    return (f"a larger support (--set support={2 * s.support:g}), or --set auto_enlarge=true "
            "(enlarges only the failing supports), or more nodes")


#: Points closer than _SNAP * h to a node are evaluated there with singular weights; their
#: gradient is extrapolated from symmetric means at x +- delta h e_k, delta = _DELTA, _DELTA/2.
_SNAP, _DELTA = 1e-7, 2e-4


def _singular_at_nodes(settings: MeshfreeSettings) -> bool:
    """Do the weights of ``settings`` have a removable singularity at the nodes?"""
    return (
        settings.interpolating
        or settings.singular_weights == "laouar"
        or (settings.method == "rki" and settings.rki_primitive == "breitkopf")
    )


def _call_method(method, points, nodes, nbr, radii, settings):  # noqa: ANN001, ANN202
    """Call ``method``; with singular weights, fix the gradient at points on a node.

    The modified weights (1.44) and (1.43) are evaluated with 1 - W (or r^power) floored at
    1e-100: the values phi_I(x_J) = delta_IJ are exact, but the gradient formula there is 0/0.
    The gradient at such points is extrapolated (Richardson) from the means of the gradients
    at x +- delta h e_k for two deltas (the neighbour list of x is reused: only windows within
    delta h of their edge change, where W and W' vanish for the continuous kernels).
    """
    out = method(points, nodes, nbr, radii, settings)
    if not _singular_at_nodes(settings):
        return out
    h = radii[nbr.safe_index]
    h = h.min(axis=-1) if h.ndim == 3 else h
    h = np.where(nbr.mask, h, np.inf).min(axis=1)
    dist = np.linalg.norm(points[:, None, :] - nodes[nbr.safe_index], axis=-1)
    dist = np.where(nbr.mask, dist, np.inf).min(axis=1)
    snap = np.flatnonzero(dist < _SNAP * h)
    if snap.size == 0:
        return out
    d = points.shape[1]
    phi, dphi = out[0], out[1].copy()
    sub = Neighbors(index=nbr.index[snap], mask=nbr.mask[snap])

    def mean_gradient(k: int, delta: float) -> Array:
        off = np.zeros((snap.size, d))
        off[:, k] = delta * h[snap]
        plus = method(points[snap] + off, nodes, sub, radii, settings)[1]
        minus = method(points[snap] - off, nodes, sub, radii, settings)[1]
        return 0.5 * (plus[..., k] + minus[..., k])

    for k in range(d):  # d <= 3; Richardson: the symmetric mean is g + c delta^2 + O(delta^4)
        coarse, fine = mean_gradient(k, _DELTA), mean_gradient(k, 0.5 * _DELTA)
        dphi[snap, ..., k] = (4.0 * fine - coarse) / 3.0
    return (phi, dphi) + tuple(out[2:])


def _evaluate(nodes, points, radii, settings, method):  # noqa: ANN001, ANN202
    """One pass over all batches; returns COO pieces, counts and condition."""
    classes = radius_classes(nodes, radii)
    nq, d = points.shape
    counts = np.zeros(nq, np.int64)
    cond = np.full(nq, np.nan)
    rows, cols, vals, dvals = [], [], [], []
    ndpn = 1
    for start in range(0, nq, settings.batch_size):  # batches, not points
        sl = slice(start, min(start + settings.batch_size, nq))
        nbr = find_neighbors(nodes, points[sl], radii, classes=classes)
        counts[sl] = nbr.count
        out = _call_method(method, points[sl], nodes, nbr, radii, settings)
        phi, dphi = out[0], out[1]
        if len(out) > 2:
            cond[sl] = out[2]
        ndpn = phi.shape[2] if phi.ndim == 3 else 1
        used = nbr.mask  # row-major boolean indexing: grouped by point, slot order
        q = np.repeat(np.arange(start, sl.stop), nbr.count)
        node = nbr.index[used]
        if ndpn == 1:
            rows.append(q)
            cols.append(node)
            vals.append(phi[used])
            dvals.append(dphi[used])
        else:
            kk = np.arange(ndpn)
            rows.append(np.repeat(q, ndpn))
            cols.append((node[:, None] * ndpn + kk).ravel())
            vals.append(phi[used].reshape(-1))
            dvals.append(dphi[used].reshape(-1, d))
    return rows, cols, vals, dvals, counts, cond, ndpn


def _bad_points(counts, cond, settings: MeshfreeSettings) -> npt.NDArray[np.int64]:
    with np.errstate(invalid="ignore"):
        return np.flatnonzero((counts == 0) | (cond > settings.max_condition) | np.isinf(cond))


def shape_functions(
    nodes: Array,
    points: Array,
    settings: MeshfreeSettings,
    *,
    gradient: bool = True,
    radii: Array | None = None,
) -> ShapeFunctions:
    """Shape functions of ``settings.method`` at ``points`` for ``nodes``.

    Points are processed in batches of ``settings.batch_size`` (memory ~ batch * m * k^2),
    each with vectorised (batched einsum / solve) arithmetic.

    Args:
        nodes: Node coordinates, shape (N, d), d = 1, 2 or 3.
        points: Evaluation points, shape (nq, d).
        settings: Method, kernel, support and options.
        gradient: Also return the d first derivatives.
        radii: Optional support radii of ``nodes``, (N,) radial or (N, d) rectangular, e.g.
            from :func:`settings_radii` on the global node set, so that an MPI rank that sees
            only owned + ghost nodes uses the same supports as a serial run.  Default: from
            ``settings`` and ``nodes``.

    Returns:
        CSR values and gradients with diagnostics.

    Raises:
        InputError: Bad settings or array shapes.
        SingularMomentError: Some point's moment matrix is singular (or it sees no node),
            unless ``settings.auto_enlarge``.
    """
    settings.check()
    nodes = np.ascontiguousarray(nodes, dtype=float)
    points = np.ascontiguousarray(points, dtype=float)
    if nodes.ndim == 1:
        nodes = nodes[:, None]
    if points.ndim == 1:
        points = points[:, None] if nodes.shape[1] == 1 else points[None, :]
    if nodes.ndim != 2 or nodes.shape[1] not in (1, 2, 3):
        raise InputError(f"nodes must have shape (N, d) with d in 1..3, got {nodes.shape}")
    if points.ndim != 2 or points.shape[1] != nodes.shape[1]:
        raise InputError(f"points shape {points.shape} does not match nodes {nodes.shape}")
    method = method_function(settings.method)
    if radii is None:
        radii = settings_radii(nodes, points, settings)
    else:
        radii = np.asarray(radii, dtype=float)
        want = (nodes.shape[0],) if settings.support_shape == "radial" else nodes.shape
        if radii.shape != want or not np.all(radii > 0):
            raise InputError(f"radii must be positive with shape {want}, got {radii.shape}")
    d = nodes.shape[1]
    k = _basis_size(settings.basis_order, d)
    for attempt in range(6):
        rows, cols, vals, dvals, counts, cond, ndpn = _evaluate(
            nodes, points, radii, settings, method
        )
        bad = _bad_points(counts, cond, settings)
        if bad.size == 0:
            break
        if not settings.auto_enlarge or attempt == 5:
            raise SingularMomentError(_singular_message(points, bad, counts, cond, settings))
        log.info("auto_enlarge: enlarging supports around %d singular points", bad.size)
        radii = enlarge_to_cover(nodes, points[bad], radii, k + d + 2 * attempt)
    ndof = nodes.shape[0] * ndpn
    nq = points.shape[0]
    # rows come out grouped by point; sort the columns within rows once (C code, through the
    # permutation carried as data) and give every array its own index arrays
    r, c = np.concatenate(rows), np.concatenate(cols)
    indptr = np.zeros(nq + 1, np.int64)
    np.cumsum(np.bincount(r, minlength=nq), out=indptr[1:])
    order = sp.csr_array((np.arange(c.size), c, indptr), shape=(nq, ndof))
    order.sort_indices()
    perm, c = order.data, order.indices
    small = max(ndof, c.size) < 2**31 - 1  # scipy / PETSc-friendly 32-bit indices
    itype = np.int32 if small else np.int64
    c, indptr = c.astype(itype), indptr.astype(itype)

    def csr(v: Array) -> sp.csr_array:
        out = sp.csr_array((v[perm], c.copy(), indptr.copy()), shape=(nq, ndof))
        out.has_sorted_indices = True
        return out

    phi = csr(np.concatenate(vals))
    dphi: tuple[sp.csr_array, ...] = ()
    if gradient:
        dv = np.concatenate(dvals)
        dphi = tuple(csr(np.ascontiguousarray(dv[:, j])) for j in range(d))
    return ShapeFunctions(phi=phi, dphi=dphi, ndof=ndof, neighbor_count=counts, condition=cond)


def replace(settings: MeshfreeSettings, **changes: object) -> MeshfreeSettings:
    """``dataclasses.replace`` for settings (kept here so callers need not import dataclasses)."""
    return dataclasses.replace(settings, **changes)  # type: ignore[arg-type]


__all__ += ["Neighbors", "method_function", "replace", "settings_radii"]
