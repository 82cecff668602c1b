"""Shared code of the linear patch tests P5, P15, P36 (thesis §2.3.2).

Plane-strain elasticity with lambda = 0.75 Pa, mu = 0.5 Pa (E = 1.3 Pa, nu = 0.3), u = (x, y)
prescribed on the whole boundary (2.21); the exact solution is u = (x, y) everywhere. The
integration mesh is the Delaunay triangulation of the node layout (the thesis's "maillage"),
so the meshfree nodes are its vertices.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np

from dolfinx_meshfree.meshing import build, builders

REQUIRED_GROUPS = ("domain", "bottom", "right", "top", "left")
E_PATCH, NU_PATCH = 1.3, 0.3  # from lambda = 0.75, mu = 0.5 (thesis §2.3.2.1)
MESHES = Path(__file__).resolve().parents[2] / "meshes"


def grid_nodes(x0: float, y0: float, lx: float, ly: float, n: int) -> np.ndarray:
    """Regular n x n node grid on [x0, x0 + lx] x [y0, y0 + ly]."""
    X, Y = np.meshgrid(np.linspace(x0, x0 + lx, n), np.linspace(y0, y0 + ly, n))
    return np.c_[X.ravel(), Y.ravel()]


def perturb_interior(nodes: np.ndarray, spacing: float, amount: float, seed: int) -> np.ndarray:
    """Move interior nodes by up to ``amount * spacing`` in each direction.

    Seeded, reproducible.
    """
    lo, hi = nodes.min(axis=0), nodes.max(axis=0)
    interior = np.all((nodes > lo + 1e-12) & (nodes < hi - 1e-12), axis=1)
    rng = np.random.default_rng(seed)
    out = nodes.copy()
    out[interior] += rng.uniform(-amount, amount, (interior.sum(), 2)) * spacing
    return out


def read_nodes(path: str | Path) -> np.ndarray:
    """Node layout from a CSV file with columns x, y (header line allowed; io.readers)."""
    from dolfinx_meshfree.io.readers import read_nodes as _read

    return _read(path)


def mesh_from_nodes(nodes: np.ndarray, msh_path=None):
    """Delaunay integration mesh with the nodes as vertices."""
    return build(builders.patch_from_nodes, nodes=nodes, msh_path=msh_path)


SIDES = ("bottom", "right", "top", "left")

#: ``--set dirichlet=`` values (dolfinx_meshfree.solvers.static) and ``--set integration=``
#: values (dolfinx_meshfree.integration); ``auto`` = the scene's thesis setting.
Dirichlet = Literal["auto", "strong", "nitsche", "penalty", "lagrange", "fe-line", "fe-row"]
Integration = Literal["auto", "gauss", "grid", "nodal", "stress-points", "scni", "vci"]


def solver_options(p, method: str, auto_integration: str = "gauss") -> dict:
    """Solver keywords of the issue-4 keys.

    ``integration=auto`` -> ``auto_integration`` for meshfree methods, ``gauss`` for FE.
    """
    from dolfinx_meshfree.spaces import FE_METHODS

    integration = p.integration
    if integration == "auto":
        integration = "gauss" if method in FE_METHODS else auto_integration
    return {
        "integration": integration,
        "grid_cells": tuple(p.grid_cells),
        "ramp": p.ramp,
        "fe_exclude": p.fe_exclude,
    }


def problem(p):
    """Elasticity: u = (x, y) on the whole boundary; Poisson: u = 1 + x + 2 y."""
    from dolfinx_meshfree.solvers.boundary import Displacement

    if p.field == "poisson":
        return [Displacement(g, (0,), lambda x, t: exact_scalar(x)[:, None]) for g in SIDES], []
    lin = lambda x, t: np.array(x[:, :2], dtype=float)  # noqa: E731
    return [Displacement(g, (0, 1), lin) for g in SIDES], []


def exact_scalar(x):
    """Poisson patch field u = 1 + x + 2 y (harmonic, linear)."""
    return 1.0 + x[:, 0] + 2.0 * x[:, 1]


def exact_displacement(x, p):
    """Exact field: (x, y) (elasticity) or 1 + x + 2 y (Poisson)."""
    if p.field == "poisson":
        return exact_scalar(x)
    return np.array(x[:, :2], dtype=float)


def exact_gradient(x, p):
    """Grad u = I (elasticity) or (1, 2) (Poisson)."""
    if p.field == "poisson":
        return np.broadcast_to([1.0, 2.0], (len(x), 2)).copy()
    return np.broadcast_to(np.eye(2), (len(x), 2, 2)).copy()
