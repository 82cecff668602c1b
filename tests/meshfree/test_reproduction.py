"""Partition of unity and reproduction of the complete basis, values and first derivatives."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from meshfree_clouds import cloud, interior_points
from meshfree_clouds import reproduction_error_scaled as reproduction_error
from meshfree_clouds import settings as mf

CONSISTENT = ["efgm", "dem", "rkpm", "mlsrk", "rki"]


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    d=st.sampled_from([1, 2, 3]),
    kind=st.sampled_from(["regular", "irregular"]),
    method=st.sampled_from(CONSISTENT),
    order=st.sampled_from([0, 1, 2]),
    derivatives=st.sampled_from(["full", "fast"]),
    interpolating=st.booleans(),
)
def test_reproduces_complete_basis(seed, d, kind, method, order, derivatives, interpolating):
    nodes = cloud(d, seed, kind)
    pts = interior_points(d, seed, margin=0.0)
    s = mf(
        method=method,
        basis_order=order,
        derivatives=derivatives,
        interpolating=interpolating and method != "rki",
        support=2.6 if d == 3 and order == 2 else 2.2,
    )
    e0, e1 = reproduction_error(nodes, pts, s, order)
    assert e0 < 1e-10 and e1 < 1e-10


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kernel", ["spline1", "quartic", "sinusoidal", "gauss2", "conic"])
@pytest.mark.parametrize("shape", ["radial", "rectangular"])
def test_rkpm_efgm_reproduce_with_every_window(d, kernel, shape):
    nodes = cloud(d, 5, "irregular")
    pts = interior_points(d, 5, margin=0.0)
    for method in ("efgm", "rkpm"):
        s = mf(method=method, kernel=kernel, support_shape=shape, basis_order=1)
        e0, e1 = reproduction_error(nodes, pts, s, 1)
        assert e0 < 1e-10 and e1 < 1e-10


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("interpolating", [False, True])
def test_shepard_is_order_zero_only(d, interpolating):
    nodes = cloud(d, 7, "irregular")
    pts = interior_points(d, 7)
    s = mf(method="shepard", interpolating=interpolating)
    e0, e1 = reproduction_error(nodes, pts, s, 0)
    assert e0 < 1e-12 and e1 < 1e-10
    lin0, _ = reproduction_error(nodes, pts, s, 1)
    assert lin0 > 1e-4  # not first-order consistent


@pytest.mark.parametrize("d", [1, 2])
def test_laouar_weights_keep_reproduction(d):
    nodes = cloud(d, 9, "irregular")
    pts = interior_points(d, 9, margin=0.0)
    s = mf(method="efgm", singular_weights="laouar")
    e0, e1 = reproduction_error(nodes, pts, s, 1)
    assert e0 < 1e-10 and e1 < 1e-10


def test_dem_diffuse_derivative_differs_from_full():
    nodes = cloud(2, 11, "irregular")
    pts = interior_points(2, 11)
    from dolfinx_meshfree.meshfree import shape_functions

    full = shape_functions(nodes, pts, mf(method="efgm"))
    dem = shape_functions(nodes, pts, mf(method="dem"))
    assert np.abs((full.phi - dem.phi).toarray()).max() < 1e-13
    assert np.abs((full.dphi[0] - dem.dphi[0]).toarray()).max() > 1e-3
