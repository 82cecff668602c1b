"""The linear algebra of the u-p driver: serial (scipy + one-rank PETSc) or distributed (MPI).

The time loop (:func:`~dolfinx_meshfree.solvers.dynamic.simulate`), the Newton step
(:func:`~dolfinx_meshfree.solvers.newton.newton_step`) and the linear step
(:func:`~dolfinx_meshfree.solvers.linear_step.linear_step`) reach vectors and matrices only
through the few operations of this module (``Setup.algebra``):

* ``accumulate(R)``: a residual assembled from this rank's points made the whole residual at
  every local DOF (identity in serial);
* ``free_dofs(fixed, n)``: the DOFs without strong data, ``field_norms(v[free], is_u, free)``:
  the Euclidean norms of the u and p parts over the whole problem (3.151), (3.152);
* ``factorise(factor, K[free, free], solver, free)`` and ``factor.solve(rhs)``: the LU of the
  free-free tangent, reused (numeric refactorisation) while its pattern holds;
* ``products(K, factor, vectors)`` / ``column_products``: K v for the convergence references;
* ``all_finite``, ``all_ranks``, ``any_rank``, ``max``: decisions every rank takes alike;
  ``counts`` and ``count_rows``: a law's per-point counts (``check_step``, ``step_stats``)
  summed over the ranks, so the decisions they drive and the reports are the serial ones.

:data:`SERIAL` is the serial implementation, each operation exactly the expression the
driver used before (its results are bit-identical). :class:`DistributedAlgebra` is the MPI
one (docs/parallel.md): the local arrays of the driver are in the local numbering of the
spaces' dolfinx index maps (owned nodes first, then ghosts; U blocked ``I d + i``, then P),
the one assembler sums over the points of the owned cells, so a local residual or matrix holds
this rank's partial sums. ``accumulate`` adds the ghost rows into their owners and sends the
sums back (every local entry is then the whole residual); norms sum the squares of the owned
entries over the ranks; the free-free matrix is a PETSc MPIAIJ by the COO interface with a
global numbering of the free DOFs (the owned free DOFs of rank r numbered after those of the
ranks before it, in local order, the ghosts' numbers sent by their owners), factorised by
MUMPS; the solution's ghost entries are sent by their owners, so every local vector stays
consistent. Every decision that opens a collective (a new factorisation or a refactorisation,
a new set of prescribed DOFs) is reduced first, so all ranks take it together.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree._host import MPI, PETSc, dolfinx
from dolfinx_meshfree.errors import NewtonDivergence

__all__ = ["SERIAL", "DistributedAlgebra", "DistributedFactor", "SerialAlgebra", "algebra"]

Array = npt.NDArray[np.float64]


class SerialAlgebra:
    """The serial operations (one process): exactly the driver's expressions before MPI."""

    distributed = False

    def accumulate(self, R: Array) -> Array:
        """The residual itself (one rank holds every point)."""
        return R

    def assembled_norm(self, v: Array, field: str) -> float:
        """||v|| of an assembled vector of the ``field`` ("u" or "p") space."""
        return float(np.linalg.norm(v))

    def free_dofs(self, fixed: npt.NDArray[np.int64], n: int) -> npt.NDArray[np.int64]:
        """The DOFs 0..n-1 without strong data, sorted."""
        return np.setdiff1d(np.arange(n), fixed)

    def field_norms(self, v_free: Array, is_u: npt.NDArray[np.bool_],
                    free: npt.NDArray[np.int64]) -> Array:
        """Euclidean norms of the u and p parts of a free-DOF vector."""
        return np.array([np.linalg.norm(v_free[is_u]), np.linalg.norm(v_free[~is_u])])

    def factorise(self, factor: Any, K: sp.csr_array, solver: str,
                  free: npt.NDArray[np.int64]) -> Any:
        """:func:`~dolfinx_meshfree.solvers.newton.factorise` (refactorised when possible)."""
        from dolfinx_meshfree.solvers.newton import factorise

        return factorise(factor, K, solver)

    def factor(self, K: sp.csr_array, free: npt.NDArray[np.int64], solver: str = "mumps"
               ) -> Any:
        """A new factorisation of K (the caller destroys it)."""
        from dolfinx_meshfree.solvers.newton import Factor

        return Factor(K, solver)

    def products(self, K: sp.csr_array, factor: Any, vectors: Sequence[Array]) -> list[Array]:
        """K v for each free-DOF vector v (K: the matrix ``factor`` was made from)."""
        return [K @ v for v in vectors]

    def column_products(self, K: sp.csr_array, factor: Any, v: Array,
                        parts: Sequence[npt.NDArray[np.bool_]]) -> list[Array]:
        """K[:, part] v[part] for each column mask ``part``."""
        return [K[:, part] @ v[part] for part in parts]

    def all_finite(self, v: Array) -> bool:
        """True when every entry of v is finite."""
        return bool(np.all(np.isfinite(v)))

    def all_ranks(self, flag: bool) -> bool:
        """``flag`` (one rank)."""
        return bool(flag)

    def any_rank(self, flag: bool) -> bool:
        """``flag`` (one rank)."""
        return bool(flag)

    def max(self, value: float) -> float:
        """``value`` (one rank)."""
        return value

    def counts(self, counts: dict[str, int]) -> dict[str, int]:
        """``counts`` (one rank)."""
        return counts

    def count_rows(self, rows: npt.NDArray[np.int64], max_columns: Sequence[int] = ()
                   ) -> npt.NDArray[np.int64] | None:
        """``rows`` (one rank)."""
        return rows


#: The serial implementation (the default of every run on one rank).
SERIAL = SerialAlgebra()


def algebra(s: Any) -> Any:
    """The algebra of a set-up (``Setup.algebra``; serial when unset)."""
    la = getattr(s, "algebra", None)
    return SERIAL if la is None else la


class _Numbering:
    """Global numbers of the free DOFs of one set of prescribed DOFs (see the module doc)."""

    def __init__(self, la: DistributedAlgebra, free: npt.NDArray[np.int64], n: int) -> None:
        comm = la.comm
        self.n = n  # length of the full local vectors (nu, or nu + np)
        self.free = free
        self.owned = la.owned[:n][free]  # free entries this rank owns (in local order)
        self.n_owned = int(self.owned.sum())
        offset = comm.exscan(self.n_owned)
        self.offset = 0 if offset is None else int(offset)
        self.n_global = int(comm.allreduce(self.n_owned, op=MPI.SUM))
        g = np.full(n, -1.0)
        g[free[self.owned]] = self.offset + np.arange(self.n_owned, dtype=np.float64)
        g = la.forward(g)  # the ghosts' numbers, from their owners
        self.global_index = g[free].astype(np.int64)
        if np.any(self.global_index < 0):  # a ghost free here, prescribed at its owner
            raise RuntimeError("distributed algebra: the owner of a ghost DOF prescribes it")


class DistributedFactor:
    """MUMPS LU of the free-free matrix K, an MPIAIJ assembled from the ranks' local parts.

    The interface of :class:`~dolfinx_meshfree.solvers.newton.Factor` (``solve``,
    ``refactor``, ``destroy``, ``solver``); the matrix ``M`` also serves the products of
    :meth:`DistributedAlgebra.products`. ``solver`` is kept as asked (the caller's reuse
    test) but the factorisation is always MUMPS: PETSc's own LU is serial.
    """

    def __init__(self, la: DistributedAlgebra, K: sp.csr_array, numbering: _Numbering,
                 solver: str = "mumps") -> None:
        self.la = la
        self.solver = solver
        self.numbering = numbering
        K = sp.csr_array(K)
        K.sort_indices()
        self.pattern = (K.shape, K.indptr.copy(), K.indices.copy())
        g = numbering.global_index
        rows = np.repeat(g, np.diff(K.indptr))
        cols = g[K.indices]
        sizes = (numbering.n_owned, numbering.n_global)
        self.M = PETSc.Mat().create(la.comm)
        self.M.setSizes((sizes, sizes))
        self.M.setType(PETSc.Mat.Type.AIJ)
        self.M.setPreallocationCOO(rows.astype(PETSc.IntType), cols.astype(PETSc.IntType))
        self._set(K.data)
        self.ksp = PETSc.KSP().create(la.comm)
        self.ksp.setOperators(self.M)
        self.ksp.setType("preonly")
        pc = self.ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType("mumps")
        self.x, self.b = self.M.createVecs()

    def _set(self, data: Array) -> None:
        self.M.setValuesCOO(np.asarray(data, dtype=PETSc.ScalarType),
                            addv=PETSc.InsertMode.INSERT_VALUES)
        self.M.assemble()

    def _local(self, owned_values: Array) -> Array:
        """A free-DOF vector from its owned entries, the ghosts' entries from their owners."""
        nb = self.numbering
        full = np.zeros(nb.n)
        full[nb.free[nb.owned]] = owned_values
        return self.la.forward(full)[nb.free]

    def solve(self, rhs: Array) -> Array:
        """K^-1 rhs (free-DOF vectors, ghosts consistent); NewtonDivergence if singular.

        A non-finite entry on any rank makes the whole solution NaN on every rank, so the
        caller's local finiteness test decides alike everywhere.
        """
        self.b.array[:] = rhs[self.numbering.owned]
        try:
            self.ksp.solve(self.b, self.x)
        except PETSc.Error:
            raise NewtonDivergence(
                "the tangent is singular (check boundary conditions, supports, or dt)"
            ) from None
        if self.ksp.getConvergedReason() < 0:
            raise NewtonDivergence(
                "the tangent is singular (check boundary conditions, supports, or dt)"
            )
        x = self._local(self.x.array)
        if not self.la.all_finite(x):
            x[:] = np.nan
        return x

    def multiply(self, v: Array) -> Array:
        """K v for a free-DOF vector v (ghosts consistent)."""
        self.x.array[:] = v[self.numbering.owned]
        self.M.mult(self.x, self.b)
        return self._local(self.b.array)

    def same_pattern(self, K: sp.csr_array) -> bool:
        """True when K has the stored sparsity pattern on this rank."""
        shape, indptr, indices = self.pattern
        return K.shape == shape and np.array_equal(K.indptr, indptr) and np.array_equal(
            K.indices, indices
        )

    def refactor(self, K: sp.csr_array) -> bool:
        """Numeric refactorisation with K's values if every rank's K has the stored pattern.

        The answer is the same on every rank (reduced): a False makes all build anew.
        """
        K = sp.csr_array(K)
        K.sort_indices()
        if not self.la.all_ranks(self.same_pattern(K)):
            return False
        self._set(K.data)
        self.ksp.setOperators(self.M)
        return True

    def destroy(self) -> None:
        """Free the PETSc objects."""
        for obj in (self.ksp, self.M, self.x, self.b):
            obj.destroy()


class DistributedAlgebra:
    """The driver's operations on a distributed mesh (module docstring).

    Args:
        layout_u: :class:`~dolfinx_meshfree.distributed.DofLayout` of U (block size d).
        layout_p: Of P (block size 1); None when drained.
    """

    distributed = True

    def __init__(self, layout_u: Any, layout_p: Any = None) -> None:
        self.comm = layout_u.comm
        self.layout_u, self.layout_p = layout_u, layout_p
        self.nu = layout_u.n_local
        self.np = 0 if layout_p is None else layout_p.n_local
        self.owned = np.zeros(self.nu + self.np, dtype=bool)
        self.owned[: layout_u.n_owned] = True
        if layout_p is not None:
            self.owned[self.nu : self.nu + layout_p.n_owned] = True
        self._vu = dolfinx.la.vector(layout_u.index_map, layout_u.bs)
        self._vp = None if layout_p is None else dolfinx.la.vector(layout_p.index_map, 1)
        self._numberings: dict[tuple[int, bytes], _Numbering] = {}

    # -- ghost exchange ------------------------------------------------------------------
    def _parts(self, n: int) -> list[tuple[slice, Any]]:
        if n == self.nu:
            return [(slice(0, self.nu), self._vu)]
        if n == self.nu + self.np:
            return [(slice(0, self.nu), self._vu), (slice(self.nu, n), self._vp)]
        raise ValueError(f"distributed algebra: a vector of {n} entries (local u {self.nu}, "
                         f"p {self.np})")

    @staticmethod
    def _exchange(vec: Any, values: Array, add: bool) -> Array:
        vec.array[:] = values
        if add:
            vec.scatter_reverse(dolfinx.la.InsertMode.add)
        vec.scatter_forward()
        return vec.array.copy()

    def _exchanged(self, v: Array, add: bool) -> Array:
        v = np.asarray(v, dtype=np.float64)
        out = np.empty_like(v)
        for part, vec in self._parts(v.size):
            if vec is not None:
                out[part] = self._exchange(vec, v[part], add)
        return out

    def accumulate(self, R: Array) -> Array:
        """Local partial sums -> the whole residual at every local DOF (owned and ghost)."""
        return self._exchanged(R, True)

    def forward(self, v: Array) -> Array:
        """The owners' entries sent to the ghosts (a full local vector, nu or nu + np)."""
        return self._exchanged(v, False)

    def assembled_norm(self, v: Array, field: str) -> float:
        """||v|| over the whole problem of a locally assembled vector of one field."""
        vec, layout = (self._vu, self.layout_u) if field == "u" else (self._vp, self.layout_p)
        w = self._exchange(vec, np.asarray(v, dtype=np.float64), True)[: layout.n_owned]
        return float(np.sqrt(self.comm.allreduce(float(w @ w), op=MPI.SUM)))

    # -- free DOFs, norms ----------------------------------------------------------------
    def free_dofs(self, fixed: npt.NDArray[np.int64], n: int) -> npt.NDArray[np.int64]:
        """The free local DOFs of 0..n-1, sorted; their global numbering is made (collective).

        The prescribed sets of owners and ghosts must agree (``locate_dofs_topological``
        finds the DOFs of remote facets): checked once per set.
        """
        key = (n, np.asarray(fixed, dtype=np.int64).tobytes())
        if self.all_ranks(key in self._numberings):
            return self._numberings[key].free
        mask = np.zeros(n)
        mask[fixed] = 1.0
        owners = self.forward(mask)  # the owners' decision at every ghost
        if not self.all_ranks(np.array_equal(owners, mask)):
            raise RuntimeError(
                "distributed algebra: owners and ghosts disagree on the prescribed DOFs"
            )
        free = np.setdiff1d(np.arange(n), fixed)
        numbering = _Numbering(self, free, n)
        self._numberings.clear()  # one set of prescribed DOFs at a time
        self._numberings[key] = numbering
        return free

    def _numbering(self, free: npt.NDArray[np.int64]) -> _Numbering:
        for nb in self._numberings.values():
            if nb.free is free or np.array_equal(nb.free, free):
                return nb
        raise RuntimeError("distributed algebra: free DOFs not made by free_dofs")

    def field_norms(self, v_free: Array, is_u: npt.NDArray[np.bool_],
                    free: npt.NDArray[np.int64]) -> Array:
        """Norms of the u and p parts over the owned free DOFs of every rank."""
        own = self.owned[free]
        vu, vp = v_free[is_u & own], v_free[~is_u & own]
        sq = np.array([vu @ vu, vp @ vp], dtype=np.float64)
        self.comm.Allreduce(MPI.IN_PLACE, sq, op=MPI.SUM)
        return np.sqrt(sq)

    # -- factorisation, products ---------------------------------------------------------
    def factor(self, K: sp.csr_array, free: npt.NDArray[np.int64], solver: str = "mumps"
               ) -> DistributedFactor:
        """A new factorisation of the local parts K of the free-free matrix."""
        return DistributedFactor(self, K, self._numbering(free), solver)

    def factorise(self, factor: Any, K: sp.csr_array, solver: str,
                  free: npt.NDArray[np.int64]) -> DistributedFactor:
        """Refactorise ``factor`` with K if every rank's pattern and the free set hold."""
        nb = self._numbering(free)
        if factor is not None:
            same = factor.solver == solver and factor.numbering is nb  # alike on all ranks
            if same and factor.refactor(K):
                return factor
            factor.destroy()
        return DistributedFactor(self, K, nb, solver)

    def products(self, K: sp.csr_array, factor: DistributedFactor, vectors: Sequence[Array]
                 ) -> list[Array]:
        """K v by the global matrix of ``factor`` (made from K)."""
        return [factor.multiply(v) for v in vectors]

    def column_products(self, K: sp.csr_array, factor: DistributedFactor, v: Array,
                        parts: Sequence[npt.NDArray[np.bool_]]) -> list[Array]:
        """K[:, part] v[part] = K (v masked to ``part``), by the global matrix."""
        return [factor.multiply(np.where(part, v, 0.0)) for part in parts]

    # -- decisions -----------------------------------------------------------------------
    def all_finite(self, v: Array) -> bool:
        """Every entry on every rank finite."""
        return self.all_ranks(bool(np.all(np.isfinite(v))))

    def all_ranks(self, flag: bool) -> bool:
        """True when ``flag`` holds on every rank."""
        return bool(self.comm.allreduce(int(bool(flag)), op=MPI.MIN))

    def any_rank(self, flag: bool) -> bool:
        """True when ``flag`` holds on some rank."""
        return bool(self.comm.allreduce(int(bool(flag)), op=MPI.MAX))

    def max(self, value: float) -> float:
        """The largest ``value`` over the ranks."""
        return float(self.comm.allreduce(float(value), op=MPI.MAX))

    def counts(self, counts: dict[str, int]) -> dict[str, int]:
        """Per-key sums over the ranks of a law's point counts (``law.check_step``).

        Every rank gets the same dict (the keys of all ranks, in first-seen order), so a
        decision on a count (re-deciding pass or not) is the same everywhere.
        """
        total: dict[str, int] = {}
        for part in self.comm.allgather(dict(counts)):
            for key, n in part.items():
                total[key] = total.get(key, 0) + int(n)
        return total

    def count_rows(self, rows: npt.NDArray[np.int64], max_columns: Sequence[int] = ()
                   ) -> npt.NDArray[np.int64] | None:
        """Rows of point counts (``law.step_stats``) summed over the ranks.

        ``max_columns``: columns that are flags (the largest is kept, not the sum). None on
        every rank when the ranks' row shapes differ (the report then leaves the rows out).
        """
        rows = np.asarray(rows, dtype=np.int64)
        shapes = self.comm.allgather(rows.shape)
        if any(sh != shapes[0] for sh in shapes):
            return None
        rows = np.ascontiguousarray(rows)
        total = np.empty_like(rows)
        self.comm.Allreduce(rows, total, op=MPI.SUM)
        for c in max_columns:
            col = np.ascontiguousarray(rows[:, c])
            largest = np.empty_like(col)
            self.comm.Allreduce(col, largest, op=MPI.MAX)
            total[:, c] = largest
        return total
