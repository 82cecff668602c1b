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

The matrix scatter is an irregular loop, so it is compiled with numba
(:func:`_scatter_blocks`); :func:`assemble_matrix_reference` is the pure scipy version that
the tests compare it with.
"""

from __future__ import annotations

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
    _scatter_vector(op.index, np.ascontiguousarray(op.values), np.ascontiguousarray(f), op.w, out)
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


@numba.njit(cache=True)
def _scatter_vector(index, values, f, w, out):  # noqa: D103
    # out (N, c) is added into in place
    nq, m, nk = values.shape
    c = f.shape[1]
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


@numba.njit(cache=True)
def _scatter_blocks(indptr, indices, data, index_t, values_t, index_s, values_s, a, w):  # noqa: D103
    # data (nnzb, ct, cs): block CSR values, added into in place.
    nq, mt, nk = values_t.shape
    ms = values_s.shape[1]
    ct = a.shape[1]
    cs = a.shape[3]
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
            start = indptr[row]
            stop = indptr[row + 1]
            for ib in range(ms):
                col = index_s[q, ib]
                if col < 0:
                    continue
                lo = start
                hi = stop - 1
                while lo < hi:  # binary search of col in the sorted row
                    mid = (lo + hi) // 2
                    if indices[mid] < col:
                        lo = mid + 1
                    else:
                        hi = mid
                for i in range(ct):
                    for j in range(cs):
                        s = 0.0
                        for ll in range(nk):
                            s += tmp[i, j, ll] * values_s[q, ib, ll]
                        data[lo, i, j] += s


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
    pattern: sp.csr_array | None = None,
) -> sp.csr_array:
    """Tangent matrix (N_t * c_t, N_s * c_s) from pointwise tangents ``a`` (module docstring).

    Args:
        test: Operators of the test space.
        trial: Operators of the trial space (same quadrature points).
        a: Pointwise tangent, shape (nq, c_test, 1 + d, c_trial, 1 + d).
        pattern: Precomputed :func:`sparsity` (reuse it across Newton iterations).

    Returns:
        scipy CSR matrix in blocked numbering.
    """
    _check_tangent(test, trial, a)
    if pattern is None:
        pattern = sparsity(test, trial)
    ct, cs = a.shape[1], a.shape[3]
    data = np.zeros((pattern.nnz, ct, cs))
    _scatter_blocks(
        pattern.indptr.astype(np.int64),
        pattern.indices.astype(np.int64),
        data,
        test.index,
        np.ascontiguousarray(test.values),
        trial.index,
        np.ascontiguousarray(trial.values),
        np.ascontiguousarray(a, dtype=np.float64),
        test.w,
    )
    K = sp.bsr_array(
        (data, pattern.indices, pattern.indptr), shape=(test.n * ct, trial.n * cs)
    )
    return sp.csr_array(K.tocsr())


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
