"""phi_I(x_J) = delta_IJ for the interpolating constructions, and not for the plain ones."""

import numpy as np
import pytest
from meshfree_clouds import cloud
from meshfree_clouds import settings as mf

from dolfinx_meshfree.meshfree import shape_functions
from dolfinx_meshfree.meshfree.mls import boundary_nodes


def kronecker_error(nodes, s):
    A = shape_functions(nodes, nodes, s).phi.toarray()
    return np.abs(A - np.eye(len(nodes))).max()


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize(
    "method,extra",
    [
        ("rki", {}),
        ("rki", {"basis_order": 2}),
        ("rki", {"rki_primitive": "chen"}),
        ("efgm", {"interpolating": True}),
        ("rkpm", {"interpolating": True}),
        ("mlsrk", {"interpolating": True}),
        ("shepard", {"interpolating": True}),
        ("efgm", {"interpolating": True, "basis_order": 2}),
    ],
)
@pytest.mark.parametrize("shape", ["radial", "rectangular"])
def test_interpolating(method, extra, d, shape):
    nodes = cloud(d, 31, "irregular")
    s = mf(method=method, support=2.6 if d == 3 else 2.2, support_shape=shape, **extra)
    assert kronecker_error(nodes, s) < 1e-10


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("method", ["efgm", "rkpm", "sph", "mlsrk", "shepard"])
def test_plain_methods_are_not_interpolating(method, d):
    nodes = cloud(d, 32, "irregular")
    assert kronecker_error(nodes, mf(method=method)) > 0.05


@pytest.mark.parametrize("d", [1, 2])
def test_laouar_interpolates_on_boundary_nodes_only(d):
    nodes = cloud(d, 33, "irregular")
    A = shape_functions(nodes, nodes, mf(method="efgm", singular_weights="laouar")).phi.toarray()
    b = boundary_nodes(nodes)
    assert b.sum() == (2 if d == 1 else 28)
    assert np.abs(A[b] - np.eye(len(nodes))[b]).max() < 1e-10
    assert np.abs(A[~b] - np.eye(len(nodes))[~b]).max() > 0.05


def test_modified_weights_properties():
    """(1.45): 0 <= W~ <= 1 and sum W~ = 1."""
    from dolfinx_meshfree.meshfree.api import settings_radii
    from dolfinx_meshfree.meshfree.mls import weights
    from dolfinx_meshfree.meshfree.neighbors import find_neighbors

    nodes = cloud(2, 34, "irregular")
    pts = np.random.default_rng(0).random((50, 2))
    s = mf(method="efgm", interpolating=True)
    radii = settings_radii(nodes, pts, s)
    nbr = find_neighbors(nodes, pts, radii)
    w, dw = weights(pts, nodes, nbr, radii, s)
    assert w.min() >= 0 and w.max() <= 1 + 1e-15
    assert np.allclose(w.sum(1), 1.0) and np.allclose(dw.sum(1), 0.0, atol=1e-9)
