"""Linear solves through PETSc (direct LU with MUMPS by default)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import MPI, PETSc

__all__ = ["solve", "to_petsc"]


def to_petsc(A: sp.csr_array, comm: MPI.Comm = MPI.COMM_SELF) -> PETSc.Mat:
    """Wrap a scipy CSR matrix (serial) as a PETSc AIJ matrix (caller destroys it)."""
    A = sp.csr_array(A)
    A.sort_indices()
    M = PETSc.Mat().createAIJ(
        size=A.shape,
        csr=(A.indptr.astype(PETSc.IntType), A.indices.astype(PETSc.IntType), A.data),
        comm=comm,
    )
    M.assemble()
    return M


def solve(
    A: sp.csr_array, b: npt.NDArray[np.float64], solver: str = "mumps"
) -> npt.NDArray[np.float64]:
    """Solve A x = b with a PETSc direct solver (``mumps``, ``superlu_dist`` or ``petsc``).

    Raises:
        RuntimeError: the factorisation failed (singular matrix): the message says so.
    """
    M = to_petsc(A)
    ksp = PETSc.KSP().create(MPI.COMM_SELF)
    try:
        ksp.setOperators(M)
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType(solver)
        if solver == "mumps":
            pc.setFactorSetUpSolverType()
            F = pc.getFactorMatrix()
            F.setMumpsIcntl(24, 1)  # detect null pivots instead of dividing by zero
            F.setMumpsCntl(3, 1e-14)
        x_p, b_p = M.createVecs()
        b_p.array[:] = b
        ksp.solve(b_p, x_p)
        reason = ksp.getConvergedReason()
        if reason < 0:
            raise RuntimeError(
                f"linear solve failed (PETSc reason {reason}): the system is singular — check the "
                "boundary conditions (rigid modes) or the meshfree supports"
            )
        x = x_p.array.copy()
        if not np.all(np.isfinite(x)):
            raise RuntimeError("linear solve produced non-finite values: singular system")
        return x
    finally:
        ksp.destroy()
        M.destroy()
