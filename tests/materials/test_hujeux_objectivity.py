"""Rigid rotation with the Jaumann (Hughes-Winget) stress rotation and d_eps = 0.

The mechanism planes are fixed global axes (docs/hujeux.md §0). Consequence, shown by the
second test: a point that is *at yield* does not keep its invariants under a pure rotation,
because rotating the stress changes each plane's q_k/p_k and can load a mechanism (plastic
flow without strain). A point inside all its surfaces keeps its invariants and its state
to round-off.
"""

import numpy as np

from dolfinx_meshfree.materials.driver import SimpleShearCyclic, simple_shear_cyclic
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, load_hujeux_params


def _hughes_winget(axis, dtheta):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    W = dtheta * np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    EYE = np.eye(3)
    return np.linalg.solve(EYE - 0.5 * W, EYE + 0.5 * W)


def _invariants(s):
    p = np.trace(s) / 3
    d = s - p * np.eye(3)
    return np.array([p, 0.5 * np.sum(d * d), np.linalg.det(d)])


def _rotate(law, sig, state, axis, nsteps, total):
    R = _hughes_winget(axis, total / nsteps)
    for _ in range(nsteps):
        sig = np.einsum("ij,qjk,lk->qil", R, sig, R)  # Jaumann / Hughes-Winget rotation
        sig, _, state = law.update(sig, state, np.zeros_like(sig))
    return sig, state


def test_elastic_point_keeps_invariants():
    law = load_hujeux_params(hujeux_data_path("hostun"))
    dev = np.diag([150.0, -50.0, -100.0])  # Mohr radius 125 Pa < r_el sin(phi) |p_k| F_k
    dev[0, 1] = dev[1, 0] = 40.0
    sig0 = (-100e3 * np.eye(3) + dev)[None]
    state0 = law.initial_state(sig0)
    sig, state = _rotate(law, sig0, state0, [1.0, 2.0, 0.5], 200, 2.0 * np.pi / 3.0)
    inv0, inv1 = _invariants(sig0[0]), _invariants(sig[0])
    assert abs(inv1[0] - inv0[0]) <= 1e-10 * abs(inv0[0])  # p
    assert abs(inv1[1] - inv0[1]) <= 1e-10 * inv0[1]  # J2
    assert abs(inv1[2] - inv0[2]) <= 1e-10 * inv0[1] ** 1.5  # J3
    lam0, lam1 = np.linalg.eigvalsh(sig0[0]), np.linalg.eigvalsh(sig[0])
    assert np.abs(lam1 - lam0).max() <= 1e-10 * abs(inv0[0])
    assert np.allclose(state["hujeux"][:, :9], state0["hujeux"][:, :9], rtol=0, atol=1e-15)
    assert not np.allclose(sig, sig0)  # the stress did rotate


def test_point_at_yield_is_frame_dependent():
    law = load_hujeux_params(hujeux_data_path("hostun"))
    h = simple_shear_cyclic(
        law, SimpleShearCyclic(amplitude=1e-3, t_end=10.0, t_peak=10.0, steps=100)
    )
    s = h["sig"][-1]
    sig0 = np.array([[[s[0], s[3], s[4]], [s[3], s[1], s[5]], [s[4], s[5], s[2]]]])
    state0 = h["states"][-1]
    sig, state = _rotate(law, sig0, state0, [1.0, 0.0, 0.0], 50, np.pi / 6)
    inv0, inv1 = _invariants(sig0[0]), _invariants(sig[0])
    assert abs(inv1[1] - inv0[1]) > 1e-4 * inv0[1]  # plastic flow under pure rotation
    assert np.any(state["hujeux"][:, :3] > state0["hujeux"][:, :3] + 1e-6)  # a plane hardened
