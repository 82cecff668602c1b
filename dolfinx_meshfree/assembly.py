"""The one assembler: residuals and tangents from pointwise integrands, for every space.

With test functions v and a field u of c components, the residual is

    R_{I i} = sum_q w_q [ phi_I(X_q) f0_i(X_q) + sum_k dphi_I/dX_k(X_q) f1_{ik}(X_q) ],

stored together as ``f (nq, c, 1 + d)`` with ``f[:, :, 0] = f0`` and ``f[:, :, 1:] = f1``.
The tangent uses the same "value + gradient" slot convention on both sides,
``a (nq, c_test, 1 + d, c_trial, 1 + d)``:

    K_{I i, J j} = sum_q w_q sum_{k, l} G_I^k(X_q) a_{i k j l}(X_q) G_J^l(X_q),

with G^0 = phi and G^{1+k} = d phi / dX_k. FEM, meshfree and coupled spaces all arrive here as
:class:`~dolfinx_meshfree.spaces.base.PointOperators` (the thesis's ``loopPoint`` idea, as
arrays). DOFs are blocked: ``dof = I * c + i``.

The matrix scatter is an irregular loop, so it is compiled with numba (``_scatter_csr``, one
kernel per component and slot count): the position in the CSR data of every (point, test slot,
trial slot) is found once per pair of operators (:class:`MatrixPlan`, :func:`matrix_plan`),
and each assembly adds into the flat CSR values directly; :func:`assemble_matrix_reference` is
the pure scipy version that the tests compare it with. Shapes up to ``UNROLL_LIMIT`` (every
2D block, the 3D ones up to 3 x 3 components) use a generated twin of ``_scatter_csr`` whose
work array is scalar locals (:func:`_scatter_source`): the same sums, 2x faster.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numba
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.spaces.base import PointOperators

__all__ = [
    "apply_dirichlet",
    "assemble_matrix",
    "assemble_matrix_reference",
    "assemble_vector",
    "assemble_vector_reference",
    "block_dofs",
    "MatrixPlan",
    "matrix_plan",
    "sparsity",
]

Array = npt.NDArray[np.float64]


def assemble_vector(op: PointOperators, f: Array) -> Array:
    """Residual vector (N * c,) from integrands ``f (nq, c, 1 + d)`` (see module docstring)."""
    if f.shape[0] != len(op.w) or f.shape[2] != op.values.shape[2]:
        raise ValueError(
            f"integrand shape {f.shape} does not match the operators: expected "
            f"({len(op.w)}, c, {op.values.shape[2]})"
        )
    out = np.zeros((op.n, f.shape[1]))
    _scatter_vector(f.shape[1], f.shape[2])(
        op.index, np.ascontiguousarray(op.values), np.ascontiguousarray(f), op.w, out
    )
    return out.ravel()


def assemble_vector_reference(op: PointOperators, f: Array) -> Array:
    """Pure numpy version of :func:`assemble_vector` (einsum + bincount), for tests."""
    c = f.shape[1]
    contrib = np.einsum("qmk,qik,q->qmi", op.values, f, op.w)  # (nq, m, c)
    mask = op.index >= 0
    idx = op.index[mask]
    out = np.zeros((op.n, c))
    vals = contrib[mask]
    for i in range(c):  # c <= 3 components: a small fixed axis
        out[:, i] = np.bincount(idx, weights=vals[:, i], minlength=op.n)
    return out.ravel()


@functools.cache
def _scatter_vector(c: int, nk: int):
    """The compiled vector scatter for ``c`` components and ``nk`` slots (see _scatter_csr)."""

    @numba.njit(cache=True)
    def scatter(index, values, f, w, out):  # noqa: ANN001, ANN202
        # out (N, c) is added into in place
        nq, m, _ = values.shape
        for q in range(nq):
            for a in range(m):
                row = index[q, a]
                if row < 0:
                    continue
                for i in range(c):
                    s = 0.0
                    for k in range(nk):
                        s += values[q, a, k] * f[q, i, k]
                    out[row, i] += s * w[q]

    return scatter


def sparsity(test: PointOperators, trial: PointOperators) -> sp.csr_array:
    """Node-to-node sparsity pattern (N_test, N_trial) of the pairs sharing a point, sorted."""
    nq = len(test.w)

    def incidence(op: PointOperators) -> sp.csr_array:
        mask = op.index >= 0
        rows = np.broadcast_to(np.arange(nq)[:, None], op.index.shape)[mask]
        return sp.csr_array(
            (np.ones(rows.size, dtype=np.int64), (rows, op.index[mask])), shape=(nq, op.n)
        )

    pattern = (incidence(test).T @ incidence(trial)).tocsr()
    pattern.sum_duplicates()
    pattern.sort_indices()
    return pattern


@dataclass(frozen=True, eq=False)
class MatrixPlan:
    """Where each point's contribution to a (test, trial) tangent lands in the CSR data.

    Built once per pair of operators by :func:`matrix_plan` (total Lagrangian: once per run),
    so that every assembly is one compiled pass over the points that adds into a flat CSR
    ``data`` array: no search of the pattern and no format conversion per assembly.

    The scalar matrix is CSR in blocked numbering, row ``I * c_t + i``, column ``J * c_s + j``;
    its row ``I * c_t + i`` holds the columns of node row I of :attr:`nodes`, each expanded to
    its c_s components, so the position of entry (I i, J j) is
    ``c_t c_s start_I + i c_s len_I + (p - start_I) c_s + j``, with p the position of the node
    pair (I, J) in ``nodes.indices``, start_I = ``nodes.indptr[I]`` and len_I the row length.

    Attributes:
        nodes: Node-to-node pattern (N_test, N_trial), sorted CSR (:func:`sparsity`).
        slot: (nq, m_test, m_trial) int32 (int64 for patterns of 2^31 pairs or more): p of the
            pair (test.index[q, a], trial.index[q, b]);
            -1 where either slot is padding.
        n_test, n_trial: Scalar basis functions of the two spaces.
    """

    nodes: sp.csr_array
    slot: npt.NDArray[np.integer]
    n_test: int
    n_trial: int
    _structure: dict = field(default_factory=dict, repr=False)

    def structure(self, ct: int, cs: int) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]:
        """(indptr, indices) of the scalar CSR matrix with ``ct`` x ``cs`` components (cached)."""
        key = (ct, cs)
        if key not in self._structure:
            indptr_b = self.nodes.indptr.astype(np.int64)
            # node column J -> scalar columns J cs + j, grouped by node row as in ``nodes``
            expanded = (self.nodes.indices.astype(np.int64)[:, None] * cs + np.arange(cs)).ravel()
            # scalar row I ct + i repeats node row I's expanded columns (length cs len_I)
            row_len = np.repeat(cs * np.diff(indptr_b), ct)
            src = np.repeat(cs * indptr_b[:-1], ct)
            indptr = np.concatenate([[0], np.cumsum(row_len)])
            local = np.arange(indptr[-1]) - np.repeat(indptr[:-1], row_len)
            indices = expanded[np.repeat(src, row_len) + local]
            idx_type = np.int32 if indptr[-1] < np.iinfo(np.int32).max else np.int64
            self._structure[key] = (indptr.astype(idx_type), indices.astype(idx_type))
        return self._structure[key]


def matrix_plan(
    test: PointOperators, trial: PointOperators, pattern: sp.csr_array | None = None
) -> MatrixPlan:
    """The :class:`MatrixPlan` of a (test, trial) pair (``pattern``: a precomputed sparsity)."""
    if len(test.w) != len(trial.w):
        raise ValueError(
            "Quadrature mismatch: test and trial operators must be built on the same points"
        )
    nodes = sparsity(test, trial) if pattern is None else sp.csr_array(pattern)
    nodes.sort_indices()
    # int32 halves the plan's largest array (nq m_t m_s entries: 11 MB -> 6 MB on the dam's RPIM)
    slot_type = np.int32 if nodes.nnz < np.iinfo(np.int32).max else np.int64
    slot = np.full((len(test.w), test.index.shape[1], trial.index.shape[1]), -1, dtype=slot_type)
    _find_slots(
        nodes.indptr.astype(np.int64), nodes.indices.astype(np.int64), test.index, trial.index,
        slot,
    )
    if slot.size and slot.min() < -1:
        raise ValueError("matrix_plan: the given pattern lacks pairs that share a point")
    return MatrixPlan(nodes, slot, test.n, trial.n)


@numba.njit(cache=True)
def _find_slots(indptr, indices, index_t, index_s, slot):  # noqa: D103
    # slot (nq, mt, ms) is written in place: the position of (row, col) in the sorted rows;
    # -1 if padding (or, for a pattern that lacks the pair, -2: caught by the caller)
    nq, mt = index_t.shape
    ms = index_s.shape[1]
    for q in range(nq):
        for ia in range(mt):
            row = index_t[q, ia]
            if row < 0:
                continue
            start = indptr[row]
            stop = indptr[row + 1]
            for ib in range(ms):
                col = index_s[q, ib]
                if col < 0:
                    continue
                lo = start
                hi = stop - 1
                while lo < hi:  # binary search of col in the sorted row (once per plan)
                    mid = (lo + hi) // 2
                    if indices[mid] < col:
                        lo = mid + 1
                    else:
                        hi = mid
                slot[q, ia, ib] = lo if (lo < stop and indices[lo] == col) else -2


@functools.cache
def _scatter_csr(ct: int, cs: int, nk: int):
    """The compiled matrix scatter for ``ct`` x ``cs`` components and ``nk`` = 1 + d slots.

    One kernel per shape: the component and slot counts are compile-time constants of the
    closure, so LLVM unrolls the small loops (measured 3x faster than the same loops with
    run-time bounds on the assembly bench; numba caches each on disk).
    """

    @numba.njit(cache=True)
    def scatter(indptr_b, slot, index_t, values_t, values_s, a, w, data):  # noqa: ANN001, ANN202
        # data (nnz_nodes * ct * cs,): scalar CSR values in MatrixPlan's layout, added into
        nq, mt, _ = values_t.shape
        ms = values_s.shape[1]
        tmp = np.zeros((ct, cs, nk))
        for q in range(nq):
            for ia in range(mt):
                row = index_t[q, ia]
                if row < 0:
                    continue
                # tmp[i, j, l] = w * sum_k G_a^k a[q, i, k, j, l]
                for i in range(ct):
                    for j in range(cs):
                        for ll in range(nk):
                            s = 0.0
                            for k in range(nk):
                                s += values_t[q, ia, k] * a[q, i, k, j, ll]
                            tmp[i, j, ll] = s * w[q]
                start = indptr_b[row]
                stride = cs * (indptr_b[row + 1] - start)  # one scalar row of this node row
                base = ct * cs * start
                for ib in range(ms):
                    p = slot[q, ia, ib]
                    if p < 0:
                        continue
                    off = base + (p - start) * cs
                    for i in range(ct):
                        o = off + i * stride
                        for j in range(cs):
                            s = 0.0
                            for ll in range(nk):
                                s += tmp[i, j, ll] * values_s[q, ib, ll]
                            data[o + j] += s

    return scatter


#: largest ct cs nk whose scatter is generated with scalar locals (:func:`_scatter_unrolled`)
UNROLL_LIMIT = 48


def _scatter_source(ct: int, cs: int, nk: int) -> str:
    """Source of the matrix scatter of :func:`_scatter_csr` with its work array as scalars.

    ``tmp[i, j, l]`` becomes the local ``t_i_j_l`` and the trial slot values the locals
    ``h_l``, so they live in registers: numba's work array is heap memory that LLVM cannot
    promote, and its reloads in the trial loop were the kernel's cost (measured 2x on the
    dam's RPIM tangent, 2979 points x 22 x 22 neighbours). Every sum is the generic kernel's,
    term by term in the same order (its leading ``0.0 +`` dropped: it only changes the sign
    of a zero sum, which an add into the data, never -0, does not see), so the matrices are
    identical bit for bit (tests/test_assembly.py).
    """
    name = f"_scatter_{ct}_{cs}_{nk}"
    ks, ls = range(nk), range(nk)
    lines = [
        f"def {name}(indptr_b, slot, index_t, values_t, values_s, a, w, data):",
        "    nq, mt, _ = values_t.shape",
        "    ms = values_s.shape[1]",
        "    for q in range(nq):",
        "        wq = w[q]",
        "        for ia in range(mt):",
        "            row = index_t[q, ia]",
        "            if row < 0:",
        "                continue",
    ]
    lines += [f"            g{k} = values_t[q, ia, {k}]" for k in ks]
    for i in range(ct):
        for j in range(cs):
            for ll in ls:
                terms = " + ".join(f"g{k} * a[q, {i}, {k}, {j}, {ll}]" for k in ks)
                lines.append(f"            t_{i}_{j}_{ll} = ({terms}) * wq")
    lines += [
        "            start = indptr_b[row]",
        f"            stride = {cs} * (indptr_b[row + 1] - start)",
        f"            base = {ct * cs} * start",
        "            for ib in range(ms):",
        "                p = slot[q, ia, ib]",
        "                if p < 0:",
        "                    continue",
        f"                off = base + (p - start) * {cs}",
    ]
    lines += [f"                h{ll} = values_s[q, ib, {ll}]" for ll in ls]
    for i in range(ct):
        for j in range(cs):
            terms = " + ".join(f"t_{i}_{j}_{ll} * h{ll}" for ll in ls)
            lines.append(f"                data[off + {i} * stride + {j}] += {terms}")
    return "\n".join(lines) + "\n"


@functools.cache
def _scatter_unrolled(ct: int, cs: int, nk: int):
    """The compiled :func:`_scatter_source` kernel (cached on disk by numba like the others).

    The source is compiled under this module's file name and module, so numba's cache finds,
    stamps (this file's modification time) and reloads it as any function of the module;
    the kernel's name carries its shape, and numba keys the cache by its bytecode too.
    """
    namespace = {"__name__": __name__}
    exec(compile(_scatter_source(ct, cs, nk), __file__, "exec"), namespace)  # noqa: S102
    return numba.njit(cache=True)(namespace[f"_scatter_{ct}_{cs}_{nk}"])


def _matrix_scatter(ct: int, cs: int, nk: int):
    """The scatter kernel of a shape: scalar locals up to UNROLL_LIMIT, else the loops."""
    if ct * cs * nk <= UNROLL_LIMIT:
        return _scatter_unrolled(ct, cs, nk)
    return _scatter_csr(ct, cs, nk)


def _check_tangent(test: PointOperators, trial: PointOperators, a: Array) -> None:
    nk = test.values.shape[2]
    if len(test.w) != len(trial.w) or not np.shares_memory(test.w, trial.w):
        if len(test.w) != len(trial.w) or not np.array_equal(test.w, trial.w):
            raise ValueError(
                "Quadrature mismatch: test and trial operators must be built on the same points"
            )
    if a.ndim != 5 or a.shape[0] != len(test.w) or a.shape[2] != nk or a.shape[4] != nk:
        raise ValueError(f"tangent shape {a.shape}: expected (nq, c_test, {nk}, c_trial, {nk})")


def assemble_matrix(
    test: PointOperators,
    trial: PointOperators,
    a: Array,
    pattern: MatrixPlan | sp.csr_array | None = None,
) -> sp.csr_array:
    """Tangent matrix (N_t * c_t, N_s * c_s) from pointwise tangents ``a`` (module docstring).

    Args:
        test: Operators of the test space.
        trial: Operators of the trial space (same quadrature points).
        a: Pointwise tangent, shape (nq, c_test, 1 + d, c_trial, 1 + d).
        pattern: A :class:`MatrixPlan` of (test, trial) from :func:`matrix_plan` (build it once
            and reuse it across assemblies), or a node :func:`sparsity` (a plan is then built
            for this call), or None.

    Returns:
        scipy CSR matrix in blocked numbering, sorted indices; every matrix of one plan and
        component counts has the same structure (explicit zeros kept).
    """
    _check_tangent(test, trial, a)
    plan = pattern if isinstance(pattern, MatrixPlan) else matrix_plan(test, trial, pattern)
    if plan.slot.shape != (len(test.w), test.index.shape[1], trial.index.shape[1]):
        raise ValueError("assemble_matrix: the plan was built for other operators")
    ct, cs = a.shape[1], a.shape[3]
    indptr, indices = plan.structure(ct, cs)
    data = np.zeros(indices.size)
    _matrix_scatter(ct, cs, a.shape[2])(
        plan.nodes.indptr.astype(np.int64, copy=False),
        plan.slot,
        test.index,
        np.ascontiguousarray(test.values),
        np.ascontiguousarray(trial.values),
        np.ascontiguousarray(a, dtype=np.float64),
        test.w,
        data,
    )
    # the structure is copied: a caller may change a matrix's pattern in place
    # (eliminate_zeros, ...), which must not reach the plan's cached arrays
    K = sp.csr_array((data, indices.copy(), indptr.copy()), shape=(test.n * ct, trial.n * cs))
    K.has_sorted_indices = True
    return K


def assemble_matrix_reference(
    test: PointOperators, trial: PointOperators, a: Array
) -> sp.csr_array:
    """Pure scipy version of :func:`assemble_matrix` (sparse products; slow, for tests)."""
    _check_tangent(test, trial, a)
    ct, cs = a.shape[1], a.shape[3]
    Gt = [test.phi, *test.dphi]
    Gs = [trial.phi, *trial.dphi]
    blocks = [[None] * cs for _ in range(ct)]
    for i in range(ct):
        for j in range(cs):
            K = sp.csr_array((test.n, trial.n))
            for k, gk in enumerate(Gt):
                for ll, gl in enumerate(Gs):
                    coef = test.w * a[:, i, k, j, ll]
                    if np.any(coef):
                        K = K + gk.T @ (coef[:, None] * gl)
            blocks[i][j] = K
    # interleave component blocks into blocked numbering dof = I * c + i
    K = sp.block_array(blocks, format="csr")
    perm_t = np.arange(test.n * ct).reshape(ct, test.n).T.ravel()
    perm_s = np.arange(trial.n * cs).reshape(cs, trial.n).T.ravel()
    return sp.csr_array(K[perm_t][:, perm_s])


def block_dofs(nodes: npt.NDArray[np.int64], c: int, components: list[int] | None = None):
    """Blocked DOF numbers ``I * c + i`` of scalar basis functions ``nodes`` and components."""
    comps = range(c) if components is None else components
    nodes = np.asarray(nodes, dtype=np.int64)
    return np.sort(np.concatenate([nodes * c + i for i in comps])) if len(nodes) else nodes


def apply_dirichlet(
    K: sp.csr_array, b: Array, dofs: npt.NDArray[np.int64], values: Array
) -> tuple[sp.csr_array, Array]:
    """Impose u[dofs] = values by symmetric elimination (lifting), dolfinx style.

    Rows and columns of ``dofs`` are zeroed with a unit diagonal, ``b`` is lifted by the
    eliminated columns and set to ``values`` on ``dofs``. Valid for interpolating spaces (FE,
    RKI, PIM, ...); meshfree spaces need a technique of their own (see the README).
    """
    dofs = np.asarray(dofs, dtype=np.int64)
    g = np.zeros(K.shape[1])
    g[dofs] = values
    b = b - K @ g
    keep = np.ones(K.shape[0])
    keep[dofs] = 0.0
    D = sp.diags_array(keep)
    K = sp.csr_array(D @ K @ D + sp.diags_array(1.0 - keep))
    b[dofs] = values
    return K, b
