"""Import the FEniCSx stack in the order the ``dolfinx-solver-real`` wheel requires.

``dolfinx_solver`` must be imported before dolfinx or petsc4py: it loads mpi4py's MPI first and
refuses a foreign petsc4py. Every module of this package imports dolfinx through here.
"""

from __future__ import annotations

import os

# PETSc's own SIGINT/SIGTERM handler aborts the process (MPI_Abort, exit 59, staged files
# left behind); the CLI handles both signals itself (dolfinx_meshfree/interrupt.py)
# an MPI job of several ranks: one OpenMP thread per rank unless the user chose otherwise
# (MUMPS's threads on top of the ranks oversubscribe the cores: the distributed u-p solves of
# column-consolidation were 12x slower on 2 ranks, docs/parallel.md); read by the OpenMP
# runtime when PETSc's libraries load below
if max(int(os.environ.get(k, "1") or 1) for k in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE")) > 1:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ["PETSC_OPTIONS"] = (os.environ.get("PETSC_OPTIONS", "") + " -no_signal_handler").strip()

import dolfinx_solver  # noqa: E402, F401  (must precede dolfinx / petsc4py)
from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402

import basix  # noqa: E402
import dolfinx  # noqa: E402
import dolfinx.fem  # noqa: E402
import dolfinx.fem.petsc  # noqa: E402
import dolfinx.io  # noqa: E402
import dolfinx.mesh  # noqa: E402
import ufl  # noqa: E402

__all__ = ["MPI", "PETSc", "basix", "dolfinx", "ufl"]
