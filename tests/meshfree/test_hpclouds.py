"""h-p clouds (1.19)-(1.20): extra DOFs, reproduction of the secondary basis order."""

import numpy as np
import pytest
from meshfree_clouds import cloud, interior_points
from meshfree_clouds import settings as mf

from dolfinx_meshfree.meshfree import shape_functions
from dolfinx_meshfree.meshfree.hpclouds import secondary_exponents, secondary_frame
from dolfinx_meshfree.meshfree.mls import basis, exponents


@pytest.mark.parametrize("d,order,hp", [(1, 1, 3), (2, 1, 2), (2, 1, 3), (2, 0, 2), (3, 1, 2)])
def test_reproduces_polynomials_of_hp_order(d, order, hp):
    """y^a (y = (x - x_c)/H) is reproduced: d_I = y_I^a if |a| <= order, else d_Ia = 1."""
    nodes = cloud(d, 71, "irregular")
    pts = interior_points(d, 71, n=30, margin=0.0)
    s = mf(method="hpclouds", basis_order=order, hp_order=hp, support=2.6 if d == 3 else 2.2)
    sf = shape_functions(nodes, pts, s)
    L = secondary_exponents(order, hp, d)
    assert sf.ndof == len(nodes) * (1 + len(L))
    if d == 2:  # (1.20)
        assert len(L) == (hp + 1) * (hp + 2) // 2 - exponents(order, 2).shape[0]
    centre, half = secondary_frame(nodes)
    P, dP = basis((pts - centre) / half, hp)
    PI, _ = basis((nodes - centre) / half, hp)
    k0 = exponents(order, d).shape[0]
    for a in range(P.shape[1]):
        dofs = np.zeros((len(nodes), 1 + len(L)))
        if a < k0:
            dofs[:, 0] = PI[:, a]
        else:
            dofs[:, 1 + a - k0] = 1.0
        assert np.abs(sf.phi @ dofs.ravel() - P[:, a]).max() < 1e-10
        for j in range(d):
            assert np.abs(sf.dphi[j] @ dofs.ravel() - dP[:, a, j] / half).max() < 1e-9


def test_plain_efgm_does_not_reproduce_higher_order():
    nodes = cloud(2, 72, "irregular")
    pts = interior_points(2, 72, n=200, margin=0.0)
    A = shape_functions(nodes, pts, mf(method="efgm", basis_order=1)).phi.toarray()
    P, _ = basis(pts, 2)
    coef, *_ = np.linalg.lstsq(A, P, rcond=None)
    assert np.abs(A @ coef - P).max() > 1e-4
