"""Finite-strain kinematics helpers: embedding, polar decomposition, incremental measures."""

import numpy as np
import pytest

from dolfinx_meshfree.physics import kinematics as kin


def _rotation_z(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_embed_plane_strain_gradient():
    g = np.arange(8.0).reshape(2, 2, 2)
    F = kin.deformation_gradient(g)
    assert F.shape == (2, 3, 3) and np.allclose(F[:, 2, 2], 1) and np.allclose(F[:, :2, 2], 0)
    assert np.allclose(F[:, :2, :2], g + np.eye(2))


def test_embed_rejects_bad_shape():
    with pytest.raises(ValueError, match="grad_u must have shape"):
        kin.embed_gradient(np.zeros((3, 2, 3)))


def test_polar_decomposition_and_its_derivative():
    rng = np.random.default_rng(0)
    F = np.eye(3) + 0.4 * rng.standard_normal((6, 3, 3))
    F[np.linalg.det(F) < 0] *= -1.0  # keep det F > 0 (odd dimension: sign flips det)
    R, U, V, s = kin.polar_decomposition(F)
    assert np.allclose(R @ U, F)
    assert np.allclose(R.transpose(0, 2, 1) @ R, np.eye(3))
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.allclose(U, U.transpose(0, 2, 1)) and (s > 0).all()
    dR = kin.polar_rotation_derivative(R, V, s)
    eps = 1e-6
    for k in range(3):
        for m in range(3):
            Fp, Fm = F.copy(), F.copy()
            Fp[:, k, m] += eps
            Fm[:, k, m] -= eps
            fd = (kin.polar_decomposition(Fp)[0] - kin.polar_decomposition(Fm)[0]) / (2 * eps)
            assert np.abs(fd - dR[..., k, m]).max() < 1e-7


@pytest.mark.parametrize("theta", [0.1, 2 * np.pi / 50, 1.0])
def test_incremental_measures_vanish_for_rigid_rotation(theta):
    F_n = np.eye(3) + np.array([[[0.2, 0.1, 0.0], [0.05, -0.1, 0.0], [0.0, 0.0, 0.0]]])
    F = _rotation_z(theta) @ F_n
    _, d_eps, d_omega = kin.start_of_step_increment(F_n, F)
    assert np.abs(d_eps).max() < 1e-14
    assert np.isclose(d_omega[0, 1, 0], np.sin(theta))
    _, d_eps_hw, _, Q = kin.hughes_winget_increment(F_n, F)
    assert np.abs(d_eps_hw).max() < 1e-14
    assert np.allclose(Q[0], _rotation_z(theta), atol=1e-14)


def test_strain_measures():
    F = np.array([np.diag([2.0, 0.5, 1.0])])
    assert np.allclose(kin.jacobian(F), 1.0)
    assert np.allclose(kin.green_lagrange(F)[0], np.diag([1.5, -0.375, 0.0]))
    F_n = np.array([np.diag([1.5, 0.8, 1.0])])
    assert np.allclose(
        kin.incremental_green_lagrange(F_n, F)[0],
        0.5 * (np.diag([(2 / 1.5) ** 2, (0.5 / 0.8) ** 2, 1.0]) - np.eye(3)),
    )
    assert np.allclose(kin.relative_deformation_gradient(F_n, F) @ F_n, F)
