"""solvers/residual.add_scaled: the same matrix as scipy's A + c B, bit for bit."""

import numpy as np
import scipy.sparse as sp

from dolfinx_meshfree.solvers.residual import _PLACEMENTS, add_scaled


def _same(X, Y):
    return (X.shape == Y.shape and np.array_equal(X.indptr, Y.indptr)
            and np.array_equal(X.indices, Y.indices) and np.array_equal(X.data, Y.data))


def _random(rng, n, density, zeros=0.0):
    M = sp.random_array((n, n), density=density, rng=rng, format="csr")
    M.sum_duplicates()
    if zeros:  # explicit zeros kept in the structure (as an assembled plan matrix has)
        M.data[rng.random(M.nnz) < zeros] = 0.0
    return sp.csr_array(M)


def test_add_scaled_equals_scipy_with_explicit_zeros_and_cancellations():
    rng = np.random.default_rng(3)
    A = _random(rng, 40, 0.3, zeros=0.2)
    # B inside A's structure: some entries cancel A's exactly, some are zero
    B = sp.csr_array((rng.standard_normal(A.nnz), A.indices.copy(), A.indptr.copy()),
                     shape=A.shape)
    c = 0.37
    cancel = rng.random(A.nnz) < 0.1
    B.data[cancel] = -A.data[cancel] / c
    B.data[rng.random(A.nnz) < 0.1] = 0.0
    ref = A + c * B
    out = add_scaled(A, c, B)
    assert _same(out, ref) and out.nnz < A.nnz  # zero sums dropped, as scipy's
    assert _PLACEMENTS[id(B)][0]() is B  # placed once, reused
    out2 = add_scaled(sp.csr_array((2.0 * A.data, A.indices, A.indptr), shape=A.shape), c, B)
    assert _same(out2, sp.csr_array((2.0 * A.data, A.indices, A.indptr), shape=A.shape) + c * B)
    # a subset pattern of B (pruned as a scipy sum prunes) lies in A's structure too
    Bs = sp.csr_array(B.copy())
    Bs.eliminate_zeros()
    assert _same(add_scaled(A, c, Bs), A + c * Bs)


def test_add_scaled_falls_back_outside_the_structure():
    rng = np.random.default_rng(4)
    A, B = _random(rng, 30, 0.2), _random(rng, 30, 0.2)  # independent patterns
    assert _same(add_scaled(A, -1.5, B), A + -1.5 * B)
    # the cached placement of B is not used for another structure of A
    A2 = _random(rng, 30, 0.5)
    assert _same(add_scaled(A2, 2.0, B), A2 + 2.0 * B)
