"""Meshfree shape-function library: every family of thesis Ch. 1, vectorised over points.

>>> import numpy as np
>>> from dolfinx_meshfree.meshfree import MeshfreeSettings, shape_functions
>>> nodes = np.linspace(0.0, 1.0, 11)[:, None]
>>> sf = shape_functions(nodes, np.array([[0.33]]), MeshfreeSettings(method="efgm"))
>>> round(float(sf.phi.sum()), 12)
1.0
"""

from dolfinx_meshfree.meshfree.api import (
    METHODS,
    MeshfreeSettings,
    ShapeFunctions,
    method_function,
    settings_radii,
    shape_functions,
)
from dolfinx_meshfree.meshfree.kernels import KERNELS, get_kernel
from dolfinx_meshfree.meshfree.neighbors import Neighbors, find_neighbors, support_radii

__all__ = [
    "KERNELS",
    "METHODS",
    "MeshfreeSettings",
    "Neighbors",
    "ShapeFunctions",
    "find_neighbors",
    "get_kernel",
    "method_function",
    "settings_radii",
    "shape_functions",
    "support_radii",
]
