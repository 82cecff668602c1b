"""Lagrange finite-element spaces (P1, P2, Q1, Q2) through basix tabulation.

The scalar basis is numbered as the dolfinx scalar space ``V`` numbers its local DOFs (owned
then ghost), so the custom assembler and ``dolfinx.fem.petsc`` produce the same matrices; a
vector field with c components uses blocked numbering ``dof = I * c + i``, as a dolfinx
blocked space does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import dolfinx
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.quadrature import Quadrature, geometry_jacobian
from dolfinx_meshfree.spaces.base import PointOperators

__all__ = ["FE_METHODS", "FESpace", "fe_space"]

# method name -> (cell type, degree)
FE_METHODS = {
    "fem-p1": ("triangle", 1),
    "fem-p2": ("triangle", 2),
    "fem-q1": ("quadrilateral", 1),
    "fem-q2": ("quadrilateral", 2),
}


@dataclass(frozen=True)
class FESpace:
    """A scalar Lagrange space on the integration mesh.

    Attributes:
        V: The dolfinx scalar function space.
    """

    V: Any

    @property
    def n(self) -> int:
        """Local DOFs (owned + ghost)."""
        im = self.V.dofmap.index_map
        return im.size_local + im.num_ghosts

    @property
    def degree(self) -> int:
        """Polynomial degree."""
        return self.V.ufl_element().basix_element.degree

    def operators(self, quadrature: Quadrature) -> PointOperators:
        """Tabulate basis values and physical gradients at the quadrature points.

        grad phi = J^{-T} grad_X phi_ref, with J the geometry Jacobian at each point.
        """
        element = self.V.ufl_element().basix_element
        if self.V.element.needs_dof_transformations:
            raise NotImplementedError("elements needing DOF transformations (degree > 2)")
        mesh = self.V.mesh
        tab = element.tabulate(1, quadrature.X)[..., 0]  # (1 + tdim, nq, ndofs)
        _, J = geometry_jacobian(mesh, quadrature.cell, quadrature.X)
        if J.shape[1] == J.shape[2]:
            K = np.linalg.inv(J)  # (nq, tdim, gdim)
        else:
            K = np.linalg.pinv(J)
        grads = np.einsum("jqa,qjk->qak", tab[1:], K)
        values = np.concatenate([tab[0][..., None], grads], axis=2)
        index = self.V.dofmap.list[quadrature.cell].astype(np.int64)
        return PointOperators(index=index, values=values, w=quadrature.w, n=self.n)

    def node_coordinates(self) -> npt.NDArray[np.float64]:
        """DOF coordinates (N, gdim)."""
        return self.V.tabulate_dof_coordinates()[:, : self.V.mesh.geometry.dim]

    def nodal_matrix(self) -> sp.csr_array:
        """Lagrange elements interpolate: the identity."""
        return sp.identity(self.n, format="csr")


def fe_space(mesh: Any, method: str) -> FESpace:
    """Scalar FE space for a method name (``fem-p1`` ... ``fem-q2``) on ``mesh``.

    Raises:
        InputError: Unknown method, or a cell type that does not match the method.
    """
    if method not in FE_METHODS:
        raise InputError(f"unknown FE method {method!r}; choose one of {', '.join(FE_METHODS)}")
    cell, degree = FE_METHODS[method]
    actual = mesh.topology.cell_type.name
    if actual != cell:
        hint = "triangle" if actual == "triangle" else "quadrilateral"
        alt = [m for m, (c, d) in FE_METHODS.items() if c == hint and d == degree]
        raise InputError(
            f"method {method} needs {cell} cells but the mesh has {actual} cells; use "
            f"--method {alt[0]} or --set cell={cell}"
        )
    return FESpace(dolfinx.fem.functionspace(mesh, ("Lagrange", degree)))
