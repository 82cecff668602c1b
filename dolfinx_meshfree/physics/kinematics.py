"""Finite-strain kinematics at quadrature points, thesis §3.2.3 and §3.3.3 (3.44)-(3.62).

Every function acts on stacks of tensors with a leading quadrature axis and never mutates its
arguments. Displacement gradients ``grad_u = Grad u = du/dX`` come in as ``(nq, d, d)`` with
``d = 2`` (plane strain: embedded in 3x3 with ``F_zz = 1``, ``F_iz = F_zi = 0``) or ``d = 3``;
everything else is ``(nq, 3, 3)``. Gradients are taken with respect to the reference
configuration Omega_0 (total Lagrangian); ``_n`` marks the start of the time step (Omega_n),
no suffix the current iterate (Omega_{n+1}).

Fourth-order derivative arrays ``dX_dH`` have shape ``(nq, 3, 3, 3, 3)`` and hold
``dX_ij / dH_kL`` with ``H = Grad u`` (equivalently ``dF``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = [
    "cayley_rotation",
    "deformation_gradient",
    "embed_gradient",
    "green_lagrange",
    "hughes_winget_increment",
    "identity4",
    "incremental_green_lagrange",
    "jacobian",
    "polar_decomposition",
    "polar_rotation_derivative",
    "relative_deformation_gradient",
    "right_cauchy_green",
    "start_of_step_increment",
]

Array = npt.NDArray[np.float64]

_I3 = np.eye(3)


def identity4() -> Array:
    """Fourth-order identity I_ijkl = delta_ik delta_jl, shape (3, 3, 3, 3): dH/dH."""
    return np.einsum("ik,jl->ijkl", _I3, _I3)


def embed_gradient(grad_u: Array) -> Array:
    """Embed a displacement gradient (nq, d, d), d in {2, 3}, in (nq, 3, 3).

    Plane strain (d = 2): the out-of-plane row and column are zero, so F_zz = 1.

    Raises:
        ValueError: grad_u is not (nq, 2, 2) or (nq, 3, 3).
    """
    grad_u = np.asarray(grad_u, dtype=np.float64)
    if grad_u.ndim != 3 or grad_u.shape[1] != grad_u.shape[2] or grad_u.shape[1] not in (2, 3):
        raise ValueError(f"grad_u must have shape (nq, d, d) with d = 2 or 3, got {grad_u.shape}.")
    if grad_u.shape[1] == 3:
        return grad_u.copy()
    H = np.zeros((grad_u.shape[0], 3, 3))
    H[:, :2, :2] = grad_u
    return H


def deformation_gradient(grad_u: Array) -> Array:
    """F = 1 + Grad u, shape (nq, 3, 3) (plane strain embedded with F_zz = 1)."""
    return _I3 + embed_gradient(grad_u)


def jacobian(F: Array) -> Array:
    """J = det F, shape (nq,)."""
    return np.linalg.det(F)


def right_cauchy_green(F: Array) -> Array:
    """C = F^T F, shape (nq, 3, 3)."""
    return np.einsum("qki,qkj->qij", F, F)


def green_lagrange(F: Array) -> Array:
    """Green-Lagrange strain E = (C - 1)/2 on Omega_0, shape (nq, 3, 3)."""
    return 0.5 * (right_cauchy_green(F) - _I3)


def relative_deformation_gradient(F_n: Array, F: Array) -> Array:
    """Relative deformation f = F F_n^-1 = dx_{n+1}/dx_n from Omega_n to Omega_{n+1}, (nq, 3, 3)."""
    return np.linalg.solve(np.swapaxes(F_n, 1, 2), np.swapaxes(F, 1, 2)).swapaxes(1, 2)


def incremental_green_lagrange(F_n: Array, F: Array) -> Array:
    """Green-Lagrange strain increment on Omega_n, thesis (3.46)-(3.48).

    Delta E = Delta eps + Delta eta = (h + h^T + h^T h)/2 = (f^T f - 1)/2 with
    h = Grad(Delta u) F_n^-1 = f - 1 the increment gradient on the start-of-step configuration.
    It vanishes exactly for a rigid rotation between Omega_n and Omega_{n+1}.
    """
    f = relative_deformation_gradient(F_n, F)
    return 0.5 * (np.einsum("qki,qkj->qij", f, f) - _I3)


def start_of_step_increment(F_n: Array, F: Array) -> tuple[Array, Array, Array]:
    """Strain and spin increments on the start-of-step configuration, thesis (3.46)-(3.55).

    With ``h = d(Delta u)/dx_n = Grad(Delta u) F_n^-1 = f - 1``:

    * ``d_eps = (h + h^T + h^T h)/2``: the full increment Delta E of (3.46) = (3.47) + (3.48);
    * ``d_omega = (h - h^T)/2``: the Jaumann spin increment (3.55).

    Deviation from the digest: (3.49) linearises Delta E ~ Delta eps = sym h. That version
    produces a spurious strain (cos(theta) - 1) under a rigid rotation by theta per step and
    cannot give the zero stresses (1e-15) the thesis reports for its full-turn test (§4.2.3);
    keeping Delta eta (3.48) makes the strain increment exactly zero for any rigid rotation and
    leaves the first-order accuracy of the update unchanged.

    Args:
        F_n: Deformation gradient at the start of the step, (nq, 3, 3).
        F: Current deformation gradient, (nq, 3, 3).

    Returns:
        (h, d_eps, d_omega), each (nq, 3, 3).
    """
    h = relative_deformation_gradient(F_n, F) - _I3
    d_eps = 0.5 * (h + np.swapaxes(h, 1, 2) + np.einsum("qki,qkj->qij", h, h))
    d_omega = 0.5 * (h - np.swapaxes(h, 1, 2))
    return h, d_eps, d_omega


def cayley_rotation(d_omega: Array) -> Array:
    """Hughes-Winget rotation Q = (1 - d_omega/2)^-1 (1 + d_omega/2), (nq, 3, 3).

    Orthogonal for any skew d_omega (Cayley transform) [Hughes & Winget 1980].
    """
    return np.linalg.solve(_I3 - 0.5 * d_omega, _I3 + 0.5 * d_omega)


def hughes_winget_increment(F_n: Array, F: Array) -> tuple[Array, Array, Array, Array]:
    """Mid-step increments of the Hughes-Winget incrementally objective update [HUG 80b].

    ``G = Grad(Delta u) F_{n+1/2}^-1`` with ``F_{n+1/2} = (F_n + F)/2``; ``d_eps = sym G``,
    ``d_omega = skew G`` and ``Q = cayley_rotation(d_omega)``. For a rigid rotation
    ``f = F F_n^-1 = R``, ``G = 2 (R - 1)(R + 1)^-1`` is skew, so d_eps = 0 and Q = R exactly.
    Not in the thesis (it cites the principle, L8503-8508); an upgrade of (3.53)-(3.55).

    Returns:
        (G, d_eps, d_omega, Q), each (nq, 3, 3).
    """
    M = np.linalg.inv(0.5 * (F_n + F))
    G = (F - F_n) @ M
    d_eps = 0.5 * (G + np.swapaxes(G, 1, 2))
    d_omega = 0.5 * (G - np.swapaxes(G, 1, 2))
    return G, d_eps, d_omega, cayley_rotation(d_omega)


def polar_decomposition(F: Array) -> tuple[Array, Array, Array, Array]:
    """Batched polar decomposition F = R U via the SVD F = W diag(s) V^T (L354-366).

    Args:
        F: Deformation gradients with det F > 0, (nq, 3, 3).

    Returns:
        (R, U, V, s): rotation R = W V^T (nq, 3, 3), right stretch U = V diag(s) V^T
        (nq, 3, 3), and the eigenvectors V (nq, 3, 3) and eigenvalues s (nq, 3) of U.
    """
    W, s, Vt = np.linalg.svd(F)
    R = W @ Vt
    V = np.swapaxes(Vt, 1, 2)
    U = np.einsum("qia,qa,qja->qij", V, s, V)
    return R, U, V, s


def polar_rotation_derivative(R: Array, V: Array, s: Array) -> Array:
    """dR_ij/dF_kL of the polar rotation, (nq, 3, 3, 3, 3).

    From F = R U: R^T dF = W U + dU with W = R^T dR skew, so W U + U W = 2 skew(R^T dF).
    In the eigenbasis of U this Sylvester equation is diagonal:
    W'_ab = X'_ab / (s_a + s_b), X = 2 skew(R^T dF), ' = V^T (.) V. Well posed for U > 0.

    Args:
        R: Rotation from :func:`polar_decomposition`, (nq, 3, 3).
        V: Eigenvectors of U from :func:`polar_decomposition`, (nq, 3, 3).
        s: Eigenvalues of U (singular values of F), (nq, 3).
    """
    # X[ij, kL] = 2 skew(R^T E_kL)_ij with (R^T E_kL)_ij = R_ki delta_jL
    nq = R.shape[0]
    RtE = np.einsum("qki,jl->qklij", R, _I3).reshape(nq, 9, 3, 3)  # (kL) leading
    X = RtE - np.swapaxes(RtE, 2, 3)
    Vt = np.swapaxes(V, 1, 2)[:, None]
    Xp = Vt @ X @ V[:, None]  # V^T X V per (k, L)
    Wp = Xp / (s[:, None, :, None] + s[:, None, None, :])
    dR = R[:, None] @ (V[:, None] @ Wp @ Vt)  # R W, W = V W' V^T
    return dR.reshape(nq, 3, 3, 3, 3).transpose(0, 3, 4, 1, 2)
