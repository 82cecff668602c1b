"""Shared parts of the soil-column scenes (thesis §4.3.1): mesh, spaces, boundary data, output.

A plane-strain column [0, width] x [0, height] on a rigid base: ``bottom`` fixed, ``left`` and
``right`` on rollers (u_x = 0: the 1D oedometric column of the thesis in 2D), the surface
``top`` loaded by a total traction -P (compression). Any FE or meshfree space for u, and for
p (u-p scenes) the same or another (``p_method``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.solvers.boundary import Displacement, Traction
from dolfinx_meshfree.solvers.time_curves import Constant, Ramp

REQUIRED_GROUPS = ("domain", "bottom", "top", "left", "right")


def mesh(p, msh_path=None):
    """Structured column [0, width] x [0, height] with cells of size ``mesh_size``."""
    return build(
        builders.column, height=p.height, width=p.width, mesh_size=p.mesh_size, cell=p.cell,
        msh_path=msh_path,
    )


def spaces(tm: Any, method: str, settings: Any, p_method: str = "") -> tuple[Any, Any]:
    """Displacement space of ``method`` and pressure space of ``p_method`` (default: same)."""
    from dolfinx_meshfree.spaces import make_space

    su = make_space(method, tm.mesh, settings)
    if not p_method or p_method == method:
        return su, make_space(method, tm.mesh, settings)
    return su, make_space(p_method, tm.mesh, settings)


def oedometric_supports() -> list[Displacement]:
    """Fixed base, rollers on both sides."""

    def zero(x, t):
        return np.zeros_like(x)

    return [
        Displacement("bottom", (0, 1), zero),
        Displacement("left", (0,), zero),
        Displacement("right", (0,), zero),
    ]


def surface_load(P: float, ramp: float = 0.0) -> Traction:
    """Total traction (0, -P f(t)) [Pa] on ``top``: a step (ramp = 0) or a ramp of ``ramp`` s."""
    curve = Constant(1.0) if ramp <= 0 else Ramp(t_end=ramp)

    def value(x, n, t):
        out = np.zeros_like(x)
        out[:, 1] = -P * curve(t)
        return out

    return Traction("top", value)


def nodes_at(space: Any, points: np.ndarray) -> np.ndarray:
    """Index of the node of ``space`` nearest to each point (n, d)."""
    X = space.node_coordinates()
    return np.argmin(np.linalg.norm(X[None, :, :] - points[:, None, :], axis=2), axis=1)


def quad_degree(params: Any, method: str, settings: Any) -> int:
    """The columns' quadrature degree (:func:`~dolfinx_meshfree.spaces.quadrature_degree`).

    ``quad_degree`` if > 0, else 2 x the u degree (meshfree: 2 x ``basis_order``).
    """
    from dolfinx_meshfree.spaces import quadrature_degree

    meshfree = 2 * settings.basis_order if settings is not None else 0  # FE: no settings
    return quadrature_degree(method, getattr(params, "quad_degree", 0), meshfree=meshfree)


def figure(out: Path | None):
    """A matplotlib (Agg) figure and axes, or (None, None) without an output directory."""
    if out is None:
        return None, None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Path(out).mkdir(parents=True, exist_ok=True)
    return plt.subplots(figsize=(6, 4))


def save(fig, out: Path, name: str) -> None:
    """Write ``fig`` to out/name and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(Path(out) / name, dpi=120)
    plt.close(fig)
