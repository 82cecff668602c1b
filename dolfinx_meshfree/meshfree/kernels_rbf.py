"""Radial basis functions: Wendland and Buhmann CSRBFs, MQ, IMQ, Gaussian and thin-plate spline.

Thesis Ch. 1 section 1.7: global RBFs (1.174)-(1.176) and compactly supported RBFs
(1.185)-(1.194).  Every kernel maps a radius ``r >= 0`` to ``(B, dB/dr)``:

* compactly supported RBFs (``wendland-c0/c2/c4/c6``, ``buhmann``) take the *normalised*
  distance r = ||x - x_I|| / h and vanish for r >= 1;
* global RBFs (``mq``, ``imq``, ``gaussian-rbf``, ``tps``) take the *absolute* distance
  r = ||x - x_I|| (their shape parameters c, b are lengths / inverse squared lengths, as in the
  thesis, which uses c = 0.5 and b = 2 on unit-size patches).

Wendland functions (1.186)-(1.189) are B_{l,s}, C^{2s}, positive definite on R^d when
l >= floor(d/2) + s + 1.  **Deviation from the thesis:** the thesis (Figs 1.24-1.25 and Ch. 2,
L7103) takes d = 1, i.e. l = s + 1 (its "Wendland C2" is (1 - r)^3 (3r + 1)), and uses it in 2D,
where it is not guaranteed positive definite.  Here l is chosen from ``settings.wendland_dim``
(0: the space dimension passed by the caller, default 3, which gives l = s + 2 and positive
definiteness in 1D, 2D and 3D); ``wendland_dim=1`` restores the thesis's functions.  The
derivative identities (1.190)-(1.193) were checked symbolically; the normalisation is B(0) = 1
(Wendland functions are defined up to a constant factor, which cancels in every method).

Buhmann's function (1.194) is B = 1/6 - 2r^2 + 16/3 r^3 - 7/2 r^4 + 2 r^4 log r (Buhmann 2001
divided by 6), B(1) = B'(1) = 0; kept with the thesis's scaling B(0) = 1/6.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError

if TYPE_CHECKING:
    from dolfinx_meshfree.meshfree.settings import MeshfreeSettings

__all__ = [
    "COMPACT_RBFS",
    "RBF_KERNELS",
    "buhmann",
    "gaussian_rbf",
    "get_kernel",
    "imq",
    "mq",
    "tps",
    "wendland",
    "wendland_c0",
    "wendland_c2",
    "wendland_c4",
    "wendland_c6",
    "wendland_l",
]

Array = npt.NDArray[np.float64]
Kernel = Callable[[Array], tuple[Array, Array]]


def wendland_l(s: int, dim: int) -> int:
    """Smallest exponent l = floor(d/2) + s + 1 making B_{l,s} positive definite on R^d."""
    return dim // 2 + s + 1


def _ipow(t: Array, n: int) -> Array:
    """t**n for a small integer n >= 0 by repeated squaring."""
    out = np.ones_like(t)
    base = t
    while n:
        if n & 1:
            out = out * base
        n >>= 1
        if n:
            base = base * base
    return out


def wendland(r: Array, s: int, l: int) -> tuple[Array, Array]:  # noqa: E741
    """Wendland CSRBF B_{l,s}(r) and dB/dr, thesis (1.186)-(1.193); zero for r >= 1.

    Args:
        r: Normalised distance, any shape.
        s: Smoothness index (B is C^{2s}), 0..3.
        l: Exponent; positive definite on R^d for l >= floor(d/2) + s + 1.

    Returns:
        (B, dB/dr), both with the shape of ``r``.
    """
    r = np.minimum(np.asarray(r, dtype=float), 1.0)
    t = 1.0 - r
    if s == 0:  # (1.186), (1.190)
        tl1 = _ipow(t, l - 1)
        return tl1 * t, -l * tl1 if l > 1 else np.where(r < 1.0, -1.0, 0.0)
    tl = _ipow(t, l)  # integer powers by multiplication (numpy's float ** int is slow)
    if s == 1:  # (1.187), (1.191)
        return tl * t * ((l + 1) * r + 1.0), -(l + 1) * (l + 2) * r * tl
    p1 = (l + 1) * r + 1.0
    p2 = 1.0 + (l + 2) * r + (l * l + 4 * l + 3) * r * r / 3.0
    if s == 2:  # (1.188), (1.192) read as dB_{l,2}/dr = -(l+3)(l+4)/3 r B_{l,1}
        tl1 = tl * t
        return tl1 * t * p2, -(l + 3) * (l + 4) / 3.0 * r * tl1 * p1
    if s == 3:  # (1.189), (1.193) read as dB_{l,3}/dr = -(l+5)(l+6)/5 r B_{l,2}
        p3 = 1.0 + r * (
            (l + 3)
            + r * ((2 * l * l + 12 * l + 15) / 5.0 + r * (l**3 + 9 * l * l + 23 * l + 15) / 15.0)
        )
        tl2 = tl * t * t
        return tl2 * t * p3, -(l + 5) * (l + 6) / 5.0 * r * tl2 * p2
    raise InputError(f"Wendland smoothness s={s} is not available; choose 0, 1, 2 or 3")


def wendland_c0(r: Array, dim: int = 3) -> tuple[Array, Array]:
    """Wendland C0, B_{l,0} = (1 - r)^l with l = floor(dim/2) + 1, (1.186)."""
    return wendland(r, 0, wendland_l(0, dim))


def wendland_c2(r: Array, dim: int = 3) -> tuple[Array, Array]:
    """Wendland C2, B_{l,1} = (1 - r)^(l+1) ((l+1) r + 1), l = floor(dim/2) + 2, (1.187)."""
    return wendland(r, 1, wendland_l(1, dim))


def wendland_c4(r: Array, dim: int = 3) -> tuple[Array, Array]:
    """Wendland C4, B_{l,2} with l = floor(dim/2) + 3, (1.188)."""
    return wendland(r, 2, wendland_l(2, dim))


def wendland_c6(r: Array, dim: int = 3) -> tuple[Array, Array]:
    """Wendland C6, B_{l,3} with l = floor(dim/2) + 4, (1.189)."""
    return wendland(r, 3, wendland_l(3, dim))


def buhmann(r: Array) -> tuple[Array, Array]:
    """Buhmann CSRBF (1.194), B = 1/6 - 2r^2 + 16/3 r^3 - 7/2 r^4 + 2 r^4 log r; zero r >= 1.

    dB/dr = -4r + 16 r^2 - 12 r^3 + 8 r^3 log r (vanishes at r = 0 and r = 1).
    """
    r = np.minimum(np.asarray(r, dtype=float), 1.0)
    logr = np.log(np.where(r > 0.0, r, 1.0))
    b = 1.0 / 6.0 - 2.0 * r**2 + 16.0 / 3.0 * r**3 - 3.5 * r**4 + 2.0 * r**4 * logr
    db = -4.0 * r + 16.0 * r**2 - 12.0 * r**3 + 8.0 * r**3 * logr
    return b, db


def mq(r: Array, c: float = 0.5, beta: float = 1.0) -> tuple[Array, Array]:
    """Multiquadric B = (r^2 + c^2)^(beta/2), conditionally PD of order ceil(beta/2), (1.175).

    The thesis (Fig. 1.22, Ch. 2 L7759) uses beta = 1, c = 0.5; r is the absolute distance.
    """
    r = np.asarray(r, dtype=float)
    q = r * r + c * c
    return q ** (0.5 * beta), beta * r * q ** (0.5 * beta - 1.0)


def imq(r: Array, c: float = 0.5, beta: float = 1.0) -> tuple[Array, Array]:
    """Inverse multiquadric B = (r^2 + c^2)^(-beta/2), positive definite, (1.175).

    The extracted text says "generally beta = 0" (a constant, useless); we default to the
    standard IMQ beta = 1.
    """
    r = np.asarray(r, dtype=float)
    q = r * r + c * c
    return q ** (-0.5 * beta), -beta * r * q ** (-0.5 * beta - 1.0)


def gaussian_rbf(r: Array, b: float = 2.0) -> tuple[Array, Array]:
    """Gaussian RBF B = exp(-b r^2), positive definite, (1.174); Fig. 1.22 uses b = 2."""
    r = np.asarray(r, dtype=float)
    e = np.exp(-b * r * r)
    return e, -2.0 * b * r * e


def tps(r: Array, beta: float = 1.0) -> tuple[Array, Array]:
    """Thin-plate spline / polyharmonic RBF, (1.176), sign-normalised to be CPD.

    beta even: B = (-1)^(1 + beta/2) r^beta log r (CPD of order beta/2 + 1);
    beta not even: B = (-1)^ceil(beta/2) r^beta (CPD of order ceil(beta/2)).
    Fig. 1.22 uses beta = 1, i.e. B = -r (a cone: its x-gradient is undefined at the node,
    where we return 0).
    """
    r = np.asarray(r, dtype=float)
    if float(beta).is_integer() and int(beta) % 2 == 0:
        sign = (-1.0) ** (1 + int(beta) // 2)
        logr = np.log(np.where(r > 0.0, r, 1.0))
        rb1 = r ** (beta - 1.0)
        return sign * r**beta * logr, sign * rb1 * (beta * logr + 1.0)
    sign = (-1.0) ** math.ceil(beta / 2.0)
    db = sign * beta * r ** (beta - 1.0) if beta != 1.0 else np.full_like(r, sign)
    return sign * r**beta, db


#: Kernels of this module under their names (``settings.KERNELS``), default shape parameters.
RBF_KERNELS: dict[str, Callable[..., tuple[Array, Array]]] = {
    "wendland-c0": wendland_c0,
    "wendland-c2": wendland_c2,
    "wendland-c4": wendland_c4,
    "wendland-c6": wendland_c6,
    "buhmann": buhmann,
    "mq": mq,
    "imq": imq,
    "gaussian-rbf": gaussian_rbf,
    "tps": tps,
}

#: Names of the compactly supported RBFs (argument r = distance / radius).
COMPACT_RBFS: frozenset[str] = frozenset(
    {"wendland-c0", "wendland-c2", "wendland-c4", "wendland-c6", "buhmann"}
)


def get_kernel(name: str, settings: MeshfreeSettings, dim: int = 3) -> Kernel:
    """RBF ``name`` with its shape parameters from ``settings`` bound: r -> (B, dB/dr).

    Args:
        name: One of :data:`RBF_KERNELS`.
        settings: Uses ``rbf_c``, ``rbf_beta``, ``rbf_b`` and ``wendland_dim``.
        dim: Space dimension used for the Wendland exponent when ``wendland_dim == 0``
            (default 3: positive definite in 1D, 2D and 3D).

    Raises:
        InputError: ``name`` is not an RBF kernel.
    """
    if name not in RBF_KERNELS:
        raise InputError(f"unknown RBF kernel {name!r}; choose one of {', '.join(RBF_KERNELS)}")
    if name.startswith("wendland"):
        return partial(RBF_KERNELS[name], dim=settings.wendland_dim or dim)
    if name in ("mq", "imq"):
        return partial(RBF_KERNELS[name], c=settings.rbf_c, beta=settings.rbf_beta)
    if name == "gaussian-rbf":
        return partial(gaussian_rbf, b=settings.rbf_b)
    if name == "tps":
        return partial(tps, beta=settings.rbf_beta)
    return RBF_KERNELS[name]
