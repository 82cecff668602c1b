"""Import the FEniCSx stack in the order the ``dolfinx-solver-real`` wheel requires.

``dolfinx_solver`` must be imported before dolfinx or petsc4py: it loads mpi4py's MPI first and
refuses a foreign petsc4py. Every module of this package imports dolfinx through here.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)
from mpi4py import MPI
from petsc4py import PETSc

import basix
import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
import dolfinx.io
import dolfinx.mesh
import ufl

__all__ = ["MPI", "PETSc", "basix", "dolfinx", "ufl"]
