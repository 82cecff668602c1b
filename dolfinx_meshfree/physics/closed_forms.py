"""Closed-form solutions of the thesis's kinematics tests (§4.2) and of Terzaghi consolidation.

Homogeneous motions are given as deformation gradients ``F(t)`` of shape ``(nt, 3, 3)``
(plane strain: ``F_zz = 1``); stresses as ``(nt, 3, 3)`` effective Cauchy stresses [Pa] of an
isotropic hypoelastic material ``sigma_dot_objective = lambda tr(d) 1 + 2 mu d`` starting
stress-free, compression negative.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.materials.hooke import lame_parameters

__all__ = [
    "biaxial_F",
    "biaxial_stress",
    "consolidation_coefficient",
    "isochoric_F",
    "isochoric_stress",
    "isochoric_stress_truesdell",
    "rotation_F",
    "rotation_stress",
    "simple_shear_F",
    "simple_shear_stress_green_naghdi",
    "simple_shear_stress_jaumann",
    "st_venant_kirchhoff_stress",
    "terzaghi_average_degree",
    "terzaghi_initial_pressure",
    "terzaghi_pressure",
]

Array = npt.NDArray[np.float64]


def biaxial_F(t: Array) -> Array:
    """Bi-axial extension (4.2): x = (1 + t) X, y = (1 + t) Y; F = diag(1+t, 1+t, 1), (nt, 3, 3)."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    return np.einsum("t,ij->tij", 1 + t, np.diag([1.0, 1.0, 0.0])) + np.diag([0.0, 0.0, 1.0])


def biaxial_stress(t: Array, E: float, nu: float) -> Array:
    """Cauchy stress of bi-axial extension, (4.4) (Jaumann, Green-Naghdi: no spin).

    sigma_xx = sigma_yy = E ln(1+t)/((1+nu)(1-2nu)) = 2 (lambda + mu) ln(1+t), exact for any nu
    in plane strain; sigma_zz = 2 lambda ln(1+t) (0 for nu = 0). Shape (nt, 3, 3).
    """
    lmbda, mu = lame_parameters(E, nu)
    e = np.log1p(np.atleast_1d(np.asarray(t, dtype=np.float64)))
    return np.einsum("t,ij->tij", e, np.diag([2 * (lmbda + mu), 2 * (lmbda + mu), 2 * lmbda]))


def rotation_F(t: Array, turns: float = 1.0) -> Array:
    """Rigid rotation (4.5) by 2 pi turns t about z, (nt, 3, 3)."""
    a = 2 * np.pi * turns * np.atleast_1d(np.asarray(t, dtype=np.float64))
    c, s = np.cos(a), np.sin(a)
    F = np.zeros(a.shape + (3, 3))
    F[:, 0, 0], F[:, 0, 1], F[:, 1, 0], F[:, 1, 1], F[:, 2, 2] = c, -s, s, c, 1.0
    return F


def rotation_stress(t: Array, sigma0: Array, turns: float = 1.0) -> Array:
    """Stress of a rigid rotation: R(t) sigma0 R(t)^T (zero when stress-free, L10938)."""
    R = rotation_F(t, turns)
    return np.einsum("tia,ab,tjb->tij", R, np.asarray(sigma0, dtype=np.float64), R)


def isochoric_F(t: Array) -> Array:
    """Constant-volume extension-compression (4.7): x = (1+t) X, y = Y/(1+t), (nt, 3, 3)."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    F = np.zeros(t.shape + (3, 3))
    F[:, 0, 0], F[:, 1, 1], F[:, 2, 2] = 1 + t, 1 / (1 + t), 1.0
    return F


def isochoric_stress(t: Array, E: float, nu: float) -> Array:
    """Cauchy stress of the isochoric test: sigma_xx = -sigma_yy = 2 mu ln(1+t), (nt, 3, 3).

    Deviation: the digest's (4.9) prints E/((1+nu)(1-2nu)) ln(1+t), which equals 2 mu ln(1+t)
    only for nu = 0 (the value the thesis uses). tr d = 0, so lambda plays no role.
    """
    _, mu = lame_parameters(E, nu)
    e = np.log1p(np.atleast_1d(np.asarray(t, dtype=np.float64)))
    return np.einsum("t,ij->tij", e, np.diag([2 * mu, -2 * mu, 0.0]))


def isochoric_stress_truesdell(t: Array, E: float, nu: float) -> Array:
    """Isochoric test with the Truesdell rate (the limit of ``rate="ul-plain"``), (nt, 3, 3).

    sigma_dot = l sigma + sigma l^T - tr(d) sigma + C : d with l = diag(1, -1, 0)/(1+t) gives
    sigma_xx = mu ((1+t)^2 - 1), sigma_yy = mu ((1+t)^-2 - 1) [derived]. (In bi-axial extension
    the in-plane Truesdell stresses equal the Jaumann ones of :func:`biaxial_stress`.)
    """
    _, mu = lame_parameters(E, nu)
    s = 1 + np.atleast_1d(np.asarray(t, dtype=np.float64))
    out = np.zeros(s.shape + (3, 3))
    out[:, 0, 0], out[:, 1, 1] = mu * (s**2 - 1), mu * (s**-2 - 1)
    return out


def st_venant_kirchhoff_stress(F: Array, E: float, nu: float) -> Array:
    """Cauchy stress of St Venant-Kirchhoff, S = lambda tr(E) 1 + 2 mu E, sigma = F S F^T / J.

    This is what ``rate="tl-incremental"`` (3.59)-(3.62) integrates to with Hooke, exactly.
    """
    lmbda, mu = lame_parameters(E, nu)
    F = np.asarray(F, dtype=np.float64)
    Eg = 0.5 * (np.einsum("...ki,...kj->...ij", F, F) - np.eye(3))
    S = lmbda * np.trace(Eg, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) + 2 * mu * Eg
    return F @ S @ np.swapaxes(F, -1, -2) / np.linalg.det(F)[..., None, None]


def simple_shear_F(gamma: Array) -> Array:
    """Simple shear x = X + gamma Y, y = Y: F = [[1, gamma, 0], [0, 1, 0], [0, 0, 1]]."""
    g = np.atleast_1d(np.asarray(gamma, dtype=np.float64))
    F = np.broadcast_to(np.eye(3), g.shape + (3, 3)).copy()
    F[:, 0, 1] = g
    return F


def simple_shear_stress_jaumann(gamma: Array, E: float, nu: float) -> Array:
    """Jaumann simple shear: sigma_xy = mu sin(gamma), sigma_xx = -sigma_yy = mu (1 - cos gamma).

    The shear stress oscillates and changes sign for gamma > pi [DAF 83] (thesis L8518-8522).
    """
    _, mu = lame_parameters(E, nu)
    g = np.atleast_1d(np.asarray(gamma, dtype=np.float64))
    s = np.zeros(g.shape + (3, 3))
    s[:, 0, 1] = s[:, 1, 0] = mu * np.sin(g)
    s[:, 0, 0] = mu * (1 - np.cos(g))
    s[:, 1, 1] = -s[:, 0, 0]
    return s


def simple_shear_stress_green_naghdi(gamma: Array, E: float, nu: float) -> Array:
    """Green-Naghdi-rate simple shear [Dienes 1979], with tan(beta) = gamma/2.

    sigma_xy = 2 mu cos 2b [2b - 2 tan 2b ln cos b - tan b],
    sigma_xx = -sigma_yy = 4 mu [cos 2b ln cos b + b sin 2b - sin^2 b]: monotone, no oscillation.
    """
    _, mu = lame_parameters(E, nu)
    g = np.atleast_1d(np.asarray(gamma, dtype=np.float64))
    b = np.arctan(0.5 * g)
    lc = np.log(np.cos(b))
    s = np.zeros(g.shape + (3, 3))
    # cos 2b * tan 2b = sin 2b: written without tan for beta -> pi/4
    s[:, 0, 1] = s[:, 1, 0] = (
        2 * mu * (np.cos(2 * b) * (2 * b - np.tan(b)) - 2 * np.sin(2 * b) * lc)
    )
    s[:, 0, 0] = 4 * mu * (np.cos(2 * b) * lc + b * np.sin(2 * b) - np.sin(b) ** 2)
    s[:, 1, 1] = -s[:, 0, 0]
    return s


def consolidation_coefficient(mobility: float, M: float, n0: float, beta_w: float) -> float:
    """c_v = K^ / (1/M + n0 beta_w) [m^2/s] of 1D consolidation with a compressible fluid.

    Args:
        mobility: K^ = k/mu [m^2/(Pa s)] (:func:`~dolfinx_meshfree.physics.biot.darcy_mobility`).
        M: Constrained (oedometric) modulus lambda + 2 mu [Pa].
        n0: Porosity [-].
        beta_w: Fluid compressibility [1/Pa].
    """
    return mobility / (1.0 / M + n0 * beta_w)


def terzaghi_initial_pressure(load: float, M: float, n0: float, beta_w: float) -> float:
    """Undrained pore pressure under a sudden surface load [Pa]: P (1/M) / (1/M + n beta_w)."""
    return load * (1.0 / M) / (1.0 / M + n0 * beta_w)


def _modes(t: Array, H: float, cv: float, n_terms: int | None) -> tuple[Array, Array]:
    Tv = cv * np.asarray(t, dtype=np.float64) / H**2
    if n_terms is None:  # enough terms that exp(-M^2 Tv) < 1e-17 for the smallest t > 0
        tmin = np.min(Tv[Tv > 0]) if np.any(Tv > 0) else 1.0
        n_terms = int(min(20000, np.sqrt(40.0 / tmin) / np.pi + 10))
    return Tv, np.pi * (np.arange(n_terms) + 0.5)


def terzaghi_pressure(
    z: Array, t: Array, H: float, cv: float, p0: float, n_terms: int | None = None
) -> Array:
    """Terzaghi series: drained top (z = 0), impermeable base (z = H).

    p(z, t) = sum_m (2 p0 / M_m) sin(M_m z / H) exp(-M_m^2 T_v),  M_m = pi (2m + 1)/2,
    T_v = c_v t / H^2.

    Args:
        z: Depth below the drained surface [m], any shape.
        t: Time [s], broadcastable with z; t > 0 (at t = 0 the series is the Fourier
            series of p0, slowly convergent).
        H: Drainage length (column height) [m].
        cv: Consolidation coefficient [m^2/s] (:func:`consolidation_coefficient`).
        p0: Initial (undrained) excess pore pressure [Pa].
        n_terms: Number of terms; default: enough for round-off at the smallest t.

    Returns:
        p with the broadcast shape of (z, t) [Pa].
    """
    z, t = np.broadcast_arrays(np.asarray(z, dtype=np.float64), np.asarray(t, dtype=np.float64))
    Tv, M = _modes(t, H, cv, n_terms)
    terms = (2.0 / M) * np.sin(M * (z[..., None] / H)) * np.exp(-(M**2) * Tv[..., None])
    return p0 * terms.sum(axis=-1)


def terzaghi_average_degree(t: Array, H: float, cv: float, n_terms: int | None = None) -> Array:
    """Average degree of consolidation U(t) = 1 - sum_m (2/M_m^2) exp(-M_m^2 T_v)."""
    t = np.asarray(t, dtype=np.float64)
    Tv, M = _modes(t, H, cv, n_terms)
    return 1.0 - ((2.0 / M**2) * np.exp(-(M**2) * Tv[..., None])).sum(axis=-1)
