"""Seeded node clouds and helpers shared by the meshfree tests."""

from __future__ import annotations

import numpy as np

from dolfinx_meshfree.meshfree import MeshfreeSettings, shape_functions
from dolfinx_meshfree.meshfree.mls import basis


def cloud(d: int, seed: int, kind: str = "irregular", n: int | None = None) -> np.ndarray:
    """Nodes on [0, 1]^d: a regular grid, or the grid randomly perturbed by up to 30% h."""
    per = n or {1: 13, 2: 8, 3: 5}[d]
    g = np.linspace(0.0, 1.0, per)
    nodes = np.stack(np.meshgrid(*([g] * d), indexing="ij"), axis=-1).reshape(-1, d)
    if kind == "irregular":
        rng = np.random.default_rng(seed)
        h = 1.0 / (per - 1)
        inner = np.all((nodes > 1e-9) & (nodes < 1 - 1e-9), axis=1)
        nodes[inner] += rng.uniform(-0.3 * h, 0.3 * h, size=(inner.sum(), d))
    return nodes


def interior_points(d: int, seed: int, n: int = 12, margin: float = 0.05) -> np.ndarray:
    """Random points in [margin, 1 - margin]^d."""
    rng = np.random.default_rng(seed + 1000)
    return rng.uniform(margin, 1.0 - margin, size=(n, d))


def reproduction_error(nodes, points, settings, order) -> tuple[float, float]:
    """max |sum phi p(x_I) - p(x)| and max |sum dphi p(x_I) - dp(x)| relative to |p|."""
    sf = shape_functions(nodes, points, settings)
    P, _ = basis(nodes, order)
    Pq, dPq = basis(points, order)
    scale = max(1.0, np.abs(Pq).max())
    e0 = np.abs(sf.phi @ P - Pq).max() / scale
    e1 = max(
        np.abs(sf.dphi[j] @ P - dPq[..., j]).max() / max(1.0, np.abs(dPq).max())
        for j in range(nodes.shape[1])
    )
    return e0, e1


def reproduction_error_scaled(nodes, points, settings, order) -> tuple[float, float]:
    """Relative errors of sum phi p(x_I) = p(x) and sum dphi p(x_I) = dp(x).

    Relative to the scale of the sums, max(|target|, sum_I |phi_I| |p(x_I)|), i.e. to the size
    of the terms that cancel (not to |dp|, which may be ~0 while the terms are ~1/h).
    """
    sf = shape_functions(nodes, points, settings)
    P, _ = basis(nodes, order)
    Pq, dPq = basis(points, order)
    absP = np.abs(P)

    def rel(A, target):
        scale = np.maximum(np.abs(target), abs(A) @ absP)
        return float((np.abs(A @ P - target) / np.maximum(scale, 1e-300)).max())

    e0 = rel(sf.phi, Pq)
    e1 = max(rel(sf.dphi[j], dPq[..., j]) for j in range(nodes.shape[1]))
    return e0, e1


def fd_error(nodes, points, settings, step: float = 1e-6) -> float:
    """max |central FD - dphi| / max |dphi| over all points, nodes and directions."""
    sf = shape_functions(nodes, points, settings)
    d = nodes.shape[1]
    err, scale = 0.0, 0.0
    for j in range(d):
        e = np.zeros(d)
        e[j] = step
        fp = shape_functions(nodes, points + e, settings, gradient=False).phi.toarray()
        fm = shape_functions(nodes, points - e, settings, gradient=False).phi.toarray()
        D = sf.dphi[j].toarray()
        err = max(err, np.abs((fp - fm) / (2 * step) - D).max())
        scale = max(scale, np.abs(D).max())
    return err / scale


def settings(**kw) -> MeshfreeSettings:
    """MeshfreeSettings with a comfortable default support for the test clouds."""
    kw.setdefault("support", 2.2)
    return MeshfreeSettings(**kw)
