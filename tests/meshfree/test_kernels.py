import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshfree import KERNELS, MeshfreeSettings, get_kernel
from dolfinx_meshfree.meshfree.kernels import WINDOW_KERNELS, spline1, spline2
from dolfinx_meshfree.meshfree.rk import kernel_volume, modified_window_1d

R = np.linspace(0.0, 0.999, 4001)


@pytest.mark.parametrize("name", WINDOW_KERNELS)
def test_window_derivative_matches_finite_difference(name):
    k = get_kernel(name, MeshfreeSettings())
    r = np.linspace(0.013, 0.987, 301)
    h = 1e-6
    fd = (k(r + h)[0] - k(r - h)[0]) / (2 * h)
    assert np.abs(fd - k(r)[1]).max() <= 1e-6 * max(1.0, np.abs(fd).max())


@pytest.mark.parametrize("name", WINDOW_KERNELS)
def test_window_positive_decreasing_and_compact(name):
    w, dw = get_kernel(name, MeshfreeSettings())(R)
    assert np.all(w > 0) and np.all(np.diff(w) <= 1e-15)
    w_out, dw_out = get_kernel(name, MeshfreeSettings())(np.array([1.0, 1.5, 3.0]))
    assert np.all(w_out == 0) and np.all(dw_out == 0)
    if name != "gauss1":  # gauss1 (1.21) jumps at r = 1 by construction
        assert get_kernel(name, MeshfreeSettings())(np.array([1.0 - 1e-9]))[0][0] < 1e-6


def test_spline_values_and_relation():
    assert spline1(np.array([0.0]))[0][0] == pytest.approx(1.0)
    assert spline2(np.array([0.0]))[0][0] == pytest.approx(2.0 / 3.0)
    assert np.allclose(spline1(R)[0], 1.5 * spline2(R)[0])
    # Monaghan cubic B-spline: int_{-1}^{1} W = 1/2 (digest section 3)
    assert kernel_volume(spline2, 1, False) == pytest.approx(0.5, rel=1e-12)


def test_gauss2_normalised():
    k = get_kernel("gauss2", MeshfreeSettings(gauss_gamma=2.0))
    w = k(np.array([0.0, 1.0 - 1e-12]))[0]
    assert w[0] == pytest.approx(1.0) and abs(w[1]) < 1e-10


def test_unknown_kernel_raises():
    with pytest.raises(InputError, match="unknown kernel"):
        get_kernel("bogus", MeshfreeSettings())


def test_kernel_names_contract():
    assert len(KERNELS) == 16 and "spline2" in KERNELS and "tps" in KERNELS


@pytest.mark.parametrize("name,order", [("spline2", 2), ("spline2", 4), ("gauss", 2), ("gauss", 4)])
def test_modified_windows_reproduce_moments(name, order):
    """(1.108)-(1.111): int r^(2k) W_bar = delta_k0 int W for 2k <= order."""
    if name == "gauss":
        kernel = lambda r: (np.exp(-4 * r**2), -8 * r * np.exp(-4 * r**2))  # noqa: E731
        a = 6.0  # untruncated Gaussian window implied by the coefficients
    else:
        kernel, a = spline2, 1.0
    t, wt = np.polynomial.legendre.leggauss(200)
    # composite rule on [-a, 0] and [0, a], split at +-a/2 for the spline knot
    pieces = [(-a, -a / 2), (-a / 2, 0.0), (0.0, a / 2), (a / 2, a)]
    r = np.concatenate([(t + 1) * (b - c) / 2 + c for c, b in pieces])
    w = np.concatenate([wt * (b - c) / 2 for c, b in pieces])
    Wb, dWb = modified_window_1d(r, kernel, name, order)
    W0 = np.sum(w * kernel(np.abs(r))[0])
    for k in range(0, order // 2 + 1):
        target = W0 if k == 0 else 0.0
        assert np.sum(w * r ** (2 * k) * Wb) == pytest.approx(target, abs=1e-10 * W0)
    h = 1e-6
    rr = np.array([0.21, 0.37, 0.73]) * a
    fd = (
        modified_window_1d(rr + h, kernel, name, order)[0]
        - modified_window_1d(rr - h, kernel, name, order)[0]
    ) / (2 * h)
    assert np.allclose(fd, modified_window_1d(rr, kernel, name, order)[1], rtol=1e-6, atol=1e-8)
