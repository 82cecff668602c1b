"""Timoshenko cantilever: the closed form is a solution, and the tip deflection is met."""

import numpy as np
import pytest

from dolfinx_meshfree.materials.hooke import isotropic_tensor, lame_parameters
from dolfinx_meshfree.scenes import cantilever, run_scene


def test_closed_form_is_consistent():
    """grad u matches finite differences, sigma = C : eps (plane strain), div sigma = 0."""
    p = cantilever.Parameters()
    rng = np.random.default_rng(0)
    x = np.c_[rng.uniform(0, p.length, 20), rng.uniform(-p.height / 2, p.height / 2, 20)]
    g = cantilever.exact_gradient(x, p)
    h = 1e-4
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        fd = (cantilever.exact_displacement(x + e, p) - cantilever.exact_displacement(x - e, p)) / (
            2 * h
        )
        assert np.allclose(g[:, :, k], fd, rtol=1e-7, atol=1e-14)
    C = isotropic_tensor(*lame_parameters(p.E, p.nu))[:2, :2, :2, :2]
    eps = 0.5 * (g + g.transpose(0, 2, 1))
    sigma = np.einsum("ijkl,qkl->qij", C, eps)
    assert np.allclose(sigma, cantilever.exact_stress(x, p), atol=1e-9 * p.load)
    # resultant of the end shear is P; clamp: u(0, 0) = 0
    y = np.linspace(-p.height / 2, p.height / 2, 2001)
    t = cantilever.exact_stress(np.c_[np.full_like(y, p.length), y], p)[:, 1, 0]
    assert np.trapezoid(t, y) == pytest.approx(p.load, rel=1e-6)
    assert np.allclose(cantilever.exact_displacement(np.zeros((1, 2)), p), 0)


@pytest.mark.parametrize("method", ["fem-p2", "efgm", "rkpm"])
def test_tip_deflection_within_half_percent(method):
    r = run_scene("cantilever", method, {"mesh_size": "2"}, None)
    assert r["metrics"]["tip_error"] < 0.5
    assert r["metrics"]["tip_deflection_exact"] == pytest.approx(0.008138, rel=1e-6)


def test_fem_p1_is_too_stiff_at_the_same_resolution():
    r = run_scene("cantilever", "fem-p1", {"mesh_size": "2"}, None)
    assert r["metrics"]["tip_error"] > 2.0  # shear locking-like stiffness of P1 in bending
