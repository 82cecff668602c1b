"""Approximation spaces: FE (basix) and meshfree, both yielding PointOperators."""

from __future__ import annotations

from typing import Any

import numpy as np

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.spaces.base import PointOperators, Space, from_csr
from dolfinx_meshfree.spaces.fe import FE_METHODS, FESpace, fe_space

__all__ = [
    "FE_METHODS",
    "FESpace",
    "PointOperators",
    "Space",
    "all_methods",
    "fe_space",
    "from_csr",
    "make_space",
    "mesh_nodes",
    "quadrature_degree",
]

# radial-basis methods need an RBF, not an MLS window: the thesis's Wendland C2 by default
RBF_DEFAULT_KERNEL = {"rpim": "wendland-c2", "mlsrbf": "wendland-c2", "csrbf": "wendland-c2"}
INTERPOLATING = {"rki", "cpum", "pim", "rpim", "csrbf"}  # Kronecker property without modification


def all_methods() -> tuple[str, ...]:
    """FE and meshfree method names (README.md)."""
    from dolfinx_meshfree.meshfree import METHODS

    return tuple(FE_METHODS) + tuple(METHODS)


def quadrature_degree(method: str, requested: int = 0, meshfree: int = 4) -> int:
    """Degree of the cell quadrature of a run: the one policy every scene uses.

    ``requested`` (a scene's ``quad_degree``) when > 0; else FE: twice the element degree
    (exact for the stiffness and mass integrands on affine cells; Q1 -> 2x2 Gauss); meshfree:
    ``meshfree``, the scene's documented default (rational shape functions have no exact
    degree: the thesis's dam uses 3x3 Gauss per cell, its footing 2x2).

    Args:
        method: A method name (:func:`all_methods`).
        requested: The degree asked for; 0 or less: the default.
        meshfree: The degree of a meshfree method when none is asked for.
    """
    if requested > 0:
        return requested
    if method in FE_METHODS:
        return 2 * FE_METHODS[method][1]
    return meshfree


def mesh_nodes(mesh: Any) -> np.ndarray:
    """Geometry nodes of the (affine / bilinear) mesh, (N, gdim): the default meshfree nodes."""
    return mesh.geometry.x[:, : mesh.geometry.dim].copy()


def make_space(
    method: str, mesh: Any, settings: Any = None, nodes: np.ndarray | None = None,
    distributed: bool = False,
):
    """The scalar space of ``method`` on ``mesh`` (FE) or on ``nodes`` (meshfree, default vertices).

    Args:
        method: A method name (:func:`all_methods`).
        mesh: The integration mesh.
        settings: :class:`~dolfinx_meshfree.meshfree.MeshfreeSettings` (meshfree only); its
            ``method`` is replaced by ``method``.
        nodes: Meshfree node cloud (N, gdim); default the mesh's geometry nodes.
        distributed: Meshfree: this rank's part of the space on the geometry nodes of a
            distributed mesh, or of ``nodes`` (the same cloud on every rank, partitioned by
            the mesh): owned nodes + halo, :func:`~dolfinx_meshfree.spaces.
            meshfree_space.distributed_meshfree_space`; collective. FE spaces are
            distributed by dolfinx in any case.
    """
    if method in FE_METHODS:
        return fe_space(mesh, method)
    from dataclasses import replace

    from dolfinx_meshfree.meshfree import METHODS, MeshfreeSettings
    from dolfinx_meshfree.spaces.meshfree_space import meshfree_space

    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(all_methods())}")
    if settings is None:  # RBF methods need an RBF kernel: the thesis's Wendland C2
        settings = MeshfreeSettings(kernel=RBF_DEFAULT_KERNEL.get(method, "spline2"))
    settings = replace(settings, method=method)
    if distributed:
        from dolfinx_meshfree.spaces.meshfree_space import distributed_meshfree_space

        return distributed_meshfree_space(mesh, settings, nodes)
    return meshfree_space(mesh_nodes(mesh) if nodes is None else nodes, settings)


def is_interpolating(space: Any) -> bool:
    """True when nodal coefficients are nodal values (FE, Kronecker-delta meshfree methods)."""
    if isinstance(space, FESpace):
        return True
    s = space.settings
    return s.method in INTERPOLATING or (s.interpolating and s.method != "sph")
