"""Material-point driver: integrate the stress along a prescribed deformation history.

Applies ``F(t_k)`` at one or many points and calls
:func:`~dolfinx_meshfree.physics.stress_update.update_stress` once per step (a loop over
time steps only; the points are a batch). This is the §4.2 kinematics test (biaxial, rotation,
isochoric) without the mesh, plus simple shear, and the way to compare the rates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.physics.stress_update import Law, update_stress

__all__ = ["MaterialPointHistory", "drive"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class MaterialPointHistory:
    """Stress history of :func:`drive`.

    Attributes:
        sigma: Effective Cauchy stress at every step, (nt, nq, 3, 3) [Pa]; sigma[0] = sigma0.
        P: First Piola-Kirchhoff stress P' at every step, (nt, nq, 3, 3) [Pa].
        state: The law's state after the last step.
    """

    sigma: Array
    P: Array
    state: dict[str, Any]


def drive(
    F: Array,
    law: Law,
    rate: str = "jaumann",
    sigma0: Array | None = None,
    state0: dict[str, Any] | None = None,
) -> MaterialPointHistory:
    """Integrate the stress along F(t_0), ..., F(t_{nt-1}).

    Args:
        F: Deformation gradients, (nt, 3, 3) (one point) or (nt, nq, 3, 3); F[0] is the
            configuration where sigma0 holds (usually the identity).
        law: Constitutive law with the pointwise ``update`` interface.
        rate: One of :data:`~dolfinx_meshfree.physics.stress_update.RATES`.
        sigma0: Initial effective Cauchy stress (3, 3) or (nq, 3, 3); default zero.
        state0: Initial law state; default ``law.initial_state(sigma0)`` when the law has it,
            else ``{}``.

    Returns:
        :class:`MaterialPointHistory` with arrays (nt, nq, 3, 3).
    """
    F = np.asarray(F, dtype=np.float64)
    if F.ndim == 3:
        F = F[:, None]
    if F.ndim != 4 or F.shape[2:] != (3, 3):
        raise ValueError(f"drive: F must be (nt, 3, 3) or (nt, nq, 3, 3), got {F.shape}.")
    nt, nq = F.shape[:2]
    sigma = np.zeros((nq, 3, 3)) if sigma0 is None else np.broadcast_to(sigma0, (nq, 3, 3))
    sigma = np.array(sigma, dtype=np.float64)
    if state0 is None:
        state0 = law.initial_state(sigma) if hasattr(law, "initial_state") else {}
    state = state0
    grad_u = F - np.eye(3)
    sig_hist = np.empty((nt, nq, 3, 3))
    P_hist = np.empty((nt, nq, 3, 3))
    sig_hist[0] = sigma
    J0 = np.linalg.det(F[0])
    P_hist[0] = J0[:, None, None] * sigma @ np.linalg.inv(F[0]).transpose(0, 2, 1)
    for k in range(1, nt):
        up = update_stress(grad_u[k - 1], grad_u[k], sigma, state, law, rate)
        sigma, state = up.sigma, up.state
        sig_hist[k], P_hist[k] = sigma, up.P
    return MaterialPointHistory(sig_hist, P_hist, state)
