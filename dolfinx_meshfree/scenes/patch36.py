"""Patch test P36: 6 x 6 nodes on [0, 2]^2, regular or irregular (thesis §2.3.2.4)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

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
    grid_nodes,
    mesh_from_nodes,
    perturb_interior,
    problem,
    read_nodes,
)
from dolfinx_meshfree.scenes._patch import solver_options as _solver_options

NAME = "patch36"
SUMMARY = "36-node linear patch test on [0,2]^2, --set layout=regular|irregular (§2.3.2.4)"


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys)."""

    layout: Literal["regular", "irregular"] = spec(
        "regular", "-", "", "shipped node layout: 6 x 6 grid or its perturbed interior")
    nodes_file: str = ""  # CSV x,y node layout overriding `layout` (default: meshes/patch36-*.csv)
    field: Literal["elasticity", "poisson"] = "elasticity"  # vector elasticity or scalar Poisson
    cell: Literal["triangle"] = "triangle"
    quad_degree: int = 0
    E: float = E_PATCH
    nu: float = NU_PATCH
    dirichlet: Dirichlet = "auto"  # essential-BC technique (solvers/static.py)
    nitsche_alpha: float = 100.0  # Nitsche/penalty factor: beta = alpha E / h
    integration: Integration = "auto"  # auto: gauss on the Delaunay "maillage"
    grid_cells: tuple[int, ...] = (5,)  # background grid cells per direction (integration=grid)
    ramp: Literal["linear", "smooth"] = "smooth"  # FE-coupling ramp R (1.48) or R~ (1.52)
    fe_exclude: bool = False  # FE couplings: exclude FE nodes from meshfree neighbourhoods


def solver_options(p: Parameters, method: str) -> dict:
    """Issue-4 solver keys (integration, grid, coupling options)."""
    return _solver_options(p, method)


def generate_nodes(layout: str, seed: int = 36):
    """Regular 6 x 6 grid (spacing 0.4), or its interior moved by up to 0.3 spacing (seeded)."""
    g = grid_nodes(0.0, 0.0, 2.0, 2.0, 6)
    return g if layout == "regular" else perturb_interior(g, 0.4, 0.3, seed)


def nodes(p: Parameters):
    """The node layout: the shipped file of the layout, or ``nodes_file``."""
    path = p.nodes_file or MESHES / f"patch36-{p.layout}.csv"
    return read_nodes(path)


def mesh(p: Parameters, msh_path=None):
    """Delaunay mesh of the layout."""
    return mesh_from_nodes(nodes(p), msh_path)
