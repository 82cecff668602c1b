"""The numba kernel and its pure-Python reference (same source, no JIT) agree."""

from dataclasses import replace

import numpy as np
import pytest

from dolfinx_meshfree.materials.driver import SimpleShearCyclic, simple_shear_cyclic
from dolfinx_meshfree.materials.hujeux import (
    hujeux_data_path,
    load_hujeux_params,
    reference_kernel,
)


def _states():
    """Points in monotonic, cyclic and double-memory states from a cyclic shear history."""
    law = load_hujeux_params(hujeux_data_path("hostun"))
    h = simple_shear_cyclic(law, SimpleShearCyclic(amplitude=1e-3, steps=200))
    idx = [0, 20, 40, 60, 90, 110, 140, 170, 199]
    sig = np.stack([np.array([[s[0], s[3], s[4]], [s[3], s[1], s[5]], [s[4], s[5], s[2]]])
                    for s in h["sig"][idx]])  # fmt: skip
    st = np.concatenate([h["states"][i]["hujeux"] for i in idx])
    return law, sig, st


def test_numba_matches_reference():
    law, sig, st = _states()
    assert st[:, 9:12].max() == 1.0  # some points are in cyclic mode
    rng = np.random.default_rng(7)
    nq = len(sig)
    B = rng.normal(size=(nq, 3, 3)) * 2e-4
    d_eps = 0.5 * (B + np.swapaxes(B, 1, 2))
    for tangent in ("continuum", "elastic"):
        fast = replace(law, tangent=tangent)
        slow = replace(law, tangent=tangent, backend="reference")
        s1, D1, n1 = fast.update(sig, {"hujeux": st}, d_eps)
        s2, D2, n2 = slow.update(sig, {"hujeux": st}, d_eps)
        assert np.abs(s1 - s2).max() <= 1e-9 * np.abs(s2).max()
        assert np.abs(D1 - D2).max() <= 1e-9 * np.abs(D2).max()
        assert np.allclose(n1["hujeux"], n2["hujeux"], rtol=1e-9, atol=1e-14)
    assert np.any(s1 != sig)  # the increments did something


def test_update_is_pure():
    law, sig, st = _states()
    sig0, st0 = sig.copy(), st.copy()
    d_eps = np.zeros_like(sig)
    d_eps[:, 0, 1] = d_eps[:, 1, 0] = 1e-4
    state = {"hujeux": st}
    law.update(sig, state, d_eps)
    assert np.array_equal(sig, sig0) and np.array_equal(state["hujeux"], st0)


def _mixed_batch():
    """Cyclic-history points plus points pre-loaded by random plastic increments."""
    law, sig, st = _states()
    rng = np.random.default_rng(3)
    s2 = np.tile(np.diag([-60e3, -60e3, -100e3]), (12, 1, 1))
    st2 = law.initial_state(s2)
    for _ in range(3):
        B = rng.normal(size=(12, 3, 3)) * 3e-5
        B[:, 2, 2] -= 3e-5
        s2, _, st2 = law.update(s2, st2, 0.5 * (B + np.swapaxes(B, 1, 2)))
    sig = np.concatenate([sig, s2])
    st = np.concatenate([st, st2["hujeux"]])
    B = rng.normal(size=(len(sig), 3, 3)) * 5e-5
    return law, sig, st, 0.5 * (B + np.swapaxes(B, 1, 2))


@pytest.mark.parametrize("tangent", ["continuum", "elastic"])
def test_batch_equals_point_by_point(tangent):
    """The kernel's per-call memo (K, G, p_c, current mechanisms) never leaks between points."""
    law, sig, st, d_eps = _mixed_batch()
    law = replace(law, tangent=tangent)
    s_all, D_all, n_all = law.update(sig, {"hujeux": st}, d_eps)
    assert np.any(n_all["hujeux"][:, 49] > 1)  # sub-stepped points in the batch
    for q in range(len(sig)):
        s1, D1, n1 = law.update(sig[q : q + 1], {"hujeux": st[q : q + 1]}, d_eps[q : q + 1])
        assert np.array_equal(s1[0], s_all[q]) and np.array_equal(D1[0], D_all[q])
        assert np.array_equal(n1["hujeux"][0], n_all["hujeux"][q])


@pytest.mark.parametrize("backend", ["numba", "reference"])
def test_skew_part_of_the_increment_is_ignored(backend):
    """The kernel symmetrises d_eps itself (the wrapper no longer does)."""
    law, sig, st, d_eps = _mixed_batch()
    law = replace(law, backend=backend)
    W = np.random.default_rng(5).normal(size=d_eps.shape) * 1e-4
    skewed = d_eps + 0.5 * (W - np.swapaxes(W, 1, 2))
    a = law.update(sig, {"hujeux": st}, d_eps)
    b = law.update(sig, {"hujeux": st}, skewed)
    assert np.allclose(a[0], b[0], rtol=1e-12, atol=1e-9) and np.allclose(a[1], b[1], rtol=1e-12)


def test_small_solver_matches_numpy():
    """The LU factor/solve pair (reused for the tangent's columns) solves 1..4 unknowns."""
    K = reference_kernel()
    rng = np.random.default_rng(11)
    for m in range(1, 5):
        for _ in range(20):
            M = rng.normal(size=(m, m)) + 0.1 * np.eye(m)
            b = rng.normal(size=m)
            A = np.zeros((4, 4))
            A[:m, :m] = M
            y = np.zeros(4)
            y[:m] = b
            x = np.zeros(4)
            assert K.solve_small(A, y, m, x, np.zeros(4, dtype=np.int64))
            assert np.allclose(x[:m], np.linalg.solve(M, b), rtol=1e-8, atol=1e-10)
    A = np.zeros((4, 4))
    assert not K.solve_small(A, np.ones(4), 2, np.zeros(4), np.zeros(4, dtype=np.int64))


def test_numba_matches_reference_undrained():
    """States of the T6 undrained cyclic path (cyclic isotropic branch, neutral isotropic
    flag), advanced by isochoric increments (the neutral-step branch): both twins agree."""
    from dolfinx_meshfree.materials.driver import (
        TriaxialUndrainedCyclic,
        triaxial_undrained_cyclic,
    )

    law = load_hujeux_params(hujeux_data_path("hostun"))
    h = triaxial_undrained_cyclic(law, TriaxialUndrainedCyclic(t_end=25.0, steps=500))
    idx = np.arange(5, 500, 15)
    st = np.concatenate([h["states"][i]["hujeux"] for i in idx])
    assert np.any(st[:, 12] == 1.0) and np.any(st[:, 30] == 0.5)  # cyclic iso, neutral
    sig = np.zeros((len(idx), 3, 3))
    for c, (i, j) in enumerate(((0, 0), (1, 1), (2, 2))):
        sig[:, i, j] = h["sig"][idx, c]
    d_eps = np.zeros_like(sig)
    d_eps[:, 2, 2] = np.where(np.arange(len(idx)) % 2, 2e-5, -2e-5)
    d_eps[:, 0, 0] = d_eps[:, 1, 1] = -0.5 * d_eps[:, 2, 2]  # tr d_eps = 0
    s1, D1, n1 = law.update(sig, {"hujeux": st}, d_eps)
    s2, D2, n2 = replace(law, backend="reference").update(sig, {"hujeux": st}, d_eps)
    assert np.array_equal(s1, s2) and np.array_equal(D1, D2)
    assert np.array_equal(n1["hujeux"], n2["hujeux"])
