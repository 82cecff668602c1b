"""Meshfree approximation spaces behind the same interface as the FE spaces.

Nodes default to the integration mesh's geometry nodes (its vertices for affine/bilinear
cells); any user point cloud works, with the mesh used for integration only. Shape functions
come from :func:`dolfinx_meshfree.meshfree.shape_functions`; they are evaluated once per
quadrature set (Total Lagrangian: once per run) and handed out as padded operators.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.meshfree import MeshfreeSettings, shape_functions
from dolfinx_meshfree.quadrature import Quadrature
from dolfinx_meshfree.spaces.base import PointOperators, from_csr

__all__ = ["MeshfreeSpace", "meshfree_space"]


@dataclass(frozen=True)
class MeshfreeSpace:
    """A meshfree space: nodes, settings, and the shape functions at the nodes.

    Attributes:
        nodes: Node coordinates (N, d) [m].
        settings: Method, kernel, support, basis, ...
        nodal: phi_J(x_I) as CSR (N, ndof): maps coefficients to nodal values
            (u_I = sum_J phi_J(x_I) d_J; not the identity for non-interpolating methods).
    """

    nodes: npt.NDArray[np.float64]
    settings: MeshfreeSettings
    nodal: sp.csr_array

    @property
    def n(self) -> int:
        """Number of coefficients (nodes, or more for h-p clouds)."""
        return self.nodal.shape[1]

    def operators(self, quadrature: Quadrature) -> PointOperators:
        """Shape functions and gradients at the quadrature points."""
        sf = shape_functions(self.nodes, quadrature.x, self.settings, gradient=True)
        return from_csr(sf.phi, sf.dphi, quadrature.w)

    def node_coordinates(self) -> npt.NDArray[np.float64]:
        """Node coordinates (N, d)."""
        return self.nodes

    def nodal_matrix(self) -> sp.csr_array:
        """phi_J(x_I) (N, ndof)."""
        return self.nodal


def meshfree_space(nodes: npt.NDArray[np.float64], settings: MeshfreeSettings) -> MeshfreeSpace:
    """Build a meshfree space on ``nodes`` (N, d) with ``settings`` (validated)."""
    settings.check()
    nodes = np.ascontiguousarray(nodes, dtype=float)
    nodal = shape_functions(nodes, nodes, settings, gradient=False).phi
    return MeshfreeSpace(nodes=nodes, settings=settings, nodal=sp.csr_array(nodal))
