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

**Dissipative schemes (alpha points).** The balance is evaluated at intermediate points
x_{n+1-alpha} = (1 - alpha) x_{n+1} + alpha x_n (:func:`alpha_point`), with the same GN22 / GN11
correctors for the end-of-step values:

* generalised-alpha for u (Chung & Hulbert, J. Appl. Mech. 60, 1993), spectral radius
  rho_inf in [0, 1]: alpha_m = (2 rho - 1)/(rho + 1) (acceleration), alpha_f = rho/(rho + 1)
  (fields and forces), gamma = 1/2 - alpha_m + alpha_f, beta = (1 - alpha_m + alpha_f)^2 / 4;
* the same for first-order rates (p, and u in quasi-static mode; Jansen, Whiting & Hulbert,
  CMAME 190, 2000, written there as x_{n+a} with a_m^J = (3 - rho)/(2 (1 + rho)),
  a_f^J = 1/(1 + rho), gamma^J = 1/2 + a_m^J - a_f^J): here alpha_p = 1 - a_m^J =
  (3 rho - 1)/(2 (1 + rho)), the field weight 1 - alpha_f = a_f^J (Chung-Hulbert's field point
  IS Jansen-Whiting-Hulbert's: both fields are evaluated at the same time), and
  theta = gamma^J = 1/(1 + rho);
* HHT-alpha (Hilber, Hughes & Taylor, EESD 5, 1977): alpha_m = 0, alpha_f = (1 - rho)/(1 + rho)
  in [0, 1/3] (rho_inf in [1/2, 1]; HHT's alpha = -alpha_f), gamma = 1/2 + alpha_f,
  beta = (1 + alpha_f)^2 / 4; for the first-order rates the two-parameter JWH family at the same
  field point a_f^J = 1 - alpha_f with theta = 1/(1 + rho), i.e. alpha_p = 1 - a_m^J,
  a_m^J = theta - 1/2 + a_f^J (second order; spectral radius max(rho, (1 - rho)/(2 rho)) = rho).

rho_inf = 1 gives alpha_m = alpha_f = 1/2, gamma = 1/2, beta = 1/4: the balance at n + 1/2 is
the mean of the balances at n and n + 1, so from an equilibrium start (a_0 from the balance at
t_0) the trajectory is Newmark's average acceleration (the thesis's gamma = 1/2, beta = 1/4)
to round-off (tests/solvers/test_time_integrators.py). Nonlinear forces: the driver uses the
*generalised trapezoidal* form (Kuhl & Crisfield, IJNME 45, 1999; Erlicher, Bonaventura &
Bursi, Comput. Mech. 28, 2002): f_{n+1-alpha_f} = (1 - alpha_f) f(x_{n+1}) + alpha_f f(x_n),
the stress being updated only from sigma_n to sigma_{n+1} (see
:mod:`dolfinx_meshfree.solvers.dynamic`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from dolfinx_meshfree.errors import InputError

__all__ = [
    "INTEGRATORS",
    "Newmark",
    "TangentCoefficients",
    "alpha_point",
    "amplification_matrix",
    "generalized_alpha",
    "gn11_correct",
    "gn11_predict",
    "gn22_correct",
    "gn22_predict",
    "hht",
    "initial_acceleration",
    "make_scheme",
    "mass_equation_scale",
    "sdof_step",
    "tangent_coefficients",
]

INTEGRATORS = ("newmark", "generalized-alpha", "hht")

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Newmark:
    """Parameters of GN22 (beta, gamma) for u and GN11 (theta) for p.

    The alpha weights (all 0: the thesis's GN22/GN11, balance at t_{n+1}) place the balance
    at intermediate points x_{n+1-alpha} = (1 - alpha) x_{n+1} + alpha x_n (module docstring;
    :func:`generalized_alpha`, :func:`hht`).

    Attributes:
        beta: Newmark beta (Zienkiewicz's beta_2 = 2 beta), 0 < beta <= 1 (implicit form).
        gamma: Newmark gamma (beta_1), 0 <= gamma <= 3/2 (generalised-alpha rho_inf = 0: 3/2).
        theta: theta of the generalised trapezoidal rule, 0 < theta <= 1.
        alpha_f: weight of t_n in the fields and forces (u, v, p, f_int, f_ext), 0..1/2.
        alpha_m: weight of t_n in the acceleration, -1..1/2.
        alpha_p: weight of t_n in the first-order rates (pdot; v in quasi-static), -1/2..1/2.
        name: the integrator this scheme came from (one of :data:`INTEGRATORS`).
    """

    beta: float = 0.25
    gamma: float = 0.5
    theta: float = 1.0
    alpha_f: float = 0.0
    alpha_m: float = 0.0
    alpha_p: float = 0.0
    name: str = "newmark"

    def __post_init__(self) -> None:
        if not (0.0 < self.beta <= 1.0 and 0.0 <= self.gamma <= 1.5 and 0.0 < self.theta <= 1.0):
            raise ValueError(
                f"Newmark: need 0 < beta <= 1, 0 <= gamma <= 3/2, 0 < theta <= 1, got "
                f"beta={self.beta}, gamma={self.gamma}, theta={self.theta} (beta = 0 or "
                "theta = 0 is explicit and has no elimination (3.143))."
            )
        if not (
            0.0 <= self.alpha_f <= 0.5
            and -1.0 <= self.alpha_m <= 0.5
            and -0.5 <= self.alpha_p <= 0.5
        ):
            raise ValueError(
                f"Newmark: need 0 <= alpha_f <= 1/2, -1 <= alpha_m <= 1/2, -1/2 <= alpha_p <= 1/2,"
                f" got {self.alpha_f}, {self.alpha_m}, {self.alpha_p}"
            )

    @property
    def weights(self) -> tuple[float, float, float]:
        """Weights of t_{n+1}: (fields and forces, acceleration, first-order rates)."""
        return 1.0 - self.alpha_f, 1.0 - self.alpha_m, 1.0 - self.alpha_p

    @property
    def is_alpha(self) -> bool:
        """True when some term is evaluated before t_{n+1} (a dissipative alpha scheme)."""
        return bool(self.alpha_f or self.alpha_m or self.alpha_p)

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


def generalized_alpha(rho_inf: float) -> Newmark:
    """Chung-Hulbert generalised-alpha for u, Jansen-Whiting-Hulbert for first-order rates.

    Spectral radius at infinite frequency rho_inf in [0, 1] for both (module docstring).
    """
    r = float(rho_inf)
    if not 0.0 <= r <= 1.0:
        raise ValueError(f"generalized-alpha: rho_inf={rho_inf} outside [0, 1]")
    am, af = (2 * r - 1) / (r + 1), r / (r + 1)
    return Newmark(
        beta=0.25 * (1 - am + af) ** 2, gamma=0.5 - am + af, theta=1.0 / (1 + r),
        alpha_f=af, alpha_m=am, alpha_p=(3 * r - 1) / (2 * (1 + r)), name="generalized-alpha",
    )


def hht(rho_inf: float) -> Newmark:
    """HHT-alpha for u (alpha_m = 0) and its first-order twin for the rates (module docstring).

    rho_inf in [1/2, 1] (HHT's alpha = (rho - 1)/(rho + 1) in [-1/3, 0]).
    """
    r = float(rho_inf)
    if not 0.5 <= r <= 1.0:
        raise ValueError(f"hht: rho_inf={rho_inf} outside [0.5, 1]")
    af = (1 - r) / (1 + r)
    theta = 1.0 / (1 + r)
    am_j = theta - 0.5 + (1 - af)  # JWH a_m at the field point a_f^J = 1 - alpha_f
    return Newmark(
        beta=0.25 * (1 + af) ** 2, gamma=0.5 + af, theta=theta, alpha_f=af, alpha_m=0.0,
        alpha_p=1.0 - am_j, name="hht",
    )


def make_scheme(
    integrator: str, rho_inf: float = 1.0, beta: float = 0.25, gamma: float = 0.5,
    theta: float = 1.0,
) -> Newmark:
    """The scheme of a scene's ``integrator`` / ``rho_inf`` keys (InputError names the range).

    ``newmark`` uses (beta, gamma, theta) and ignores rho_inf; the alpha schemes derive all
    their parameters from rho_inf.
    """
    if integrator not in INTEGRATORS:
        raise InputError(f"integrator={integrator!r}: choose one of {', '.join(INTEGRATORS)}")
    lo = 0.5 if integrator == "hht" else 0.0
    if integrator != "newmark" and not (np.isfinite(rho_inf) and lo <= rho_inf <= 1.0):
        raise InputError(
            f"rho_inf={rho_inf}: integrator={integrator} needs {lo:g} <= rho_inf <= 1 "
            "(1: no numerical dissipation)"
        )
    if integrator == "generalized-alpha":
        return generalized_alpha(rho_inf)
    if integrator == "hht":
        return hht(rho_inf)
    try:
        return Newmark(beta, gamma, theta)
    except ValueError as err:
        raise InputError(str(err)) from None


def alpha_point(x_new: Array, x_n: Array, alpha: float) -> Array:
    """x_{n+1-alpha} = (1 - alpha) x_{n+1} + alpha x_n (an extrapolation for alpha < 0)."""
    return (1.0 - alpha) * x_new + alpha * x_n


def sdof_step(
    u: float, v: float, a: float, dt: float, omega: float, zeta: float, scheme: Newmark,
    f_n: float = 0.0, f_new: float = 0.0,
) -> tuple[float, float, float]:
    """One step of a linear oscillator a + 2 zeta omega v + omega^2 u = f (unit mass).

    The balance at the alpha points with the Newmark correctors, solved for u_{n+1}:
    a_{n+1-alpha_m} + 2 zeta omega v_{n+1-alpha_f} + omega^2 u_{n+1-alpha_f} = f_{n+1-alpha_f}.
    Returns (u, v, a) at t_{n+1}.
    """
    wf, wm, _ = scheme.weights
    c, k = 2.0 * zeta * omega, omega**2
    ut, vt = gn22_predict(u, v, a, dt)
    co = tangent_coefficients(dt, scheme)
    # a_{n+1} = a + ca (u1 - ut), v_{n+1} = vt + cv (u1 - ut): linear in u1
    rhs = (
        wf * f_new + (1 - wf) * f_n
        - (wm * (a - co.mass * ut) + (1 - wm) * a)
        - c * (wf * (vt - co.damping * ut) + (1 - wf) * v)
        - k * (1 - wf) * u
    )
    u1 = rhs / (wm * co.mass + c * wf * co.damping + k * wf)
    v1, a1 = gn22_correct(u1, ut, vt, a, dt, scheme)
    return u1, v1, a1


def amplification_matrix(omega_dt: float, scheme: Newmark, zeta: float = 0.0) -> Array:
    """(3, 3) map (u, dt v, dt^2 a)_n -> (...)_{n+1} of :func:`sdof_step` (dt = 1, f = 0).

    Its spectral radius at omega_dt -> infinity is the scheme's rho_inf; the principal
    eigenvalues exp(-xi_h W +- i W_h) give the period elongation W / W_h - 1 and the
    algorithmic damping ratio xi_h.
    """
    cols = [sdof_step(*e, 1.0, omega_dt, zeta, scheme) for e in np.eye(3)]
    return np.array(cols).T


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
