"""Patch test P5: 4 corners + one interior node on [0, 1]^2 (thesis §2.3.2.2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.params import spec
from dolfinx_meshfree.scenes._patch import (  # noqa: F401  (scene interface)
    E_PATCH,
    NU_PATCH,
    REQUIRED_GROUPS,
    Dirichlet,
    Integration,
    exact_displacement,
    exact_gradient,
    mesh_from_nodes,
    problem,
)
from dolfinx_meshfree.scenes._patch import solver_options as _solver_options

NAME = "patch5"
SUMMARY = "5-node linear patch test, interior node at --set interior=x,y (thesis §2.3.2.2)"

# Thesis setting (digest §7.2): every MLS/RK method made interpolating by the modified weights
# (1.44), Spline2 (RPIM / MLS-RBF: Wendland C2 with d = 1, l = 2, picked by run_scene), radial
# support of absolute radius h_max = 1.2. Rectangular case (Tabl. 2.4):
# --set support_shape=rectangular --set radius_axes=0.5,1 (PIM remedies: radius_axes=0.6,0.8).
MESHFREE_DEFAULTS = {"interpolating": True, "radius": 1.2, "wendland_dim": 1}


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys)."""

    interior: tuple[float, ...] = spec((0.5, 0.6), "m", "(0, 1)", "interior node x,y", length=2)
    field: Literal["elasticity", "poisson"] = "elasticity"  # vector elasticity or scalar Poisson
    cell: Literal["triangle"] = "triangle"  # 5 nodes triangulate only
    quad_degree: int = spec(
        3, "-", "0 or [1, 30]", "Gauss degree (3: 2 x 2 points on the one grid cell)")
    E: float = spec(E_PATCH, "Pa", "(0, 1e13]", "Young's modulus (lambda = 0.75, mu = 0.5)")
    nu: float = NU_PATCH
    dirichlet: Dirichlet = "auto"  # essential-BC technique (solvers/static.py)
    nitsche_alpha: float = 100.0
    integration: Integration = "auto"  # auto: meshfree on ONE grid cell = Omega (thesis); FE gauss
    grid_cells: tuple[int, ...] = (1,)  # background grid cells per direction (integration=grid)
    ramp: Literal["linear", "smooth"] = "smooth"  # FE-coupling ramp
    fe_exclude: bool = False  # FE couplings: exclude FE nodes from meshfree neighbourhoods

    def check(self) -> None:
        """Validate the interior node."""
        if len(self.interior) != 2 or not all(0 < c < 1 for c in self.interior):
            raise InputError(f"interior={self.interior}: give x,y strictly inside (0, 1)")


def solver_options(p: Parameters, method: str) -> dict:
    """Issue-4 solver keys; integration=auto is the thesis's single 2 x 2 Gauss cell."""
    return _solver_options(p, method, auto_integration="grid")


def nodes(p: Parameters) -> np.ndarray:
    """The five nodes."""
    return np.array([[0, 0], [1, 0], [1, 1], [0, 1], list(p.interior)], dtype=float)


def mesh(p: Parameters, msh_path=None):
    """Four triangles around the interior node."""
    return mesh_from_nodes(nodes(p), msh_path)
