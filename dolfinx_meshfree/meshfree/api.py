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

Each method module exposes ``METHODS: dict[str, Callable]``; :data:`_REGISTRY` merges them.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.errors import InputError, SingularMomentError
from dolfinx_meshfree.meshfree import hpclouds, mls, rk
from dolfinx_meshfree.meshfree.kernels import KERNELS
from dolfinx_meshfree.meshfree.neighbors import (
    Neighbors,
    enlarge_to_cover,
    find_neighbors,
    radius_classes,
    support_radii,
)

__all__ = ["MESHFREE_SPECS", "METHODS", "MeshfreeSettings", "ShapeFunctions", "shape_functions"]

log = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]
Method = Callable[..., tuple]

#: Every meshfree method name of DESIGN.md.
METHODS: tuple[str, ...] = (
    "shepard",
    "dem",
    "efgm",
    "hpclouds",
    "sph",
    "rkpm",
    "mlsrk",
    "rki",
    "cpum",
    "pim",
    "rpim",
    "mlsrbf",
    "csrbf",
)


def _optional_methods(name: str) -> dict[str, Method]:
    """``METHODS`` of ``dolfinx_meshfree.meshfree.<name>`` if that file exists (helper A2)."""
    full = f"dolfinx_meshfree.meshfree.{name}"
    if importlib.util.find_spec(full) is None:
        return {}
    return dict(importlib.import_module(full).METHODS)


_REGISTRY: dict[str, Method] = {
    **mls.METHODS,
    **rk.METHODS,
    **hpclouds.METHODS,
    **_optional_methods("rbf"),
    **_optional_methods("pim"),
    **_optional_methods("cpum"),
}


@dataclass(frozen=True)
class MeshfreeSettings:
    """Parameters of a meshfree approximation; every field is a ``--set`` key.

    Support size: node I has radius h_I = ``support`` * c_I, where c_I is the distance from
    x_I to its ``support_k``-th nearest other node (thesis (1.23) with h_max -> ``support``;
    the thesis takes the 2nd or 3rd nearest node).  ``radius`` > 0 gives instead one absolute
    radius for all nodes; ``radius_axes`` absolute per-axis radii for rectangular supports.
    With rectangular supports c_I is per axis (see ``neighbors.node_spacing``).
    ``neighbor_mode="nearest"`` then enlarges supports so that the ``nearest_count`` nearest
    nodes of every evaluation point see it (Ch. 2 strategy 2).
    """

    method: str = "rkpm"
    kernel: str = "spline2"
    support: float = 2.0
    support_shape: Literal["radial", "rectangular"] = "radial"
    basis_order: int = 1
    interpolating: bool = False  # Breitkopf modified weights (1.44) on all nodes
    derivatives: Literal["full", "fast"] = "full"  # EFGM (1.54)-(1.56) | LU (1.58)-(1.62)
    batch_size: int = 20000
    auto_enlarge: bool = False  # enlarge supports instead of raising SingularMomentError
    # --- supports and neighbours
    support_k: int = 3  # c_I = distance to the k-th nearest other node
    radius: float = 0.0  # > 0: absolute radius for all nodes (overrides support * c_I)
    radius_axes: tuple[float, ...] = ()  # absolute per-axis radii (rectangular)
    neighbor_mode: Literal["radius", "nearest"] = "radius"
    nearest_count: int = 0  # 0: number of basis terms + space dimension
    max_condition: float = 1e12  # Jacobi-scaled condition above which a point is singular
    backend: Literal["auto", "numpy", "numba"] = "auto"  # EFGM-fast / RKPM / MLS-RK core
    # --- kernel parameters
    gauss_k: int = 1  # exponent k of gauss1/gauss2 (1.21)-(1.22)
    gauss_c: float = 0.6  # gauss1 width c_I relative to the radius (Fig. 1.6)
    gauss_gamma: float = 0.6  # gauss2 radius / width ratio (thesis h_max in (1.22), Fig. 1.6)
    conic_k: int = 3  # conic exponent (Fig. 1.6)
    rbf_c: float = 0.5  # MQ / IMQ shape parameter c (Fig. 1.22)
    rbf_beta: float = 1.0  # MQ / IMQ / TPS exponent beta (Fig. 1.22)
    rbf_b: float = 2.0  # Gaussian RBF exp(-b r^2) (Fig. 1.22)
    wendland_dim: int = 0  # 0: use the space dimension for l = floor(d/2) + s + 1
    # --- singular / interpolating weights
    singular_weights: Literal["none", "laouar"] = "none"  # Laouar (1.43) on hull nodes
    laouar_power: float = 2.0  # W / r^power; thesis (1.43) reads power 1 (see mls.py)
    # --- method options
    hp_order: int = 2  # h-p clouds secondary basis order (> basis_order)
    sph_volume: Literal["auto", "trapezoid", "shepard"] = "auto"  # (1.86) 1D | (1.87)
    rki_primitive: Literal["breitkopf", "chen"] = "breitkopf"  # N_I of RKI (1.113)
    rbf_augment: int = 1  # polynomial order appended in RPIM (-1: none)
    pim_remedy: Literal["none", "rpim", "perturb", "rotate", "mta"] = "none"
    pim_epsilon: float = 0.1  # random node displacement factor (2.20)
    seed: int = 0  # random generator seed (PIM remedies)
    pim_basis: Literal["complete", "pascal"] = "complete"  # basis_order on m nearest | m = N_xi
    cpum_ratio: float = 0.4  # C-PUM Shepard radius / support radius (see cpum.py)
    cpum_alpha: Literal["thesis", "minnorm"] = "thesis"  # extra star coefficients (1.151) | lsq
    cpum_scale: Literal["star", "pair"] = "star"  # one scale per star | |x_J - x_I| (1.145)

    def check(self) -> None:
        """Raise :class:`InputError` naming a bad value and how to fix it."""

        def bad(key: str, fix: str) -> InputError:
            return InputError(f"meshfree setting {key}={getattr(self, key)!r} is invalid: {fix}")

        if self.method not in METHODS:
            raise bad("method", f"choose one of {', '.join(METHODS)}")
        if self.kernel not in KERNELS:
            raise bad("kernel", f"choose one of {', '.join(KERNELS)}")
        if not self.support > 0:
            raise bad("support", "give a positive radius factor, e.g. support=2.0")
        if self.support_shape not in ("radial", "rectangular"):
            raise bad("support_shape", "choose radial or rectangular")
        if self.basis_order not in (0, 1, 2):
            raise bad("basis_order", "choose 0 (constant), 1 (linear) or 2 (quadratic)")
        if self.derivatives not in ("full", "fast"):
            raise bad("derivatives", "choose full or fast")
        if self.batch_size < 1:
            raise bad("batch_size", "give a positive number of points per batch")
        if self.support_k < 1:
            raise bad("support_k", "give k >= 1 (the thesis uses 2 or 3)")
        if self.radius < 0 or any(r <= 0 for r in self.radius_axes):
            raise bad("radius", "radii must be positive (0 means: use support * c_I)")
        if self.neighbor_mode not in ("radius", "nearest"):
            raise bad("neighbor_mode", "choose radius or nearest")
        if self.nearest_count < 0:
            raise bad("nearest_count", "give a count >= 0 (0: automatic)")
        if not self.max_condition > 1:
            raise bad("max_condition", "give a bound > 1, e.g. 1e12")
        if self.gauss_k < 1 or not self.gauss_c > 0 or not self.gauss_gamma > 0:
            raise bad("gauss_k", "gauss_k >= 1, gauss_c > 0 and gauss_gamma > 0")
        if self.conic_k < 1:
            raise bad("conic_k", "give an exponent >= 1")
        if self.method == "hpclouds" and not self.basis_order < self.hp_order <= 4:
            raise bad(
                "hp_order", f"give basis_order < hp_order <= 4 (basis_order={self.basis_order})"
            )
        if self.singular_weights not in ("none", "laouar"):
            raise bad("singular_weights", "choose none or laouar")
        if not self.laouar_power > 0:
            raise bad("laouar_power", "give a positive exponent")
        for key, allowed in (
            ("backend", ("auto", "numpy", "numba")),
            ("rki_primitive", ("breitkopf", "chen")),
            ("sph_volume", ("auto", "trapezoid", "shepard")),
        ):
            if getattr(self, key) not in allowed:
                raise bad(key, f"choose one of {', '.join(allowed)}")


#: Unit, range and meaning of every :class:`MeshfreeSettings` key (``--set``, ``list SCENE``);
#: read by :func:`dolfinx_meshfree.params.check_values` before any computation.
MESHFREE_SPECS: dict[str, dict] = {
    "kernel": {"meaning": "weight / kernel function (docs/methods.md)", "choices": tuple(KERNELS)},
    "support": {"range": "(0, 100]", "meaning": "radius factor: h_I = support x c_I (1.23)"},
    "support_shape": {"meaning": "radial or rectangular supports"},
    "basis_order": {"range": "[0, 2]", "meaning": "polynomial basis order (0, 1, 2)"},
    "interpolating": {"meaning": "Breitkopf modified weights (1.44): interpolating MLS/RK"},
    "derivatives": {"meaning": "EFGM derivatives: full (1.54)-(1.56) or fast LU (1.58)-(1.62)"},
    "batch_size": {"range": "[1, 1e7]", "meaning": "evaluation points per batch (memory)"},
    "auto_enlarge": {"meaning": "enlarge supports at singular points instead of stopping"},
    "support_k": {"range": "[1, 50]", "meaning": "c_I = distance to the k-th nearest node"},
    "radius": {"unit": "m", "range": "[0, 1e5]",
               "meaning": "> 0: one absolute support radius (overrides support)"},
    "radius_axes": {"unit": "m", "range": "(0, 1e5]",
                    "meaning": "absolute per-axis radii (rectangular supports)"},
    "neighbor_mode": {"meaning": "radius, or nearest (supports cover the nearest nodes)"},
    "nearest_count": {"range": "0 or [1, 1000]",
                      "meaning": "nodes per point, neighbor_mode=nearest (0: automatic)"},
    "max_condition": {"range": "(1, 1e300]", "meaning": "condition bound of a singular point"},
    "backend": {"meaning": "compiled (numba) or numpy core"},
    "gauss_k": {"range": "[1, 20]", "meaning": "exponent k of gauss1/gauss2 (1.21)-(1.22)"},
    "gauss_c": {"range": "(0, 100]", "meaning": "gauss1 width relative to the radius"},
    "gauss_gamma": {"range": "(0, 100]", "meaning": "gauss2 radius / width ratio (1.22)"},
    "conic_k": {"range": "[1, 20]", "meaning": "conic exponent"},
    "rbf_c": {"range": "(0, 1e3]", "meaning": "MQ / IMQ shape parameter c"},
    "rbf_beta": {"range": "[-10, 10]", "meaning": "MQ / IMQ / TPS exponent beta"},
    "rbf_b": {"range": "(0, 1e3]", "meaning": "Gaussian RBF exp(-b r^2)"},
    "wendland_dim": {"range": "[0, 3]", "meaning": "Wendland l = floor(d/2) + s + 1 (0: space d)"},
    "singular_weights": {"meaning": "Laouar singular weights (1.43) on hull nodes"},
    "laouar_power": {"range": "(0, 10]", "meaning": "Laouar W / r^power"},
    "hp_order": {"range": "[1, 4]", "meaning": "h-p clouds secondary order (> basis_order)"},
    "sph_volume": {"meaning": "SPH nodal volumes (1.86) 1D | (1.87)"},
    "rki_primitive": {"meaning": "RKI primitive N_I (1.113)"},
    "rbf_augment": {"range": "[-1, 2]", "meaning": "RPIM polynomial order appended (-1: none)"},
    "pim_remedy": {"meaning": "PIM singular-matrix remedy (thesis §2.2.4)"},
    "pim_epsilon": {"range": "(0, 0.5]", "meaning": "PIM perturb remedy: node shift factor (2.20)"},
    "seed": {"range": "[0, 4294967295]", "meaning": "random seed (PIM remedies)"},
    "pim_basis": {"meaning": "PIM basis: complete order on m nearest | m = N_xi"},
    "cpum_ratio": {"range": "(0, 1)", "meaning": "C-PUM Shepard radius / support radius"},
    "cpum_alpha": {"meaning": "C-PUM extra star coefficients (1.151) | least squares"},
    "cpum_scale": {"meaning": "C-PUM scale: one per star | |x_J - x_I| (1.145)"},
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
    """The registered function of method ``name``; InputError if unknown or not installed."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if name in METHODS:
        raise InputError(
            f"meshfree method {name!r} is not installed yet (its module is missing); "
            f"available: {', '.join(sorted(_REGISTRY))}"
        )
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
