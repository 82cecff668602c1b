"""Error indicators of thesis (2.27)-(2.29) and the energy-norm error, in percent."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.materials.hooke import isotropic_tensor, lame_parameters
from dolfinx_meshfree.spaces.base import PointOperators

__all__ = ["elastic_error_indicators", "scalar_error_indicators"]

Array = npt.NDArray[np.float64]


def _rel(err2: Array, ref2: Array, w: Array, comm: Any = None) -> float:
    """100 sqrt(sum w err2 / sum w ref2); the two sums over the ranks of ``comm`` if given."""
    if comm is None:
        den = float(np.sum(w * ref2))
        return 100.0 * float(np.sqrt(np.sum(w * err2) / den)) if den > 0 else float("nan")
    from dolfinx_meshfree.distributed import allreduce_sum

    num, den = allreduce_sum(np.array([np.sum(w * err2), np.sum(w * ref2)]), comm)
    return 100.0 * float(np.sqrt(num / den)) if den > 0 else float("nan")


def elastic_error_indicators(
    op: PointOperators,
    x: Array,
    coefficients: Array,
    exact_u: Callable[[Array], Array],
    exact_grad: Callable[[Array], Array],
    E: float,
    nu: float,
    comm: Any = None,
) -> dict[str, float]:
    """Relative L2 errors [%] at the quadrature points of ``op`` (physical points ``x``).

    ``comm``: sum the norms over its ranks (each rank holds the points of its owned cells).

    * e_u (2.27): ||u - u_h|| / ||u||;  e_ux, e_uy (2.28): per component;
    * e_dux, e_duy (2.29): ||d_j u_j - d_j u_j^h|| / ||d_j u_j|| (normal strains);
    * e_energy: sqrt(int (eps - eps_h) : C : (eps - eps_h) / int eps : C : eps).
    """
    uh, gh = op.interpolate(coefficients)
    u, g = exact_u(x), exact_grad(x)
    w = op.w
    d = u.shape[1]
    out = {"e_u": _rel(np.sum((u - uh) ** 2, axis=1), np.sum(u**2, axis=1), w, comm)}
    names = "xyz"
    for i in range(d):
        out[f"e_u{names[i]}"] = _rel((u[:, i] - uh[:, i]) ** 2, u[:, i] ** 2, w, comm)
    for j in range(d):
        out[f"e_du{names[j]}"] = _rel((g[:, j, j] - gh[:, j, j]) ** 2, g[:, j, j] ** 2, w, comm)
    C = isotropic_tensor(*lame_parameters(E, nu))[:d, :d, :d, :d]
    eps = 0.5 * (g + np.transpose(g, (0, 2, 1)))
    de = eps - 0.5 * (gh + np.transpose(gh, (0, 2, 1)))
    out["e_energy"] = _rel(
        np.einsum("qij,ijkl,qkl->q", de, C, de), np.einsum("qij,ijkl,qkl->q", eps, C, eps), w, comm
    )
    return out


def scalar_error_indicators(
    op: PointOperators,
    x: Array,
    coefficients: Array,
    exact_u: Callable[[Array], Array],
    exact_grad: Callable[[Array], Array],
    comm: Any = None,
) -> dict[str, float]:
    """Scalar field (Poisson) errors [%]; ``comm`` as in :func:`elastic_error_indicators`.

    e_u = relative L2 error, e_energy = relative H1-seminorm error.
    """
    uh, gh = op.interpolate(np.asarray(coefficients).reshape(-1))
    u, g = exact_u(x), exact_grad(x)
    return {
        "e_u": _rel((u - uh) ** 2, u**2, op.w, comm),
        "e_energy": _rel(np.sum((g - gh) ** 2, axis=1), np.sum(g**2, axis=1), op.w, comm),
    }
