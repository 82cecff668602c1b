"""The numba back end equals the numpy reference path."""

import numpy as np
import pytest
from meshfree_clouds import cloud, interior_points
from meshfree_clouds import settings as mf

from dolfinx_meshfree.meshfree import shape_functions

pytest.importorskip("numba")


@pytest.mark.parametrize("method", ["efgm", "rkpm", "mlsrk", "hpclouds"])
@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("order", [0, 1, 2])
@pytest.mark.parametrize("extra", [{}, {"interpolating": True}, {"support_shape": "rectangular"}])
def test_numba_equals_numpy(method, d, order, extra):
    nodes = cloud(d, 101, "irregular")
    pts = np.concatenate([interior_points(d, 101, n=15), nodes[:3]])  # incl. points on nodes
    kw = dict(method=method, basis_order=order, derivatives="fast", **extra)
    kw["support"] = 2.6 if d == 3 else 2.2
    if method == "hpclouds":
        kw["hp_order"] = order + 1
    a = shape_functions(nodes, pts, mf(backend="numpy", **kw))
    b = shape_functions(nodes, pts, mf(backend="numba", **kw))
    tol = 1e-8 if extra.get("interpolating") else 1e-11  # on-node gradients: see api._SNAP
    for x, y in zip([a.phi, *a.dphi], [b.phi, *b.dphi], strict=True):
        assert abs(x - y).max() <= tol * max(1.0, abs(x).max())
    assert np.allclose(a.condition, b.condition, rtol=1e-8)


def test_numba_flags_singular_points():
    t = np.linspace(0.0, 1.0, 9)
    nodes = np.stack([t, 0.5 * t], axis=1)
    from dolfinx_meshfree.errors import SingularMomentError

    for method in ("efgm", "rkpm"):
        with pytest.raises(SingularMomentError):
            shape_functions(
                nodes,
                np.array([[0.3, 0.15]]),
                mf(method=method, derivatives="fast", backend="numba"),
            )


@pytest.mark.parametrize(
    "kernel", ["gauss1", "gauss2", "conic", "sinusoidal", "spline1", "spline2", "quartic"]
)
@pytest.mark.parametrize("d", [1, 2, 3])
def test_numba_window_equals_numpy(kernel, d):
    from dolfinx_meshfree.meshfree import settings_radii
    from dolfinx_meshfree.meshfree._jit import radial_window
    from dolfinx_meshfree.meshfree.kernels import get_kernel, window
    from dolfinx_meshfree.meshfree.neighbors import find_neighbors

    nodes = cloud(d, 102, "irregular")
    pts = np.concatenate([interior_points(d, 102, n=20), nodes[:2]])
    s = mf(method="efgm", kernel=kernel, conic_k=2, gauss_k=2)
    radii = settings_radii(nodes, pts, s)
    nbr = find_neighbors(nodes, pts, radii)
    w0, dw0 = window(pts, nodes, nbr, radii, get_kernel(kernel, s, d))
    k, c = {"gauss1": (2, s.gauss_c), "gauss2": (2, s.gauss_gamma), "conic": (2, 0.0)}.get(
        kernel, (0, 0.0)
    )
    w1, dw1 = radial_window(pts, nodes, nbr.index, radii, kernel, k, c)
    assert np.allclose(w0, w1, rtol=1e-13, atol=1e-15)
    assert np.allclose(dw0, dw1, rtol=1e-12, atol=1e-13)
