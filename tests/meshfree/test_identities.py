"""Cross-method identities: EFGM == RKPM == MLS/RK; closed forms == generic MLS."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from meshfree_clouds import cloud, interior_points
from meshfree_clouds import settings as mf

from dolfinx_meshfree.meshfree import settings_radii, shape_functions
from dolfinx_meshfree.meshfree.mls import efgm, linear_closed_form, shepard, weights
from dolfinx_meshfree.meshfree.neighbors import find_neighbors


def dense(sf):
    return [sf.phi.toarray()] + [g.toarray() for g in sf.dphi]


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    d=st.sampled_from([1, 2, 3]),
    order=st.sampled_from([0, 1, 2]),
    kernel=st.sampled_from(["spline2", "quartic", "sinusoidal"]),
    shape=st.sampled_from(["radial", "rectangular"]),
)
def test_efgm_equals_rkpm_and_mlsrk(seed, d, order, kernel, shape):
    nodes = cloud(d, seed, "irregular")
    pts = interior_points(d, seed, margin=0.0)
    kw = dict(basis_order=order, kernel=kernel, support_shape=shape)
    kw["support"] = 2.6 if d == 3 and order == 2 else 2.2
    ref = dense(shape_functions(nodes, pts, mf(method="efgm", **kw)))
    for method in ("rkpm", "mlsrk"):
        other = dense(shape_functions(nodes, pts, mf(method=method, **kw)))
        for a, b in zip(ref, other, strict=True):
            assert np.abs(a - b).max() <= 1e-10 * max(1.0, np.abs(a).max())


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("interpolating", [False, True])
def test_breitkopf_closed_forms_equal_generic_mls(d, interpolating):
    """(1.30)-(1.34) and the 3D determinant form (pitfall 17) == (1.15)."""
    nodes = cloud(d, 41, "irregular", n={1: 13, 2: 8, 3: 4}[d])
    pts = interior_points(d, 41, n=5)
    s = mf(method="efgm", interpolating=interpolating, support={1: 2.2, 2: 1.6, 3: 1.4}[d])
    radii = settings_radii(nodes, pts, s)
    nbr = find_neighbors(nodes, pts, radii)
    w, _ = weights(pts, nodes, nbr, radii, s)
    phi = efgm(pts, nodes, nbr, radii, s)[0]
    assert np.abs(linear_closed_form(pts, nodes, nbr, w) - phi).max() < 1e-12


@pytest.mark.parametrize("d", [1, 2, 3])
def test_shepard_closed_form_equals_order0_mls(d):
    """(1.29): Shepard == MLS with the constant basis."""
    nodes = cloud(d, 42, "irregular")
    pts = interior_points(d, 42)
    a = dense(shape_functions(nodes, pts, mf(method="shepard")))
    b = dense(shape_functions(nodes, pts, mf(method="efgm", basis_order=0)))
    for x, y in zip(a, b, strict=True):
        assert np.abs(x - y).max() < 1e-12 * max(1.0, np.abs(x).max())
    # and the explicit formula W_I / sum W_J
    s = mf(method="shepard")
    radii = settings_radii(nodes, pts, s)
    nbr = find_neighbors(nodes, pts, radii)
    w, _ = weights(pts, nodes, nbr, radii, s)
    assert np.allclose(shepard(pts, nodes, nbr, radii, s)[0], w / w.sum(1, keepdims=True))
