"""Process-count guard: every path of this version is serial.

A distributed run needs each stage to know about the other ranks (the mesh partition, the
halo of meshfree supports, global DOF numbers, MPI-reduced norms). Until a path does, running
it with more than one MPI rank must refuse at once: each rank would otherwise solve its own
partition as if it were the whole domain and return a wrong answer with exit status 0.
"""

from __future__ import annotations

from dolfinx_meshfree.errors import InputError

__all__ = ["SerialOnlyError", "require_serial"]


class SerialOnlyError(InputError):
    """A serial-only path was started on more than one MPI rank (exit status 2)."""


def require_serial(what: str, comm=None) -> None:
    """Raise :class:`SerialOnlyError` if ``comm`` (default MPI.COMM_WORLD) has > 1 rank.

    Args:
        what: The path that was started (named in the message).
        comm: An mpi4py communicator, e.g. ``mesh.comm``.
    """
    if comm is None:
        from dolfinx_meshfree._host import MPI

        comm = MPI.COMM_WORLD
    if comm.size > 1:
        raise SerialOnlyError(
            f"{what} is serial-only in this version and was started on {comm.size} MPI ranks "
            "(each rank would solve its own partition as the whole domain); run it without "
            "mpiexec, or with mpiexec -n 1"
        )
