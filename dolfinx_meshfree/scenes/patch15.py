"""Patch test P15: 15 irregular nodes on [0, 2] x [-1, 1], 8 on the boundary (thesis §2.3.2.3).

The thesis's coordinates exist only in its Fig. 2.8, so the layout is generated here
(:func:`generate_nodes`, seed 15) and shipped as ``meshes/patch15.csv``: the four corners, one
node on each side at a random position, and 7 interior nodes drawn uniformly with a minimum
separation of 0.3. The thesis setting is the default for meshfree methods: RKPM made
interpolating by the modified weights (1.44), sinusoidal weight (1.25), rectangular support
h_x = h_y = 1, Gauss on 2 x 2 background cells (6 x 6 points per cell, where the thesis's
Fig. 2.9 stops improving: ``--set quad_degree=3`` gives its 2 x 2, ``7`` its 4 x 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dolfinx_meshfree.params import spec
from dolfinx_meshfree.scenes._patch import (  # noqa: F401  (scene interface)
    E_PATCH,
    MESHES,
    NU_PATCH,
    REQUIRED_GROUPS,
    Dirichlet,
    Integration,
    exact_displacement,
    exact_gradient,
    mesh_from_nodes,
    problem,
    read_nodes,
)
from dolfinx_meshfree.scenes._patch import solver_options as _solver_options

NAME = "patch15"
SUMMARY = "15-node irregular linear patch test on [0,2]x[-1,1] (thesis §2.3.2.3)"
MESHFREE_DEFAULTS = {
    "interpolating": True,
    "kernel": "sinusoidal",
    "support_shape": "rectangular",
    "radius_axes": (1.0, 1.0),
    "wendland_dim": 1,
}


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys)."""

    nodes_file: str = ""  # CSV x,y node layout (default: meshes/patch15.csv)
    field: Literal["elasticity", "poisson"] = "elasticity"  # vector elasticity or scalar Poisson
    cell: Literal["triangle"] = "triangle"
    quad_degree: int = spec(
        11, "-", "0 or [1, 30]", "Gauss degree per grid cell (11: 6 x 6 points)")
    E: float = E_PATCH  # [Pa] (lambda = 0.75, mu = 0.5)
    nu: float = NU_PATCH
    dirichlet: Dirichlet = "auto"  # essential-BC technique (solvers/static.py)
    nitsche_alpha: float = 100.0
    integration: Integration = "auto"  # auto: meshfree on the 2 x 2 background grid; FE gauss
    grid_cells: tuple[int, ...] = (2,)  # background grid cells per direction
    ramp: Literal["linear", "smooth"] = "smooth"  # FE-coupling ramp
    fe_exclude: bool = False  # FE couplings: exclude FE nodes from meshfree neighbourhoods


def generate_nodes(seed: int = 15) -> np.ndarray:
    """Corners, one random node per side, 7 interior nodes (min. separation 0.3), seeded."""
    rng = np.random.default_rng(seed)
    corners = [[0, -1], [2, -1], [2, 1], [0, 1]]
    t = rng.uniform(0.3, 0.7, 4)
    sides = [[2 * t[0], -1], [2, -1 + 2 * t[1]], [2 * t[2], 1], [0, -1 + 2 * t[3]]]
    pts = np.array(corners + sides, dtype=float)
    while len(pts) < 15:
        p = rng.uniform([0.15, -0.85], [1.85, 0.85])
        if np.min(np.linalg.norm(pts - p, axis=1)) >= 0.3:
            pts = np.vstack([pts, p])
    return np.round(pts, 12)


def nodes(p: Parameters) -> np.ndarray:
    """The node layout: ``nodes_file`` or the shipped ``meshes/patch15.csv``."""
    return read_nodes(p.nodes_file or MESHES / "patch15.csv")


def mesh(p: Parameters, msh_path=None):
    """Delaunay mesh of the layout (the "maillage"; integration uses it with integration=gauss)."""
    return mesh_from_nodes(nodes(p), msh_path)


def solver_options(p: Parameters, method: str) -> dict:
    """Issue-4 solver keys; integration=auto is the thesis's 2 x 2 background cells."""
    return _solver_options(p, method, auto_integration="grid")
