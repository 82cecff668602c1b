"""Multiscale and multilevel tools above the dispatcher: RK scales, multilevel CSRBF.

They evaluate shape functions through :func:`~dolfinx_meshfree.meshfree.api.shape_functions`
at several scales, so they sit above the dispatcher (the method modules below it never import
it): the reproducing-kernel multiscale (wavelet) decomposition of thesis (1.116)-(1.121) and the
hierarchical CSRBF interpolation of thesis Tabl. 1.2.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshfree.api import replace, shape_functions
from dolfinx_meshfree.meshfree.kernels_rbf import COMPACT_RBFS, RBF_KERNELS
from dolfinx_meshfree.meshfree.settings import MeshfreeSettings

__all__ = [
    "MultilevelCSRBF",
    "get_kernel_by_name",
    "multilevel_csrbf_eval",
    "multilevel_csrbf_fit",
    "multiscale_decomposition",
]

Array = npt.NDArray[np.float64]


def multiscale_decomposition(
    nodes: Array,
    values: Array,
    points: Array,
    settings: MeshfreeSettings,
    levels: int,
) -> tuple[Array, Array]:
    """Multi-scale split of the RK approximation, thesis (1.116)-(1.121).

    P^{2^i h} u is the RK approximation with dilation 2^i h (support * 2^i); the wavelet part
    Q^{2^i h} u = P^{2^(i-1) h} u - P^{2^i h} u (1.119)-(1.121), so that
    P^h u = P^{2^levels h} u + sum_{i=1..levels} Q^{2^i h} u exactly.

    Args:
        nodes: Nodes (N, d).
        values: Nodal parameters u_I, shape (N,).
        points: Where to evaluate, (nq, d).
        settings: The RK method settings at the finest scale h.
        levels: Number of dilations k.

    Returns:
        coarse (nq,) = P^{2^k h} u and details (k, nq) with details[i-1] = Q^{2^i h} u.
    """
    proj = []
    for i in range(levels + 1):  # scales, not points
        s = replace(
            settings,
            support=settings.support * 2**i,
            radius=settings.radius * 2**i,
            radius_axes=tuple(r * 2**i for r in settings.radius_axes),
        )
        proj.append(shape_functions(nodes, points, s, gradient=False).phi @ values)
    details = np.array([proj[i - 1] - proj[i] for i in range(1, levels + 1)])
    return proj[-1], details.reshape(levels, points.shape[0])


# --------------------------------------------------------------------------- multilevel CSRBF
@dataclass(frozen=True)
class MultilevelCSRBF:
    """Multilevel CSRBF interpolant of Tabl. 1.2: u^h = sum_k sum_{I in S_k} a_kI B_k(x).

    B_k(x) is B(||x - x_I|| / rho_k) ("csrbf" variant) or the MLS/RBF shape function of node I
    on S_k with support rho_k ("mls" variant, then a_kI = r_k(x_I)).

    Attributes:
        centres: Node coordinates of each level S_k, shapes (N_k, d).
        coefficients: alpha of each level, shapes (N_k,).
        radii: CSRBF support radius rho_k of each level.
        kernel: Name of the compactly supported RBF.
        dim: Space dimension used for the Wendland exponent.
        variant: "csrbf" (interpolation) or "mls" (MLS/RBF quasi-interpolation).
        basis_order: MLS/RBF basis order of the "mls" variant.
    """

    centres: tuple[Array, ...]
    coefficients: tuple[Array, ...]
    radii: tuple[float, ...]
    kernel: str
    dim: int
    variant: str = "csrbf"
    basis_order: int = 1


def _kernel_matrix(
    x: Array, centres: Array, rho: float, kernel
) -> tuple[sp.csr_array, tuple[sp.csr_array, ...]]:  # noqa: ANN001
    """Sparse B(||x_q - c_I|| / rho) (nq, N) and its x-gradients (d arrays)."""
    pairs = cKDTree(centres).sparse_distance_matrix(cKDTree(x), rho, output_type="ndarray")
    i, q, dist = pairs["i"], pairs["j"], pairs["v"]
    keep = dist < rho
    i, q, dist = i[keep], q[keep], dist[keep]
    b, db = kernel(dist / rho)
    shape = (x.shape[0], centres.shape[0])
    mat = sp.csr_array(sp.coo_array((b, (q, i)), shape=shape).tocsr())
    with np.errstate(divide="ignore", invalid="ignore"):
        fac = np.where(dist > 0, db / (rho * dist), 0.0)
    grads = tuple(
        sp.csr_array(sp.coo_array((fac * (x[q, j] - centres[i, j]), (q, i)), shape=shape).tocsr())
        for j in range(x.shape[1])  # d <= 3
    )
    return mat, grads


def _level_operator(fit: MultilevelCSRBF, x: Array, c: Array, rho: float):  # noqa: ANN202
    """Values (nq, N_k) and gradients (d arrays) of level functions B_k at x."""
    if fit.variant == "csrbf":
        return _kernel_matrix(x, c, rho, get_kernel_by_name(fit.kernel, fit.dim))
    s = MeshfreeSettings(
        method="mlsrbf", kernel=fit.kernel, radius=rho, basis_order=fit.basis_order
    )
    sf = shape_functions(c, x, s)
    return sf.phi, sf.dphi


def multilevel_csrbf_eval(fit: MultilevelCSRBF, x: Array) -> tuple[Array, Array]:
    """Evaluate a multilevel CSRBF approximant and its gradient at points x (nq, d)."""
    u = np.zeros(x.shape[0])
    du = np.zeros(x.shape)
    for c, a, rho in zip(fit.centres, fit.coefficients, fit.radii, strict=True):  # levels
        mat, grads = _level_operator(fit, x, c, rho)
        u += mat @ a
        for j, g in enumerate(grads):  # d <= 3
            du[:, j] += g @ a
    return u, du


def get_kernel_by_name(name: str, dim: int):  # noqa: ANN201
    """Compactly supported RBF ``name`` with the Wendland exponent for dimension ``dim``."""
    if name not in COMPACT_RBFS:
        raise InputError(f"multilevel CSRBF needs one of {', '.join(sorted(COMPACT_RBFS))}")
    fn = RBF_KERNELS[name]
    return (lambda r: fn(r, dim=dim)) if name.startswith("wendland") else fn


def multilevel_csrbf_fit(
    nodes: Array,
    values: Array,
    levels: Sequence[npt.NDArray[np.int64]],
    radii: Sequence[float],
    kernel: str = "wendland-c2",
    variant: str = "csrbf",
    basis_order: int = 1,
) -> MultilevelCSRBF:
    """Hierarchical (multilevel) CSRBF interpolation, thesis Tabl. 1.2 (Floater-Iske, Fasshauer).

    For k = 1..K, on the nested set S_k: approximate the residual r_k = u - u_{k-1}^h from its
    values at the nodes of S_k, then u_k^h = u_{k-1}^h + r_k.  Variant "csrbf": interpolate
    with a CSRBF of support rho_k (sparse SPD system, solved with scipy's sparse LU).  Variant
    "mls" (the table's second line, read as Fasshauer's multilevel quasi-interpolation):
    r_k(x) = sum_I r_k(x_I) phi_I(x) with MLS/RBF shape functions of support rho_k on S_k.
    The thesis does not say how rho_k varies; the usual choice
    (and the recommendation here) is to halve it per level with the node spacing.

    Args:
        nodes: All nodes S_K, shape (N, d).
        values: u(x_I) at all nodes, shape (N,).
        levels: Index arrays into ``nodes`` of S_1 ⊂ S_2 ⊂ ... (the last should be all nodes).
        radii: Support radius rho_k of each level.
        kernel: Compactly supported RBF name.
        variant: "csrbf" or "mls".
        basis_order: MLS/RBF basis order ("mls" only).

    Returns:
        The fitted approximant; with "csrbf" it interpolates ``values`` exactly at the last
        level's nodes.

    Raises:
        InputError: levels and radii differ in length, or the sets are not nested.
    """
    if variant not in ("csrbf", "mls"):
        raise InputError(f"multilevel variant {variant!r}: choose 'csrbf' or 'mls'")
    if len(levels) != len(radii) or not levels:
        raise InputError(f"give one radius per level: {len(levels)} levels, {len(radii)} radii")
    for a, b in zip(levels[:-1], levels[1:], strict=True):
        if not np.all(np.isin(a, b)):
            raise InputError("multilevel CSRBF needs nested node sets S_1 ⊂ S_2 ⊂ ... ⊂ S_K")
    d = nodes.shape[1]
    fn = get_kernel_by_name(kernel, d)
    centres: list[Array] = []
    coefs: list[Array] = []
    for idx, rho in zip(levels, radii, strict=True):  # levels, not points
        c = nodes[np.asarray(idx)]
        done = len(centres)
        partial_fit = MultilevelCSRBF(
            tuple(centres), tuple(coefs), tuple(radii[:done]), kernel, d, variant, basis_order
        )
        prev = multilevel_csrbf_eval(partial_fit, c)[0] if centres else 0.0
        residual = values[np.asarray(idx)] - prev
        if variant == "csrbf":
            mat, _ = _kernel_matrix(c, c, float(rho), fn)
            coefs.append(spla.spsolve(sp.csc_matrix(mat), residual))
        else:
            coefs.append(residual)
        centres.append(c)
    return MultilevelCSRBF(
        tuple(centres),
        tuple(coefs),
        tuple(float(r) for r in radii),
        kernel,
        d,
        variant,
        basis_order,
    )
