"""SPH (1.85)-(1.87): not a partition of unity at boundaries (Fig. 1.18)."""

import numpy as np
import pytest
from meshfree_clouds import cloud
from meshfree_clouds import settings as mf

from dolfinx_meshfree.meshfree import shape_functions
from dolfinx_meshfree.meshfree.rk import sph_volumes


@pytest.mark.parametrize("kernel", ["spline2", "quartic", "sinusoidal"])
def test_sph_1d_boundary_deficiency_is_one_half(kernel):
    nodes = np.linspace(0.0, 1.0, 101)[:, None]
    s = mf(method="sph", kernel=kernel, support=3.0, support_k=1)
    pts = np.array([[0.0], [1.0], [0.5], [0.3141]])
    total = np.asarray(shape_functions(nodes, pts, s).phi.sum(axis=1)).ravel()
    assert total[0] == pytest.approx(0.5, abs=0.02) and total[1] == pytest.approx(0.5, abs=0.02)
    assert total[2:] == pytest.approx(1.0, abs=1e-2)  # interior: close to, not exactly, 1


def test_sph_interior_2d_close_to_unity_but_not_exact():
    nodes = cloud(2, 61, "regular", n=21)
    s = mf(method="sph", support=2.0)
    pts = np.array([[0.5, 0.5], [0.43, 0.61]])
    total = np.asarray(shape_functions(nodes, pts, s).phi.sum(axis=1)).ravel()
    assert np.allclose(total, 1.0, atol=0.05)
    corner = shape_functions(nodes, np.array([[0.0, 0.0]]), s).phi.sum()
    # corner deficiency: 1/4 of the kernel mass, partly compensated by the larger (1.87)
    # volumes 1 / sum_J W_J(x_I) of boundary nodes
    assert 0.25 < corner < 0.9


def test_trapezoid_volumes():
    nodes = np.array([[0.0], [0.1], [0.3], [0.6]])
    vol = sph_volumes(nodes, np.arange(4), np.full(4, 1.0), mf(method="sph"))
    assert np.allclose(vol, [0.05, 0.15, 0.25, 0.15])
