"""First derivatives agree with central finite differences (1e-6 relative)."""

import pytest
from meshfree_clouds import cloud, fd_error, interior_points
from meshfree_clouds import settings as mf

from dolfinx_meshfree.meshfree.kernels import COMPACT_KERNELS

KERNELS_TESTED = COMPACT_KERNELS  # the windows and the compactly supported RBFs


@pytest.mark.parametrize("kernel", KERNELS_TESTED)
@pytest.mark.parametrize("derivatives", ["full", "fast"])
@pytest.mark.parametrize("d", [1, 2])
def test_efgm_both_derivative_modes(kernel, derivatives, d):
    nodes = cloud(d, 21, "irregular")
    pts = interior_points(d, 21, n=8)
    s = mf(method="efgm", kernel=kernel, derivatives=derivatives, basis_order=1)
    assert fd_error(nodes, pts, s) < 1e-6


@pytest.mark.parametrize("kernel", KERNELS_TESTED)
@pytest.mark.parametrize("method", ["shepard", "sph", "rkpm", "mlsrk", "rki", "hpclouds"])
def test_every_method_and_kernel_2d(method, kernel):
    nodes = cloud(2, 22, "irregular")
    pts = interior_points(2, 22, n=8)
    s = mf(method=method, kernel=kernel, basis_order=1)
    assert fd_error(nodes, pts, s) < 1e-6


@pytest.mark.parametrize(
    "method,extra",
    [
        ("efgm", {"interpolating": True}),
        ("rkpm", {"interpolating": True}),
        ("shepard", {"interpolating": True}),
        ("efgm", {"singular_weights": "laouar"}),
        ("rki", {"rki_primitive": "chen"}),
        ("efgm", {"support_shape": "rectangular"}),
        ("efgm", {"support_shape": "rectangular", "interpolating": True}),
        ("rki", {"support_shape": "rectangular"}),
        ("rkpm", {"support_shape": "rectangular", "basis_order": 2}),
        ("efgm", {"basis_order": 2, "derivatives": "fast"}),
        ("hpclouds", {"basis_order": 1, "hp_order": 3}),
    ],
)
@pytest.mark.parametrize("d", [1, 2, 3])
def test_variants(method, extra, d):
    nodes = cloud(d, 23, "irregular")
    pts = interior_points(d, 23, n=6)
    s = mf(method=method, support=2.6 if d == 3 else 2.2, **extra)
    assert fd_error(nodes, pts, s) < 1e-6
