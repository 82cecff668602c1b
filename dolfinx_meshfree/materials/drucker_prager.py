"""Perfectly plastic Drucker-Prager law with cohesion, friction and dilatancy.

Yield function and plastic potential (compression negative, p = tr(sigma)/3):

    f = sqrt(J2) + eta * p - xi * c              (yield)
    g = sqrt(J2) + eta_bar * p                   (potential; eta_bar = eta: associated)

The cone is matched to Mohr-Coulomb (phi, psi, c as in geotechnics) in one of two ways
(de Souza Neto, Peric & Owen, *Computational Methods for Plasticity*, 2008, §6.4.3):

* ``matching="plane-strain"``: the DP and MC limit loads coincide in plane strain,
  eta = 3 tan(phi) / sqrt(9 + 12 tan^2 phi), xi = 3 / sqrt(9 + 12 tan^2 phi);
* ``matching="compression"``: the cone passes through the outer (triaxial-compression)
  edges of the MC pyramid, eta = 6 sin(phi) / (sqrt(3) (3 - sin phi)),
  xi = 6 cos(phi) / (sqrt(3) (3 - sin phi)).

eta_bar uses the same formula with the dilatancy angle psi. The return mapping is the
closed-form backward-Euler one for linear isotropic elasticity (de Souza Neto Box 8.9 with
zero hardening): a return to the smooth cone, or to the apex p = xi c / eta when the cone
return would overshoot the axis. The algorithmic tangent is the exact derivative of that
map (non-symmetric when psi != phi). The update is hypoelastic: sigma_trial = sigma_n +
C : d_eps, so it fits the Jaumann finite-strain layer that rotates sigma_n beforehand.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials.hooke import isotropic_tensor, lame_parameters
from dolfinx_meshfree.params import check_values, collect_specs, spec

__all__ = ["DruckerPrager", "drucker_prager_cone"]

Array = npt.NDArray[np.float64]

_MATCHINGS = ("plane-strain", "compression")
_I2 = np.eye(3)
_I4SYM = 0.5 * (np.einsum("ik,jl->ijkl", _I2, _I2) + np.einsum("il,jk->ijkl", _I2, _I2))
_IXI = np.einsum("ij,kl->ijkl", _I2, _I2)
_IDEV = _I4SYM - _IXI / 3.0


def drucker_prager_cone(angle_deg: float, matching: str) -> tuple[float, float]:
    """Cone coefficients (eta, xi) matched to a Mohr-Coulomb angle (module docstring).

    Args:
        angle_deg: Friction (or dilatancy) angle in degrees, 0 <= angle < 90.
        matching: ``"plane-strain"`` or ``"compression"``.

    Returns:
        (eta, xi), both dimensionless; eta multiplies p, xi multiplies c.
    """
    a = np.radians(angle_deg)
    if matching == "plane-strain":
        den = np.sqrt(9.0 + 12.0 * np.tan(a) ** 2)
        return float(3.0 * np.tan(a) / den), float(3.0 / den)
    if matching == "compression":
        den = np.sqrt(3.0) * (3.0 - np.sin(a))
        return float(6.0 * np.sin(a) / den), float(6.0 * np.cos(a) / den)
    raise InputError(f"Drucker-Prager: unknown matching {matching!r}; use one of {_MATCHINGS}.")


@dataclass(frozen=True)
class DruckerPrager:
    """Drucker-Prager elastic-perfectly plastic law (module docstring for the equations).

    Attributes:
        E: Young's modulus [Pa].
        nu: Poisson's ratio [-].
        phi: Friction angle [deg], 0 <= phi < 90.
        c: Cohesion [Pa], >= 0 (c = 0 with phi = 0 has no strength and is refused).
        psi: Dilatancy angle [deg], 0 <= psi <= phi; ``None`` means psi = phi (associated).
        matching: Cone matched to Mohr-Coulomb: ``"plane-strain"`` (default) or
            ``"compression"`` (outer cone).
    """

    E: float = spec(MISSING, "Pa", "(0, 1e13]", "Young's modulus")
    nu: float = spec(MISSING, "-", "(-1, 0.5)", "Poisson's ratio")
    phi: float = spec(MISSING, "deg", "[0, 90)", "friction angle")
    c: float = spec(0.0, "Pa", "[0, 1e12]", "cohesion")
    psi: float | None = spec(None, "deg", "[0, 90)", "dilatancy angle (None: psi = phi)")
    matching: str = spec("plane-strain", "-", "", "cone matched to Mohr-Coulomb",
                         choices=("plane-strain", "compression"))

    def __post_init__(self) -> None:
        check_values(self, collect_specs(DruckerPrager), "Drucker-Prager")  # finite, in range
        if not 0.0 <= self.phi < 90.0:
            raise InputError(f"Drucker-Prager: phi={self.phi} deg; give 0 <= phi < 90 degrees.")
        psi = self.phi if self.psi is None else self.psi
        if not 0.0 <= psi <= self.phi:
            raise InputError(
                f"Drucker-Prager: psi={psi} deg; give 0 <= psi <= phi={self.phi} degrees."
            )
        if self.c < 0 or (self.c == 0 and self.phi == 0):
            raise InputError(
                f"Drucker-Prager: c={self.c} Pa with phi={self.phi} deg; give c >= 0, and c > 0 "
                "when phi = 0."
            )
        if self.matching not in _MATCHINGS:
            raise InputError(
                f"Drucker-Prager: unknown matching {self.matching!r}; use one of {_MATCHINGS}."
            )

    @property
    def coefficients(self) -> tuple[float, float, float]:
        """(eta, xi, eta_bar) of the yield cone and the plastic potential."""
        eta, xi = drucker_prager_cone(self.phi, self.matching)
        eta_bar, _ = drucker_prager_cone(self.phi if self.psi is None else self.psi, self.matching)
        return eta, xi, eta_bar

    @property
    def C(self) -> Array:
        """Elasticity tensor (3, 3, 3, 3) [Pa]."""
        return isotropic_tensor(*lame_parameters(self.E, self.nu))

    def yield_function(self, sigma: Array) -> Array:
        """f(sigma) = sqrt(J2) + eta p - xi c [Pa] for stresses (nq, 3, 3) -> (nq,)."""
        eta, xi, _ = self.coefficients
        p = np.trace(sigma, axis1=1, axis2=2) / 3.0
        s = sigma - p[:, None, None] * _I2
        return np.sqrt(0.5 * np.einsum("qij,qij->q", s, s)) + eta * p - xi * self.c

    def initial_state(self, sigma0: Array) -> dict[str, Array]:
        """Zero plastic strain ``eps_p (nq, 3, 3)`` and accumulated multiplier ``gamma (nq,)``."""
        nq = len(sigma0)
        return {"eps_p": np.zeros((nq, 3, 3)), "gamma": np.zeros(nq)}

    def update(
        self, sigma_n: Array, state_n: dict[str, Array], d_eps: Array
    ) -> tuple[Array, Array, dict[str, Array]]:
        """Closed-form return mapping and algorithmic tangent (module docstring).

        Args:
            sigma_n: Stress at the start of the increment (nq, 3, 3) [Pa], already rotated.
            state_n: ``{"eps_p": (nq, 3, 3), "gamma": (nq,)}``; not modified.
            d_eps: Symmetric strain increment (nq, 3, 3), tensor shear components.

        Returns:
            sigma (nq, 3, 3), tangent d sigma / d d_eps (nq, 3, 3, 3, 3), new state.
        """
        eta, xi, eta_bar = self.coefficients
        lmbda, G = lame_parameters(self.E, self.nu)
        K = lmbda + 2.0 * G / 3.0
        C = self.C
        nq = len(d_eps)

        sig_tr = sigma_n + np.einsum("ijkl,qkl->qij", C, d_eps)
        p_tr = np.trace(sig_tr, axis1=1, axis2=2) / 3.0
        s_tr = sig_tr - p_tr[:, None, None] * _I2
        norm_s = np.sqrt(np.einsum("qij,qij->q", s_tr, s_tr))  # ||s_tr|| = sqrt(2 J2)
        sqrt_j2 = norm_s / np.sqrt(2.0)
        f_tr = sqrt_j2 + eta * p_tr - xi * self.c
        tol = 1e-12 * max(self.E, 1.0)

        plastic = f_tr > tol
        dgamma = np.where(plastic, f_tr / (G + K * eta * eta_bar), 0.0)
        # cone return valid while the deviatoric norm stays >= 0 (de Souza Neto (8.86))
        apex = plastic & (sqrt_j2 - G * dgamma < 0.0) & (eta > 0.0)
        cone = plastic & ~apex

        safe = np.where(norm_s > 0.0, norm_s, 1.0)
        N = s_tr / safe[:, None, None]  # unit deviatoric direction (nq, 3, 3)
        sigma = sig_tr.copy()
        fac = np.where(cone, 1.0 - np.sqrt(2.0) * G * dgamma / safe, 1.0)
        p_new = np.where(cone, p_tr - K * eta_bar * dgamma, p_tr)
        sigma[cone] = (fac[:, None, None] * s_tr + p_new[:, None, None] * _I2)[cone]
        p_apex = xi * self.c / eta if eta > 0.0 else 0.0
        sigma[apex] = p_apex * _I2

        tangent = np.broadcast_to(C, (nq, 3, 3, 3, 3)).copy()
        if np.any(cone):
            a = np.sqrt(2.0) * G * dgamma[cone] / safe[cone]  # G dgamma / sqrt(J2_tr)
            Nc = N[cone]
            NN = np.einsum("qij,qkl->qijkl", Nc, Nc)
            NI = np.einsum("qij,kl->qijkl", Nc, _I2)
            IN = np.einsum("ij,qkl->qijkl", _I2, Nc)
            h = G + K * eta * eta_bar
            D = (
                2.0 * G * (1.0 - a)[:, None, None, None, None] * _IDEV
                + (2.0 * G * a - 2.0 * G**2 / h)[:, None, None, None, None] * NN
                - (np.sqrt(2.0) * G * eta * K / h) * NI
                - (np.sqrt(2.0) * G * K * eta_bar / h) * IN
                + K * (1.0 - K * eta * eta_bar / h) * _IXI
            )
            tangent[cone] = D
        tangent[apex] = 0.0  # perfectly plastic apex: sigma fixed at p_apex I

        d_sig = sigma - sigma_n
        tr_sig = np.trace(d_sig, axis1=1, axis2=2)
        d_eps_e = (d_sig - tr_sig[:, None, None] * _I2 / 3.0) / (2.0 * G) + (tr_sig / (9.0 * K))[
            :, None, None
        ] * _I2
        d_eps_p = np.where(plastic[:, None, None], d_eps - d_eps_e, 0.0)
        gamma_inc = np.where(apex, np.sqrt(2.0 * np.einsum("qij,qij->q", d_eps_p, d_eps_p)), dgamma)
        new_state = {"eps_p": state_n["eps_p"] + d_eps_p, "gamma": state_n["gamma"] + gamma_inc}
        return sigma, tangent, new_state
