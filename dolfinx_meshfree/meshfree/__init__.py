"""Meshfree shape-function library: every family of thesis Ch. 1, vectorised over points.

Layers, each importing only those below it: ``settings`` (MeshfreeSettings, the method and
kernel names) and ``neighbors``; the kernels (``kernels``, ``kernels_rbf``); the method
families (``mls``, ``rk``, ``hpclouds``, ``rbf``, ``pim``, ``cpum``; ``_jit`` holds their numba
twins); the dispatcher ``api`` (:func:`shape_functions`); ``multiscale`` above it.

>>> import numpy as np
>>> from dolfinx_meshfree.meshfree import MeshfreeSettings, shape_functions
>>> nodes = np.linspace(0.0, 1.0, 11)[:, None]
>>> sf = shape_functions(nodes, np.array([[0.33]]), MeshfreeSettings(method="efgm"))
>>> round(float(sf.phi.sum()), 12)
1.0
"""

from dolfinx_meshfree.meshfree.api import (
    ShapeFunctions,
    method_function,
    settings_radii,
    shape_functions,
)
from dolfinx_meshfree.meshfree.kernels import get_kernel
from dolfinx_meshfree.meshfree.neighbors import Neighbors, find_neighbors, support_radii
from dolfinx_meshfree.meshfree.settings import KERNELS, METHODS, MeshfreeSettings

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
