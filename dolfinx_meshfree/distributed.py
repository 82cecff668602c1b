"""Distributed linear algebra: the one assembler's local output in PETSc MPIAIJ / ghosted vectors.

Each rank assembles, with the serial kernels of :mod:`dolfinx_meshfree.assembly`, the
contributions of the quadrature points of the cells it *owns* (dolfinx partitions the mesh;
``quadrature.cell_quadrature`` keeps the owned cells) into a local scipy CSR matrix and a local
vector, both in the rank's local blocked numbering ``dof = I * c + i`` with I a local node of
the space's dolfinx index map (owned nodes first, then ghosts). This module turns them into
global objects:

* the matrix by PETSc's COO interface with *global* indices (:func:`petsc_matrix`):
  ``MatSetPreallocationCOO`` computes the parallel pattern (rows owned elsewhere are sent to
  their owner and preallocated there) and ``MatSetValuesCOO`` adds the values, so the rows of
  ghost nodes, which hold a partial sum over this rank's cells, are summed on their owner;
* the vector as a dolfinx ghosted vector (:func:`petsc_vector`): ghost entries are added into
  their owner (``ghostUpdate(ADD, REVERSE)``) and the owners' sums sent back (``FORWARD``);
* essential data by symmetric elimination, as :func:`dolfinx_meshfree.assembly.apply_dirichlet`
  does in serial (:func:`apply_dirichlet`): ``b -= A g``, rows and columns zeroed with a unit
  diagonal, ``b = g`` on the constrained rows;
* the solve by a PETSc KSP on the mesh communicator (:func:`solve`): MUMPS LU by default, any
  PETSc option through ``options`` (``--petsc ksp_type=cg --petsc pc_type=gamg``, or the
  options database with the prefix ``dmf_``: ``PETSC_OPTIONS="-dmf_ksp_type cg"``).

The serial path (one rank, no ``--petsc``) does not come here: it keeps scipy and
:func:`dolfinx_meshfree.solvers.linear.solve`. Reductions of point sums (error norms) go
through :func:`allreduce_sum`. The caller destroys the PETSc objects it is handed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import MPI, PETSc, dolfinx
from dolfinx_meshfree.errors import InputError

__all__ = [
    "OPTIONS_PREFIX",
    "DofLayout",
    "allreduce_max",
    "allreduce_sum",
    "apply_dirichlet",
    "dof_layout",
    "local_solution",
    "lowest_owning_rank",
    "nearest_value",
    "node_sums",
    "petsc_matrix",
    "petsc_vector",
    "probe_values",
    "rigid_body_modes",
    "global_system",
    "solve",
    "solve_local",
]

Array = npt.NDArray[np.float64]

#: Prefix of the PETSc options of the distributed solve (``-dmf_ksp_type cg`` in PETSC_OPTIONS).
OPTIONS_PREFIX = "dmf_"


@dataclass(frozen=True)
class DofLayout:
    """Blocked DOFs of a space on this rank, in dolfinx's index-map order (owned, then ghosts).

    Attributes:
        index_map: The dolfinx IndexMap of the scalar space's nodes.
        bs: Components per node c (block size).
    """

    index_map: Any
    bs: int

    @property
    def comm(self) -> MPI.Comm:
        """The communicator of the index map."""
        return self.index_map.comm

    @property
    def n_owned(self) -> int:
        """Owned blocked DOFs on this rank."""
        return self.index_map.size_local * self.bs

    @property
    def n_local(self) -> int:
        """Owned + ghost blocked DOFs on this rank (the length of the local arrays)."""
        return (self.index_map.size_local + self.index_map.num_ghosts) * self.bs

    @property
    def n_global(self) -> int:
        """Blocked DOFs of the whole problem."""
        return self.index_map.size_global * self.bs

    def global_dofs(self) -> npt.NDArray[np.int64]:
        """Global blocked number of each local blocked DOF, shape (n_local,)."""
        nodes = np.arange(self.index_map.size_local + self.index_map.num_ghosts, dtype=np.int32)
        g = self.index_map.local_to_global(nodes).astype(np.int64)
        return (g[:, None] * self.bs + np.arange(self.bs)).ravel()


def dof_layout(space: Any, c: int) -> DofLayout:
    """The :class:`DofLayout` of a field with ``c`` components on ``space``.

    FE: the dofmap's index map; a distributed meshfree space: its nodes' index map (owned
    nodes, then the halo as ghosts).

    Raises:
        InputError: ``space`` has no index map (a serial meshfree or coupled space).
    """
    V = getattr(space, "V", None)
    if V is not None:
        return DofLayout(V.dofmap.index_map, c)
    index_map = getattr(space, "index_map", None)  # distributed meshfree space: owned + halo
    if index_map is None:
        raise InputError(
            f"{type(space).__name__} has no dolfinx index map: it is serial-only in this "
            "version; run without mpiexec"
        )
    return DofLayout(index_map, c)


def petsc_matrix(K: sp.csr_array, layout: DofLayout) -> PETSc.Mat:
    """Global MPIAIJ matrix from this rank's local contributions ``K`` (n_local, n_local).

    Rows of ghost DOFs (partial sums over this rank's cells) are added on their owner by
    PETSc's COO assembly; the pattern is the union over ranks. Re-adding new values on the
    same pattern: ``A.setValuesCOO(K.data, addv=PETSc.InsertMode.INSERT_VALUES)``.
    """
    if K.shape != (layout.n_local, layout.n_local):
        raise ValueError(f"local matrix {K.shape}: expected ({layout.n_local}, {layout.n_local})")
    K = sp.csr_array(K)
    g = layout.global_dofs()
    rows = np.repeat(g, np.diff(K.indptr))
    cols = g[K.indices]
    A = PETSc.Mat().create(layout.comm)
    sizes = (layout.n_owned, layout.n_global)
    A.setSizes((sizes, sizes), bsize=layout.bs)
    A.setType(PETSc.Mat.Type.AIJ)
    A.setPreallocationCOO(rows.astype(PETSc.IntType), cols.astype(PETSc.IntType))
    A.setValuesCOO(np.asarray(K.data, dtype=PETSc.ScalarType),
                   addv=PETSc.InsertMode.INSERT_VALUES)
    A.assemble()
    return A


def petsc_vector(b: Array, layout: DofLayout) -> PETSc.Vec:
    """Ghosted vector from this rank's local contributions ``b`` (n_local,), summed over ranks."""
    if b.shape != (layout.n_local,):
        raise ValueError(f"local vector {b.shape}: expected ({layout.n_local},)")
    v = dolfinx.la.petsc.create_vector([(layout.index_map, layout.bs)])
    with v.localForm() as loc:
        loc.array[:] = b
    v.ghostUpdate(addv=PETSc.InsertMode.ADD_VALUES, mode=PETSc.ScatterMode.REVERSE)
    v.ghostUpdate(addv=PETSc.InsertMode.INSERT_VALUES, mode=PETSc.ScatterMode.FORWARD)
    return v


def apply_dirichlet(
    A: PETSc.Mat, b: PETSc.Vec, layout: DofLayout, dofs: npt.NDArray[np.int64], values: Array
) -> None:
    """Impose u[dofs] = values by symmetric elimination, the parallel twin of the serial one.

    ``dofs`` are local blocked DOFs (owned and ghost, as ``locate_dofs_topological`` returns
    them: every owner also finds the DOFs of facets on other ranks); each rank constrains the
    rows it owns. Changes ``A`` and ``b`` in place: ``b -= A g``, rows and columns of ``dofs``
    zeroed with a unit diagonal, ``b[dofs] = values``; ghosts of ``b`` updated.
    """
    dofs = np.asarray(dofs, dtype=np.int64)
    owned = dofs < layout.n_owned
    rows, vals = dofs[owned], np.asarray(values, dtype=float)[owned]
    g = A.createVecRight()
    g.array[rows] = vals
    lift = A.createVecLeft()
    A.mult(g, lift)
    b.axpy(-1.0, lift)
    A.zeroRowsColumns(layout.global_dofs()[rows].astype(PETSc.IntType), diag=1.0)
    b.array[rows] = vals
    b.ghostUpdate(addv=PETSc.InsertMode.INSERT_VALUES, mode=PETSc.ScatterMode.FORWARD)
    g.destroy()
    lift.destroy()


def rigid_body_modes(coords: Array, layout: DofLayout) -> PETSc.NullSpace:
    """Rigid-body modes of a 2-D or 3-D displacement field: GAMG's near null space.

    Args:
        coords: Coordinates of the local nodes (owned first), shape (>= n_owned / bs, d).
        layout: DOFs with ``bs = d``.
    """
    d = layout.bs
    x = np.asarray(coords)[: layout.n_owned // d, :d]
    modes = []
    for k in range(d):  # translations
        m = np.zeros((len(x), d))
        m[:, k] = 1.0
        modes.append(m)
    pairs = [(0, 1)] if d == 2 else [(0, 1), (1, 2), (2, 0)]
    for i, j in pairs:  # rotations in the (i, j) planes
        m = np.zeros((len(x), d))
        m[:, i], m[:, j] = -x[:, j], x[:, i]
        modes.append(m)
    vecs = []
    for m in modes:
        v = PETSc.Vec().createMPI((layout.n_owned, layout.n_global), bsize=d, comm=layout.comm)
        v.array[:] = m.ravel()
        vecs.append(v)
    for i, v in enumerate(vecs):  # modified Gram-Schmidt: at most 6 global vectors
        for u in vecs[:i]:
            v.axpy(-u.dot(v), u)
        v.normalize()
    return PETSc.NullSpace().create(vectors=vecs, comm=layout.comm)


def _set_options(ksp: PETSc.KSP, options: Mapping[str, str]) -> list[str]:
    """Put ``options`` (keys with or without a leading '-') under the prefix; returns the keys."""
    db = PETSc.Options()
    keys = []
    for key, value in options.items():
        name = OPTIONS_PREFIX + key.lstrip("-")
        db.setValue(name, value)
        keys.append(name)
    ksp.setOptionsPrefix(OPTIONS_PREFIX)
    return keys


def solve(A: PETSc.Mat, b: PETSc.Vec, options: Mapping[str, str] | None = None) -> PETSc.Vec:
    """Solve A x = b on the matrix's communicator; MUMPS LU unless ``options`` say otherwise.

    Args:
        A: The assembled global matrix.
        b: The right-hand side (ghosted).
        options: PETSc options without the prefix, e.g. ``{"ksp_type": "cg", "pc_type":
            "gamg"}``; they are removed from the options database afterwards.

    Returns:
        x, ghosted like ``b``, ghosts updated (the caller destroys it).

    Raises:
        RuntimeError: the factorisation or the Krylov iteration failed (PETSc's reason given).
        InputError: an option of ``options`` was not used by the solver (misspelt).
    """
    ksp = PETSc.KSP().create(A.getComm())
    keys = _set_options(ksp, dict(options or {}))
    try:
        ksp.setOperators(A)
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType("mumps")
        ksp.setFromOptions()
        if pc.getType() in ("lu", "cholesky") and pc.getFactorSolverType() == "mumps":
            pc.setFactorSetUpSolverType()
            F = pc.getFactorMatrix()
            F.setMumpsIcntl(24, 1)  # detect null pivots instead of dividing by zero
            F.setMumpsCntl(3, 1e-14)
        x = b.duplicate()
        ksp.solve(b, x)
        reason = ksp.getConvergedReason()
        if reason < 0:
            x.destroy()
            raise RuntimeError(
                f"distributed linear solve failed (PETSc reason {reason}, {ksp.getType()}/"
                f"{pc.getType()}): a direct solve means a singular system (check the boundary "
                "conditions); a Krylov solve did not converge (raise --petsc ksp_max_it or "
                "change pc_type)"
            )
        unused = [k[len(OPTIONS_PREFIX):] for k in keys if not PETSc.Options().used(k)]
        if unused:  # a misspelt key must not pass silently
            x.destroy()
            raise InputError(
                f"--petsc {', '.join(unused)}: not used by the solver ({ksp.getType()}/"
                f"{pc.getType()}); check the spelling (PETSc option names without the leading "
                "'-', e.g. ksp_type=cg, pc_type=gamg, ksp_rtol=1e-10)"
            )
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT_VALUES, mode=PETSc.ScatterMode.FORWARD)
        return x
    finally:
        ksp.destroy()
        db = PETSc.Options()
        for key in keys:
            db.delValue(key)


def local_solution(x: PETSc.Vec) -> Array:
    """The local (owned + ghost) entries of a ghosted vector, as a new array (n_local,)."""
    with x.localForm() as loc:
        return loc.array.copy()


def global_system(
    K: sp.csr_array,
    b: Array,
    layout: DofLayout,
    dofs: npt.NDArray[np.int64],
    values: Array,
) -> tuple[PETSc.Mat, PETSc.Vec]:
    """The global matrix and right-hand side with the essential data eliminated.

    Args:
        K: This rank's local matrix (n_local, n_local) from :func:`assembly.assemble_matrix`.
        b: This rank's local right-hand side (n_local,).
        layout: The DOF layout of the field.
        dofs: Local blocked DOFs with essential data (owned and ghost).
        values: Their values.

    Returns:
        (A, b) as PETSc objects the caller destroys.
    """
    A = petsc_matrix(K, layout)
    bv = petsc_vector(np.asarray(b, dtype=float), layout)
    apply_dirichlet(A, bv, layout, dofs, values)
    return A, bv


def solve_local(
    A: PETSc.Mat,
    b: PETSc.Vec,
    layout: DofLayout,
    options: Mapping[str, str] | None = None,
    coords: Array | None = None,
) -> Array:
    """:func:`solve`, returned as this rank's local (owned + ghost) solution (n_local,).

    ``coords`` (node coordinates, owned first): with ``bs = d`` their rigid-body modes are
    attached to ``A`` as the near null space (used by GAMG, ignored by LU).
    """
    nullspace = None
    try:
        if coords is not None and layout.bs > 1 and layout.bs == np.asarray(coords).shape[1]:
            nullspace = rigid_body_modes(coords, layout)
            A.setNearNullSpace(nullspace)
        x = solve(A, b, options)
        try:
            return local_solution(x)
        finally:
            x.destroy()
    finally:
        if nullspace is not None:
            nullspace.destroy()


def node_sums(index_map: Any, values: Array) -> Array:
    """Per-node columns (n_local, k) summed over the ranks that hold each node.

    Each rank's rows are its partial sums (over its own points); the ghosts' parts are added
    into their owners (reverse scatter) and the totals sent back (forward scatter), so every
    rank returns the whole-domain sum of each of its local nodes (owned and ghost).
    """
    values = np.asarray(values, dtype=np.float64)
    n, k = values.shape
    v = dolfinx.la.vector(index_map, k, dtype=np.float64)
    v.array[:] = values.ravel()
    v.scatter_reverse(dolfinx.la.InsertMode.add)
    v.scatter_forward()
    return v.array.reshape(n, k).copy()


def allreduce_sum(values: Array, comm: MPI.Comm) -> Array:
    """Sum of ``values`` (any shape) over the ranks of ``comm``."""
    return comm.allreduce(np.asarray(values, dtype=float), op=MPI.SUM)


def allreduce_max(value: float, comm: MPI.Comm) -> float:
    """Largest ``value`` over the ranks of ``comm``."""
    return float(comm.allreduce(float(value), op=MPI.MAX))


def nearest_value(distance: float, value: Any, comm: MPI.Comm) -> Any:
    """``value`` of the rank whose ``distance`` is smallest (ties: the lowest rank)."""
    pairs = comm.allgather((float(distance), value))
    best = min(range(len(pairs)), key=lambda r: (pairs[r][0], r))
    return pairs[best][1]


def lowest_owning_rank(mesh: Any, x: Array) -> npt.NDArray[np.int32]:
    """Per point (the same array on every rank): the lowest rank whose owned cells contain it.

    comm.size where no rank's cells do; every rank decides alike after one MIN reduction.
    """
    comm, tdim = mesh.comm, mesh.topology.dim
    owned = np.arange(mesh.topology.index_map(tdim).size_local, dtype=np.int32)
    p3 = np.c_[x, np.zeros((len(x), 3 - x.shape[1]))]
    tree = dolfinx.geometry.bb_tree(mesh, tdim, entities=owned)
    hit = dolfinx.geometry.compute_colliding_cells(
        mesh, dolfinx.geometry.compute_collisions_points(tree, p3), p3
    )
    first = np.where(np.diff(hit.offsets) > 0, comm.rank, comm.size).astype(np.int32)
    comm.Allreduce(MPI.IN_PLACE, first, op=MPI.MIN)
    return first


def probe_values(mesh: Any, space: Any, coefficients: Array, x: Array) -> Array:
    """Field values (n, c) at physical points ``x`` (n, gdim), from the ranks that hold them.

    Each point is evaluated in an owned cell of the lowest rank whose owned cells contain it
    and the values are summed over the ranks (the others contribute zero), so every rank
    returns the same array; on one rank this is ``space.operators(located_quadrature(x))``.

    Raises:
        InputError: a point lies outside the mesh (decided on every rank alike).
    """
    from dolfinx_meshfree.integration import located_quadrature

    comm = mesh.comm
    x = np.atleast_2d(np.asarray(x, dtype=float))
    first = lowest_owning_rank(mesh, x)
    if np.any(first == comm.size):
        raise InputError(f"points {x[first == comm.size]} are outside the mesh")
    c = np.asarray(coefficients).reshape(space.n, -1).shape[1]
    values = np.zeros((len(x), c))
    mine = first == comm.rank
    if getattr(space, "index_map", None) is not None:  # meshfree: operators are collective
        from dolfinx_meshfree.integration import point_quadrature

        q = point_quadrature(x[mine], np.ones(int(mine.sum())))
        values[mine] = space.operators(q).value(np.asarray(coefficients).reshape(space.n, c))
    elif mine.any():
        u, _ = space.operators(located_quadrature(mesh, x[mine])).interpolate(
            np.asarray(coefficients).reshape(space.n, c)
        )
        values[mine] = u
    if comm.size > 1:
        comm.Allreduce(MPI.IN_PLACE, values, op=MPI.SUM)
    return values
