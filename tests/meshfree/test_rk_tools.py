"""RK toolbox: multi-scale decomposition (1.116)-(1.121), dilation window (1.105)-(1.107),
derivative reproduction (1.80)-(1.84)."""

import numpy as np
import pytest
from meshfree_clouds import cloud, interior_points
from meshfree_clouds import settings as mf

from dolfinx_meshfree.meshfree import shape_functions
from dolfinx_meshfree.meshfree.kernels import spline2
from dolfinx_meshfree.meshfree.multiscale import multiscale_decomposition
from dolfinx_meshfree.meshfree.rk import dilation_window_1d


@pytest.mark.parametrize("d", [1, 2])
def test_multiscale_telescopes_and_keeps_polynomials_in_the_coarse_scale(d):
    nodes = cloud(d, 91, "regular", n={1: 41, 2: 15}[d])
    pts = interior_points(d, 91, n=20, margin=0.2)
    u = np.sin(6 * nodes[:, 0]) + (nodes[:, -1] ** 2 if d == 2 else 0)
    s = mf(method="rkpm", support=1.6)
    coarse, details = multiscale_decomposition(nodes, u, pts, s, levels=2)
    fine = shape_functions(nodes, pts, s, gradient=False).phi @ u
    assert details.shape == (2, 20)
    assert np.allclose(coarse + details.sum(0), fine, atol=1e-13)
    assert np.abs(details).max() > 1e-4  # the oscillation lives in the details
    lin = 1.0 + nodes @ np.arange(1, d + 1)
    c_lin, d_lin = multiscale_decomposition(nodes, lin, pts, s, levels=2)
    assert np.abs(d_lin).max() < 1e-10  # linear fields have no detail (reproduced at every scale)


def test_dilation_window_unit_area_and_derivative():
    x = np.linspace(-1.0, 2.0, 30001)
    h = 0.5 + 0.2 * x  # a linear dilation function h_I(x), (1.103)-(1.104)
    W, dW = dilation_window_1d(x, 0.4, h, np.full_like(x, 0.2), spline2)
    assert np.trapezoid(W, x) == pytest.approx(1.0, rel=1e-9)
    fd = np.gradient(W, x)
    inner = np.abs((x - 0.4) / h) < 0.95
    assert np.abs(fd - dW)[inner].max() < 1e-3 * np.abs(dW).max()


def test_derivative_reproduction_conditions():
    """(1.83) to first order, in the form sum_I D_j phi_I(x) p(x_I - x) = D_j p(0)."""
    from dolfinx_meshfree.meshfree.mls import basis

    nodes = cloud(2, 92, "irregular")
    pts = interior_points(2, 92)
    sf = shape_functions(nodes, pts, mf(method="rkpm", basis_order=2))
    for q in range(len(pts)):
        P, _ = basis(nodes - pts[q], 2)  # p(x_I - x), (N, k)
        _, dp0 = basis(np.zeros((1, 2)), 2)
        for j in range(2):
            assert np.abs(sf.dphi[j][[q]] @ P - dp0[0, :, j]).max() < 1e-10
        assert np.allclose(sf.phi[[q]] @ P, np.eye(6)[0])


def test_dilation_function_interpolates_and_shrinks_the_window_towards_a_boundary():
    from dolfinx_meshfree.meshfree.rk import dilation_function_1d

    x = np.linspace(0.0, 1.0, 20001)
    h, dh = dilation_function_1d(x, np.array([0.0, 0.5, 1.0]), np.array([0.1, 0.3, 0.3]))
    assert h[0] == pytest.approx(0.1) and h[-1] == pytest.approx(0.3)
    assert np.allclose(dh[x < 0.5], 0.4) and np.allclose(dh[x > 0.5], 0.0)
    W, dW = dilation_window_1d(x, 0.2, h, dh, spline2)
    assert np.trapezoid(W, x) == pytest.approx(1.0, rel=1e-9)
    # left edge where (x - 0.2) / h(x) = -1, h = 0.1 + 0.4 x: x = 0.1 / 1.4 (not 0.2 - h(0.2))
    assert x[W > 0].min() == pytest.approx(0.1 / 1.4, abs=1e-3)
    fd = np.gradient(W, x)
    smooth = (W > 1e-3) & (np.abs(x - 0.5) > 1e-3) & (np.abs(x - 0.2) > 1e-3)
    assert np.abs(fd - dW)[smooth].max() < 1e-3 * np.abs(dW).max()
