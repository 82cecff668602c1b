"""The numba kernel and its pure-Python reference (same source, no JIT) agree."""

from dataclasses import replace

import numpy as np

from dolfinx_meshfree.materials.driver import SimpleShearCyclic, simple_shear_cyclic
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, load_hujeux_params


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
