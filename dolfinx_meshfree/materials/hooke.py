"""Linear isotropic (hypo)elastic law: the reference constitutive update.

Every law of :mod:`dolfinx_meshfree.materials` has the same pointwise interface:

``law.initial_state(sigma0) -> state`` and
``law.update(sigma_n, state_n, d_eps) -> (sigma, tangent, new_state)``

with ``sigma_n (nq, 3, 3)`` the (already objectively rotated) stress at the start of the
increment, ``d_eps (nq, 3, 3)`` the symmetric strain increment, ``tangent (nq, 3, 3, 3, 3)``
= d sigma / d d_eps, and ``state`` a dict of ``(nq, ...)`` arrays. Nothing is mutated; the
caller commits or discards ``new_state``. Stress in Pa, compression negative; plane strain
keeps sigma_zz (d_eps_zz = 0 is passed in).
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.params import check_values, collect_specs, spec

__all__ = ["Hooke", "isotropic_tensor", "lame_parameters"]

Array = npt.NDArray[np.float64]


def lame_parameters(E: float, nu: float) -> tuple[float, float]:
    """Lamé constants (lambda, mu) from Young's modulus E [Pa] and Poisson's ratio nu."""
    return E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), E / (2.0 * (1.0 + nu))


def isotropic_tensor(lmbda: float | Array, mu: float | Array) -> Array:
    """Fourth-order isotropic elasticity tensor C_ijkl = lambda d_ij d_kl + 2 mu I^sym_ijkl.

    Args:
        lmbda: First Lamé constant [Pa]: a scalar, or per point (nq,).
        mu: Shear modulus [Pa], shaped as ``lmbda``.

    Returns:
        C, shape (3, 3, 3, 3), or (nq, 3, 3, 3, 3) for per-point constants.
    """
    d = np.eye(3)
    lmbda = np.asarray(lmbda, dtype=np.float64)[..., None, None, None, None]
    mu = np.asarray(mu, dtype=np.float64)[..., None, None, None, None]
    return lmbda * np.einsum("ij,kl->ijkl", d, d) + mu * (
        np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)
    )


@dataclass(frozen=True)
class Hooke:
    """Linear hypoelastic Hooke law sigma = sigma_n + C : d_eps (thesis (3.53) with C constant).

    Attributes:
        E: Young's modulus [Pa].
        nu: Poisson's ratio [-].
    """

    E: float = spec(MISSING, "Pa", "(0, 1e13]", "Young's modulus")
    nu: float = spec(MISSING, "-", "(-1, 0.5)", "Poisson's ratio")

    def __post_init__(self) -> None:
        # finite and in range (E = inf used to reach the solver as NaN: "use more steps")
        check_values(self, collect_specs(Hooke), "Hooke")

    @property
    def C(self) -> Array:
        """Elasticity tensor (3, 3, 3, 3) [Pa]."""
        return isotropic_tensor(*lame_parameters(self.E, self.nu))

    def initial_state(self, sigma0: Array) -> dict[str, Array]:
        """Hooke has no internal variables."""
        return {}

    def update(
        self, sigma_n: Array, state_n: dict[str, Array], d_eps: Array
    ) -> tuple[Array, Array, dict[str, Array]]:
        """Return (sigma, tangent, state) for strain increments d_eps (nq, 3, 3)."""
        C = self.C
        sigma = sigma_n + np.einsum("ijkl,qkl->qij", C, d_eps)
        tangent = np.broadcast_to(C, (len(d_eps), 3, 3, 3, 3))
        return sigma, tangent, dict(state_n)
