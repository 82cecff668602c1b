"""Pointwise integrands of small-strain linear elasticity and the TL neo-Hookean solid.

Integrands follow the assembler's convention (:mod:`dolfinx_meshfree.assembly`): residual
``f (nq, c, 1 + d)`` (slot 0: value term f0, slots 1..d: gradient term f1) and tangent
``a (nq, c, 1 + d, c, 1 + d)``. Plane strain is the d = 2 restriction of the 3D law
(eps_zz = 0; sigma_zz = lambda tr eps is kept by :func:`plane_strain_stress`).
"""

from __future__ import annotations

import functools

import numba
import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.materials.hooke import lame_parameters

__all__ = [
    "elasticity_tangent",
    "linear_elastic_residual",
    "neo_hookean_residual_tangent",
    "plane_strain_stress",
]

Array = npt.NDArray[np.float64]


def plane_strain_stress(grad_u: Array, E: float, nu: float) -> Array:
    """Cauchy stress (nq, 3, 3) of small-strain Hooke from Grad u (nq, 2, 2) or (nq, 3, 3)."""
    lmbda, mu = lame_parameters(E, nu)
    d = grad_u.shape[1]
    g = np.zeros((len(grad_u), 3, 3))
    g[:, :d, :d] = grad_u
    eps = 0.5 * (g + np.transpose(g, (0, 2, 1)))
    tr = np.trace(eps, axis1=1, axis2=2)
    return 2.0 * mu * eps + lmbda * tr[:, None, None] * np.eye(3)


def elasticity_tangent(nq: int, d: int, E: float, nu: float) -> Array:
    """Tangent (nq, d, 1 + d, d, 1 + d) of sigma(eps(u)) : eps(v).

    Isotropic Hooke, thesis (2.26).
    """
    lmbda, mu = lame_parameters(E, nu)
    eye = np.eye(d)
    C = (
        lmbda * np.einsum("ik,jl->ikjl", eye, eye)  # (i, k, j, l) = d sigma_ik / d u_j,l
        + mu * np.einsum("ij,kl->ikjl", eye, eye)
        + mu * np.einsum("il,kj->ikjl", eye, eye)
    )
    a = np.zeros((nq, d, 1 + d, d, 1 + d))
    a[:, :, 1:, :, 1:] = C
    return a


def linear_elastic_residual(
    grad_u: Array, body: Array, E: float, nu: float, backend: str = "numba"
) -> Array:
    """Residual integrand sigma : grad v - b . v, shape (nq, d, 1 + d); body force (nq, d).

    Isotropic Hooke (2.26) in small strain. ``backend="numba"`` (default) runs the compiled
    per-point twin ``_linear_elastic_kernel`` (one pass, no (nq, 3, 3) temporaries);
    ``"numpy"`` the vectorised reference below, which the tests compare it with.
    """
    if backend not in ("numba", "numpy"):
        raise ValueError(f"Unknown backend {backend!r}; choose numba or numpy.")
    d = grad_u.shape[1]
    if backend == "numba":
        lmbda, mu = lame_parameters(E, nu)
        f = np.empty((len(grad_u), d, 1 + d))  # every entry is written
        _linear_elastic_kernel(d)(
            np.asarray(grad_u, dtype=np.float64),
            np.broadcast_to(np.asarray(body, dtype=np.float64), (len(grad_u), d)),
            float(lmbda), float(mu), f,
        )
        return f
    f = np.zeros((len(grad_u), d, 1 + d))
    sigma = plane_strain_stress(grad_u, E, nu)[:, :d, :d]
    f[:, :, 0] = -body
    f[:, :, 1:] = sigma
    return f


@functools.cache
def _linear_elastic_kernel(d: int):
    """The compiled integrand for dimension ``d`` (a compile-time constant; cached on disk)."""

    @numba.njit(cache=True)
    def kernel(grad_u, body, lmbda, mu, f):  # noqa: ANN001, ANN202
        # f (nq, d, 1 + d) is written: f0 = -b, f1 = sigma = 2 mu eps + lambda tr(eps) 1
        nq = grad_u.shape[0]
        for q in range(nq):
            tr = 0.0
            for i in range(d):
                tr += grad_u[q, i, i]
            for i in range(d):
                f[q, i, 0] = -body[q, i]
                for j in range(d):
                    f[q, i, 1 + j] = mu * (grad_u[q, i, j] + grad_u[q, j, i])
                f[q, i, 1 + i] += lmbda * tr

    return kernel


def neo_hookean_residual_tangent(grad_u: Array, E: float, nu: float) -> tuple[Array, Array]:
    """First Piola-Kirchhoff P(F) and dP/dF of the compressible neo-Hookean solid.

    psi = mu/2 (tr C - d) - mu ln J + lambda/2 (ln J)^2, P = mu (F - F^-T) + lambda ln J F^-T,
    dP_iJ/dF_kL = mu d_ik d_JL + (mu - lambda ln J) F^-1_Li F^-1_Jk + lambda F^-1_Ji F^-1_Lk.

    Returns:
        f (nq, d, 1 + d) with f[..., 1:] = P, and a (nq, d, 1 + d, d, 1 + d).
    """
    lmbda, mu = lame_parameters(E, nu)
    nq, d, _ = grad_u.shape
    F = np.eye(d) + grad_u
    Finv = np.linalg.inv(F)
    lnJ = np.log(np.linalg.det(F))
    FinvT = np.transpose(Finv, (0, 2, 1))
    P = mu * (F - FinvT) + lmbda * lnJ[:, None, None] * FinvT
    A = (
        mu * np.einsum("ik,JL->iJkL", np.eye(d), np.eye(d))[None]
        + (mu - lmbda * lnJ)[:, None, None, None, None] * np.einsum("qLi,qJk->qiJkL", Finv, Finv)
        + lmbda * np.einsum("qJi,qLk->qiJkL", Finv, Finv)
    )
    f = np.zeros((nq, d, 1 + d))
    f[:, :, 1:] = P
    a = np.zeros((nq, d, 1 + d, d, 1 + d))
    a[:, :, 1:, :, 1:] = A
    return f, a
