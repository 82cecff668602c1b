"""General Newmark time integration: GN22 for u, GN11 for p, thesis (3.141)-(3.146) [ZIE 91].

Pure functions on arrays of any shape (nodal vectors, quadrature values); variable steps are
allowed, each call takes its own ``dt``. Notation: ``u, v, a`` displacement, velocity,
acceleration; ``p, pdot`` pore pressure and its rate; ``_n`` start of the step, ``tilde``
predictor.

Predictor (3.141)::

    u~ = u_n + dt v_n + dt^2/2 a_n,   v~ = v_n + dt a_n,   p~ = p_n + dt pdot_n

Corrector (3.142), eliminated for the unknowns u, p (3.143)::

    a = a_n + (u - u~)/(beta dt^2),   v = v~ + gamma/(beta dt) (u - u~),
    pdot = pdot_n + (p - p~)/(theta dt)

so the Newton tangent of a residual ``M a + C v + K(u) ...`` is
``c_mass M + c_damping C + K`` with the coefficients of :func:`tangent_coefficients`, and the
storage term ``S pdot`` contributes ``c_storage S``. The thesis multiplies the mass equation by
:func:`mass_equation_scale` = -beta dt/gamma to make the coupled Jacobian (3.146) symmetric;
the solution is unchanged by that scaling.

Quasi-static u-p (consolidation, no inertia): the velocity needed by dJ/dt can be taken from
GN11 applied to u (:func:`gn11_predict` / :func:`gn11_correct` with the same theta), theta = 1
giving the backward difference v = (u - u_n)/dt.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = [
    "Newmark",
    "TangentCoefficients",
    "gn11_correct",
    "gn11_predict",
    "gn22_correct",
    "gn22_predict",
    "initial_acceleration",
    "mass_equation_scale",
    "tangent_coefficients",
]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Newmark:
    """Parameters of GN22 (beta, gamma) for u and GN11 (theta) for p.

    Attributes:
        beta: Newmark beta (Zienkiewicz's beta_2 = 2 beta), 0 < beta <= 1 (implicit form).
        gamma: Newmark gamma (beta_1), 0 <= gamma <= 1.
        theta: theta of the generalised trapezoidal rule, 0 < theta <= 1.
    """

    beta: float = 0.25
    gamma: float = 0.5
    theta: float = 1.0

    def __post_init__(self) -> None:
        if not (0.0 < self.beta <= 1.0 and 0.0 <= self.gamma <= 1.0 and 0.0 < self.theta <= 1.0):
            raise ValueError(
                f"Newmark: need 0 < beta <= 1, 0 <= gamma <= 1, 0 < theta <= 1, got "
                f"beta={self.beta}, gamma={self.gamma}, theta={self.theta} (beta = 0 or "
                "theta = 0 is explicit and has no elimination (3.143))."
            )

    @property
    def unconditionally_stable(self) -> bool:
        """Linear unconditional stability: gamma, theta >= 1/2, beta >= (1/2 + gamma)^2 / 4.

        The thesis (L10224-10232) writes '=' for beta; '>=' is the usual sufficient condition.
        """
        return (
            self.gamma >= 0.5
            and self.theta >= 0.5
            and self.beta >= 0.25 * (0.5 + self.gamma) ** 2 - 1e-14
        )


@dataclass(frozen=True)
class TangentCoefficients:
    """d(a)/du, d(v)/du and d(pdot)/dp of the eliminated corrector (3.143).

    Attributes:
        mass: 1/(beta dt^2) [1/s^2], multiplies M in the tangent.
        damping: gamma/(beta dt) [1/s], multiplies C (and the dJ/dt coupling L^T).
        storage: 1/(theta dt) [1/s], multiplies the storage matrix M^w.
    """

    mass: float
    damping: float
    storage: float


def tangent_coefficients(dt: float, scheme: Newmark) -> TangentCoefficients:
    """Coefficients of M, C and M^w in the Newton tangent (3.144)-(3.146) for a step dt [s]."""
    if not dt > 0:
        raise ValueError(f"Time step must be positive, got dt={dt}.")
    b, g, th = scheme.beta, scheme.gamma, scheme.theta
    return TangentCoefficients(1.0 / (b * dt**2), g / (b * dt), 1.0 / (th * dt))


def mass_equation_scale(dt: float, scheme: Newmark) -> float:
    """The thesis's factor -beta dt/gamma on the mass equation (3.145) (symmetric Jacobian)."""
    return -scheme.beta * dt / scheme.gamma


def gn22_predict(u_n: Array, v_n: Array, a_n: Array, dt: float) -> tuple[Array, Array]:
    """GN22 predictor (3.141): (u~, v~) = (u_n + dt v_n + dt^2 a_n/2, v_n + dt a_n)."""
    return u_n + dt * v_n + 0.5 * dt**2 * a_n, v_n + dt * a_n


def gn22_correct(
    u: Array, u_tilde: Array, v_tilde: Array, a_n: Array, dt: float, scheme: Newmark
) -> tuple[Array, Array]:
    """GN22 corrector eliminated for u (3.143): returns (v, a) at the end of the step."""
    du = (u - u_tilde) / (scheme.beta * dt**2)
    return v_tilde + scheme.gamma * dt * du, a_n + du


def gn11_predict(p_n: Array, pdot_n: Array, dt: float) -> Array:
    """GN11 predictor (3.141): p~ = p_n + dt pdot_n."""
    return p_n + dt * pdot_n


def gn11_correct(p: Array, p_tilde: Array, pdot_n: Array, dt: float, scheme: Newmark) -> Array:
    """GN11 corrector eliminated for p (3.143): pdot = pdot_n + (p - p~)/(theta dt)."""
    return pdot_n + (p - p_tilde) / (scheme.theta * dt)


def initial_acceleration(
    mass: Any, force: Array, damping: Any = None, velocity: Array | None = None
) -> Array:
    """Initial acceleration from equilibrium at t = 0: a_0 = M^-1 (f - C v_0).

    ``force`` is the out-of-balance force at t = 0 without inertia,
    f = F^s(0) - F^int(u_0) + L(u_0) p_0 (thesis (3.126) first line), with the Dirichlet rows
    already eliminated (set their acceleration from the prescribed motion). Starting from an
    equilibrium state, f = 0 and a_0 = 0. The thesis does not say how a_0 is obtained (L8359).

    Args:
        mass: Mass matrix M (scipy sparse or dense), (N, N).
        force: Out-of-balance force, (N,) or (N, k).
        damping: Optional damping matrix C, (N, N).
        velocity: Initial velocity v_0 (needed with damping), (N,) or (N, k).

    Returns:
        a_0 with the shape of ``force``.
    """
    rhs = np.asarray(force, dtype=np.float64)
    if damping is not None:
        if velocity is None:
            raise ValueError("initial_acceleration: a damping matrix needs the initial velocity.")
        rhs = rhs - damping @ velocity
    if sp.issparse(mass):
        return np.asarray(spla.spsolve(sp.csc_matrix(mass), rhs)).reshape(rhs.shape)
    return np.linalg.solve(np.asarray(mass), rhs)
