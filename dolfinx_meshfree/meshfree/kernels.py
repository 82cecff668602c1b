"""Window (weight) functions of the MLS and RKM families, thesis (1.21)-(1.28).

Every kernel maps the normalised distance r = ||x - x_I|| / h_I (r >= 0) to ``(W, dW/dr)``
and is zero for r >= 1.  The compactly supported and global RBFs (wendland-*, buhmann, mq, imq,
gaussian-rbf, tps) live in ``kernels_rbf.py``; :func:`get_kernel` serves both; the names are
in ``settings.py``.

:func:`window` turns a kernel into the weights W_I(x_q) and their x-gradients for padded
neighbour lists, for radial supports (chain rule through r) and rectangular supports (the
tensor product (1.8)).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshfree import kernels_rbf
from dolfinx_meshfree.meshfree.neighbors import Neighbors
from dolfinx_meshfree.meshfree.settings import (
    COMPACT_KERNELS,
    KERNELS,
    WINDOW_KERNELS,
    MeshfreeSettings,
)

__all__ = [
    "COMPACT_KERNELS",
    "KERNELS",
    "WINDOW_KERNELS",
    "conic",
    "gauss1",
    "gauss2",
    "get_kernel",
    "quartic",
    "sinusoidal",
    "spline1",
    "spline2",
    "window",
]

Array = npt.NDArray[np.float64]
Kernel = Callable[[Array], tuple[Array, Array]]

def _inside(r: Array) -> npt.NDArray[np.bool_]:
    return r < 1.0


def gauss1(r: Array, k: int = 1, c: float = 0.6) -> tuple[Array, Array]:
    """Exponential weight W = exp(-(r/c)^(2k)), thesis (1.21); zero for r >= 1.

    Not zero at r = 1, so W (and the shape functions) jump at the support edge.
    Fig. 1.6 uses k = 1, c = 0.6.
    """
    r = np.asarray(r, float)
    s = (r / c) ** (2 * k)
    w = np.exp(-s)
    dw = -(2 * k / c) * (r / c) ** (2 * k - 1) * w
    inside = _inside(r)
    return np.where(inside, w, 0.0), np.where(inside, dw, 0.0)


def gauss2(r: Array, k: int = 1, gamma: float = 0.6) -> tuple[Array, Array]:
    """Truncated Gaussian, thesis (1.22) as reconstructed (the only reading with W(1) = 0).

    W = [exp(-(gamma r)^(2k)) - exp(-gamma^(2k))] / [1 - exp(-gamma^(2k))], W(0) = 1, W(1) = 0.
    ``gamma`` is the ratio support radius / Gaussian width (the thesis's h_max in (1.22);
    Belytschko's d_m / c).  Fig. 1.6 uses k = 1, gamma = 0.6.
    """
    r = np.asarray(r, float)
    tail = np.exp(-(gamma ** (2 * k)))
    e = np.exp(-((gamma * r) ** (2 * k)))
    w = (e - tail) / (1.0 - tail)
    dw = -2 * k * gamma ** (2 * k) * r ** (2 * k - 1) * e / (1.0 - tail)
    inside = _inside(r)
    return np.where(inside, w, 0.0), np.where(inside, dw, 0.0)


def conic(r: Array, k: int = 3) -> tuple[Array, Array]:
    """Conic weight W = 1 - r^k, thesis (1.24); k = 1 has a kink at the node. Fig. 1.6: k = 3."""
    r = np.asarray(r, float)
    inside = _inside(r)
    return np.where(inside, 1.0 - r**k, 0.0), np.where(inside, -k * r ** (k - 1), 0.0)


def sinusoidal(r: Array) -> tuple[Array, Array]:
    """Sinusoidal weight W = (1 + cos(pi r)) / 2, thesis (1.25)."""
    r = np.asarray(r, float)
    inside = _inside(r)
    return (
        np.where(inside, 0.5 * (1.0 + np.cos(np.pi * r)), 0.0),
        np.where(inside, -0.5 * np.pi * np.sin(np.pi * r), 0.0),
    )


def spline1(r: Array) -> tuple[Array, Array]:
    """Cubic spline with W(0) = 1, thesis (1.26): 1 - 6r^2 + 6r^3 (r <= 1/2), 2(1-r)^3."""
    r = np.asarray(r, float)
    near = r <= 0.5
    w = np.where(near, 1.0 - 6.0 * r**2 + 6.0 * r**3, 2.0 * (1.0 - r) ** 3)
    dw = np.where(near, 6.0 * r * (3.0 * r - 2.0), -6.0 * (1.0 - r) ** 2)
    inside = _inside(r)
    return np.where(inside, w, 0.0), np.where(inside, dw, 0.0)


def spline2(r: Array) -> tuple[Array, Array]:
    """Cubic B-spline with W(0) = 2/3, thesis (1.27): 2/3 - 4r^2 + 4r^3, (4/3)(1-r)^3."""
    r = np.asarray(r, float)
    near = r <= 0.5
    w = np.where(near, 2.0 / 3.0 - 4.0 * r**2 + 4.0 * r**3, 4.0 / 3.0 * (1.0 - r) ** 3)
    dw = np.where(near, 12.0 * r**2 - 8.0 * r, -4.0 * (1.0 - r) ** 2)
    inside = _inside(r)
    return np.where(inside, w, 0.0), np.where(inside, dw, 0.0)


def quartic(r: Array) -> tuple[Array, Array]:
    """Quartic spline W = 1 - 6r^2 + 8r^3 - 3r^4, thesis (1.28); W, W', W'' vanish at r = 1.

    Evaluated in the factored form (1 - r)^3 (1 + 3r), which has no cancellation near r = 1.
    """
    r = np.minimum(np.asarray(r, float), 1.0)
    t = 1.0 - r
    return t**3 * (1.0 + 3.0 * r), -12.0 * r * t**2


def get_kernel(name: str, settings: MeshfreeSettings, dim: int = 3) -> Kernel:
    """The kernel ``name`` with its parameters from ``settings`` bound: r -> (W, dW/dr).

    ``dim`` is the space dimension, used by the Wendland exponent (``kernels_rbf``).

    Raises:
        InputError: unknown kernel name.
    """
    windows: dict[str, Kernel] = {
        "gauss1": partial(gauss1, k=settings.gauss_k, c=settings.gauss_c),
        "gauss2": partial(gauss2, k=settings.gauss_k, gamma=settings.gauss_gamma),
        "conic": partial(conic, k=settings.conic_k),
        "sinusoidal": sinusoidal,
        "spline1": spline1,
        "spline2": spline2,
        "quartic": quartic,
    }
    if name in windows:
        return windows[name]
    if name not in KERNELS:
        raise InputError(f"unknown kernel {name!r}; choose one of {', '.join(KERNELS)}")
    return kernels_rbf.get_kernel(name, settings, dim)


def window(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, kernel: Kernel
) -> tuple[Array, Array]:
    """Weights W_I(x_q) and gradients dW_I/dx_q for padded neighbour lists, (1.5)-(1.8).

    Radial supports: r = ||x - x_I|| / h_I and dW/dx = W'(r) (x - x_I) / (h_I^2 r) (0 at r = 0).
    Rectangular supports: W = prod_j W(r_j), r_j = |x_j - x_Ij| / h_Ij, thesis (1.8).

    Args:
        points: Evaluation points, shape (nq, d).
        nodes: Nodes, shape (N, d).
        nbr: Padded neighbours, index shape (nq, m).
        radii: (N,) radial or (N, d) rectangular.
        kernel: r -> (W, dW/dr).

    Returns:
        w (nq, m) and dw (nq, m, d); zero in padded slots.
    """
    idx = nbr.safe_index
    delta = points[:, None, :] - nodes[idx]  # (nq, m, d) = x - x_I
    mask = nbr.mask
    if radii.ndim == 1:
        h = radii[idx]
        r = np.sqrt(np.einsum("qmd,qmd->qm", delta, delta)) / h
        w, dw = kernel(r)
        # at r = 0, delta = 0, so any finite factor gives the (sub)gradient 0
        fac = dw / (h * h * np.where(r > 0, r, 1.0))
        grad = fac[..., None] * delta
    else:
        h = radii[idx]  # (nq, m, d)
        rj = np.abs(delta) / h
        wj, dwj = kernel(rj)
        w = np.prod(wj, axis=-1)
        d = delta.shape[-1]
        grad = np.empty_like(delta)
        for i in range(d):  # d <= 3
            others = np.prod(np.delete(wj, i, axis=-1), axis=-1) if d > 1 else 1.0
            grad[..., i] = dwj[..., i] * np.sign(delta[..., i]) / h[..., i] * others
    w = w * mask
    grad *= mask[..., None]
    return w, grad
