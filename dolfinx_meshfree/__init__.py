"""dolfinx-meshfree: FEM and meshfree Galerkin methods for finite-strain u-p Biot problems.

The package keeps its import light: dolfinx, petsc4py and gmsh are imported by the modules
that need them (always through :mod:`dolfinx_meshfree._host`, which imports
``dolfinx_solver`` first, as the binary wheel requires).
"""

from __future__ import annotations

from dolfinx_meshfree.errors import InputError, NewtonDivergence, SingularMomentError

__version__ = "0.1.0"

__all__ = ["InputError", "NewtonDivergence", "SingularMomentError", "__version__"]
