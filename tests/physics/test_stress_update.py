"""Consistent tangents of every stress rate against central finite differences."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.physics.stress_update import RATES, update_stress


def _state(d, nq=5, seed=0):
    rng = np.random.default_rng(seed)
    grad_u_n = 0.3 * rng.standard_normal((nq, d, d))
    grad_u = grad_u_n + 0.1 * rng.standard_normal((nq, d, d))
    s = 2e4 * rng.standard_normal((nq, 3, 3))
    s = s + s.transpose(0, 2, 1)
    if d == 2:
        s[:, 2, :2] = s[:, :2, 2] = 0.0
    return grad_u_n, grad_u, s


def _fd_tangent(grad_u_n, grad_u, s, law, rate, eps=1e-6):
    nq, d, _ = grad_u.shape
    A = np.zeros((nq, 3, 3, d, d))
    for k in range(d):
        for m in range(d):
            hp, hm = grad_u.copy(), grad_u.copy()
            hp[:, k, m] += eps
            hm[:, k, m] -= eps
            A[..., k, m] = (
                update_stress(grad_u_n, hp, s, {}, law, rate).P
                - update_stress(grad_u_n, hm, s, {}, law, rate).P
            ) / (2 * eps)
    return A


@pytest.mark.parametrize("nu", [0.0, 0.3])
@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("rate", RATES)
def test_consistent_tangent_matches_finite_differences(rate, d, nu):
    law = Hooke(250e3, nu)
    grad_u_n, grad_u, s = _state(d)
    up = update_stress(grad_u_n, grad_u, s, {}, law, rate)
    A_fd = _fd_tangent(grad_u_n, grad_u, s, law, rate)
    err = np.abs(up.A[..., :d, :d] - A_fd).max() / np.abs(A_fd).max()
    assert err < 1e-6, err


@pytest.mark.parametrize("rate", RATES)
def test_first_piola_is_consistent_with_cauchy(rate):
    grad_u_n, grad_u, s = _state(3, seed=1)
    up = update_stress(grad_u_n, grad_u, s, {}, Hooke(1e6, 0.2), rate)
    J = np.linalg.det(up.F)
    P = J[:, None, None] * up.sigma @ np.linalg.inv(up.F).transpose(0, 2, 1)
    assert np.allclose(up.P, P, rtol=1e-12, atol=1e-9 * np.abs(P).max())
    assert np.allclose(up.sigma, up.sigma.transpose(0, 2, 1), atol=1e-9 * np.abs(P).max())


@pytest.mark.parametrize("rate", [r for r in RATES if r != "small"])
def test_zero_increment_returns_start_stress(rate):
    grad_u_n, _, s = _state(2, seed=2)
    up = update_stress(grad_u_n, grad_u_n, s, {}, Hooke(250e3, 0.0), rate)
    assert np.allclose(up.sigma, s, rtol=0, atol=1e-10 * np.abs(s).max())


def test_small_strain_is_linear_hooke():
    law = Hooke(250e3, 0.25)
    grad_u_n, grad_u, s = _state(3, seed=3)
    up = update_stress(grad_u_n, grad_u, s, {}, law, "small")
    de = grad_u - grad_u_n
    de = 0.5 * (de + de.transpose(0, 2, 1))
    assert np.allclose(up.P, s + np.einsum("ijkl,qkl->qij", law.C, de))
    assert np.array_equal(up.P, up.sigma)


def test_plane_strain_keeps_sigma_zz_and_decouples():
    law = Hooke(250e3, 0.3)
    grad_u_n, grad_u, s = _state(2, seed=4)
    up = update_stress(grad_u_n, grad_u, s, {}, law, "jaumann")
    assert np.abs(up.sigma[:, 2, 2]).max() > 0  # nu != 0: sigma_zz from the in-plane strain
    assert np.allclose(up.sigma[:, 2, :2], 0) and np.allclose(up.F[:, 2, 2], 1)


def test_unknown_rate_is_rejected():
    grad_u_n, grad_u, s = _state(2)
    with pytest.raises(ValueError, match="Unknown stress rate 'truesdell'"):
        update_stress(grad_u_n, grad_u, s, {}, Hooke(1.0, 0.0), "truesdell")


@pytest.mark.parametrize("rate", RATES)
def test_consistent_tangent_in_plastic_steps_of_drucker_prager(rate):
    """The start-stress sensitivity T : C^-1 keeps the objective-rate tangents exact."""
    from dolfinx_meshfree.materials.drucker_prager import DruckerPrager

    law = DruckerPrager(E=1170e3, nu=0.3, phi=33.0, c=5e3, psi=10.0)
    rng = np.random.default_rng(0)
    nq, d = 6, 2
    grad_u_n = 0.02 * rng.standard_normal((nq, d, d))
    grad_u = grad_u_n + 0.05 * rng.standard_normal((nq, d, d))
    s = np.broadcast_to(-1e5 * np.eye(3), (nq, 3, 3)).copy()
    s[:, 0, 1] = s[:, 1, 0] = 3.5e4 * np.sign(rng.standard_normal(nq))
    state = law.initial_state(s)

    def P(h):
        return update_stress(grad_u_n, h, s, state, law, rate).P

    up = update_stress(grad_u_n, grad_u, s, state, law, rate)
    assert np.count_nonzero(up.state["gamma"] > 0) >= 2  # plastic points present
    A_fd = np.zeros((nq, 3, 3, d, d))
    eps = 1e-8
    for k in range(d):
        for m in range(d):
            hp, hm = grad_u.copy(), grad_u.copy()
            hp[:, k, m] += eps
            hm[:, k, m] -= eps
            A_fd[..., k, m] = (P(hp) - P(hm)) / (2 * eps)
    assert np.abs(up.A[..., :d, :d] - A_fd).max() < 1e-6 * np.abs(A_fd).max()


def _rot(axis, angle):
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


_vec = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(max_examples=25, deadline=None)
@given(axis=_vec, angle=st.floats(-3.0, 3.0), seed=st.integers(0, 10_000))
def test_rigid_increment_rotates_the_stress(axis, angle, seed):
    """Incremental objectivity [HUG 80b]: F = Q F_n with Q a rotation gives Q sigma_n Q^T."""
    rng = np.random.default_rng(seed)
    F_n = np.eye(3) + 0.2 * rng.standard_normal((1, 3, 3))
    assume(np.linalg.det(F_n[0]) > 0.2)
    s = rng.standard_normal((1, 3, 3))
    s = s + s.transpose(0, 2, 1)
    Q = _rot(axis, angle)
    for rate in ("hughes-winget", "green-naghdi", "ul-plain", "tl-incremental"):
        up = update_stress(F_n - np.eye(3), Q @ F_n - np.eye(3), s, {}, Hooke(10.0, 0.3), rate)
        assert np.allclose(up.sigma, Q @ s @ Q.T, atol=1e-10), rate


@settings(max_examples=25, deadline=None)
@given(axis=_vec, a0=st.floats(-3.0, 3.0), a1=st.floats(-3.0, 3.0), seed=st.integers(0, 10_000))
def test_frame_indifference_of_ul_plain_and_tl(axis, a0, a1, seed):
    """Superposed rotations Q_n, Q on F_n, F: sigma* = Q sigma Q^T (exact for these two)."""
    rng = np.random.default_rng(seed)
    F_n = np.eye(3) + 0.2 * rng.standard_normal((1, 3, 3))
    F = F_n + 0.1 * rng.standard_normal((1, 3, 3))
    assume(min(np.linalg.det(F_n[0]), np.linalg.det(F[0])) > 0.2)
    s = rng.standard_normal((1, 3, 3))
    s = s + s.transpose(0, 2, 1)
    Q_n, Q = _rot(axis, a0), _rot(axis[::-1], a1)
    law = Hooke(10.0, 0.3)
    for rate in ("ul-plain", "tl-incremental"):
        ref = update_stress(F_n - np.eye(3), F - np.eye(3), s, {}, law, rate)
        rot = update_stress(
            Q_n @ F_n - np.eye(3), Q @ F - np.eye(3), Q_n @ s @ Q_n.T, {}, law, rate
        )
        assert np.allclose(rot.sigma, Q @ ref.sigma @ Q.T, atol=1e-9), rate
