"""Patch test P5: 4 corners + one interior node on [0, 1]^2 (thesis §2.3.2.2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.scenes._patch import (  # noqa: F401  (scene interface)
    E_PATCH,
    NU_PATCH,
    REQUIRED_GROUPS,
    exact_displacement,
    exact_gradient,
    mesh_from_nodes,
    problem,
)

NAME = "patch5"
SUMMARY = "5-node linear patch test, interior node at --set interior=x,y (thesis §2.3.2.2)"


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys)."""

    interior: tuple[float, ...] = (0.5, 0.6)  # interior node (x_i, y_i) [m]
    field: Literal["elasticity", "poisson"] = "elasticity"  # vector elasticity or scalar Poisson
    cell: Literal["triangle"] = "triangle"  # 5 nodes triangulate only
    quad_degree: int = 0
    E: float = E_PATCH
    nu: float = NU_PATCH
    dirichlet: Literal["auto", "strong", "nitsche", "penalty"] = "auto"
    nitsche_alpha: float = 100.0

    def check(self) -> None:
        """Validate the interior node."""
        if len(self.interior) != 2 or not all(0 < c < 1 for c in self.interior):
            raise InputError(f"interior={self.interior}: give x,y strictly inside (0, 1)")


def nodes(p: Parameters) -> np.ndarray:
    """The five nodes."""
    return np.array([[0, 0], [1, 0], [1, 1], [0, 1], list(p.interior)], dtype=float)


def mesh(p: Parameters, msh_path=None):
    """Four triangles around the interior node."""
    return mesh_from_nodes(nodes(p), msh_path)
