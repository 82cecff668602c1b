"""Bi-material bar with duplicated interface nodes (thesis §2.2.3) against its exact solution.

[0, 2] x [0, 0.5], E1 = 1 on x < 1, E2 = 4 on x > 1, nu = 0, clamped at x = 0, traction
T = 1 at x = 2: u_x = T x / E1 for x < 1, T / E1 + T (x - 1) / E2 beyond, u_y = 0. The kink
at x = 1 is what a single smooth meshfree space cannot represent.
"""

import numpy as np
import pytest

from dolfinx_meshfree.interface import bimaterial_bar_builder, solve_duplicated
from dolfinx_meshfree.meshfree import MeshfreeSettings
from dolfinx_meshfree.meshing import build
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.solvers.boundary import Displacement, Traction
from dolfinx_meshfree.spaces import make_space

E1, E2, T = 1.0, 4.0, 1.0


def exact(x):
    ux = np.where(x[:, 0] < 1, T * x[:, 0] / E1, T / E1 + T * (x[:, 0] - 1) / E2)
    return np.c_[ux, np.zeros(len(x))]


@pytest.fixture(scope="module")
def bar():
    return build(bimaterial_bar_builder, length=2.0, height=0.5, split=1.0, nx=16, ny=4)


BCS = [Displacement("left", (0, 1), lambda x, t: np.zeros((len(x), 2)))]
LOAD = [Traction("right", lambda x, n, t: np.c_[np.full(len(x), T), np.zeros(len(x))])]


def l2_error(sol, mesh):
    num = den = 0.0
    for space, cells, coef in zip(sol.spaces, sol.cells, sol.coefficients, strict=True):
        q = cell_quadrature(mesh, 6, cells)
        u, _ = space.operators(q).interpolate(coef)
        num += np.sum(q.w * np.sum((u - exact(q.x)) ** 2, axis=1))
        den += np.sum(q.w * np.sum(exact(q.x) ** 2, axis=1))
    return 100 * np.sqrt(num / den)


@pytest.mark.parametrize("method", ["rkpm", "rpim"])
@pytest.mark.parametrize("tie", ["lagrange", "nodes"])
def test_duplicated_nodes_reproduce_the_kink(bar, method, tie):
    """Lagrange tie + per-zone VCI: exact to round-off. Nodal tie: the traces of the two
    spaces agree at the interface nodes only, a small consistency error remains."""
    s = MeshfreeSettings(
        interpolating=True, kernel="wendland-c2" if method == "rpim" else "spline2"
    )
    sol = solve_duplicated(
        bar,
        method,
        s,
        ["zone1", "zone2"],
        [(E1, 0.0), (E2, 0.0)],
        BCS,
        LOAD,
        "interface",
        tie=tie,
        integration="vci",
    )
    n1, n2 = (sp.n for sp in sol.spaces)
    assert n1 + n2 == 17 * 5 + 5  # the 5 interface nodes are duplicated
    err = l2_error(sol, bar.mesh)
    if tie == "lagrange":
        assert err < 1e-6
    else:  # measured 0.01335 % (RKPM), 0.06185 % (RPIM); 5 %
        assert err == pytest.approx({"rkpm": 0.01335, "rpim": 0.06185}[method], rel=0.05)


def test_single_space_smears_the_kink(bar):
    """One smooth space over both materials (per-point moduli) cannot: O(0.1-1) % error."""
    from dolfinx_meshfree.assembly import assemble_matrix

    s = MeshfreeSettings(interpolating=True)
    sol_dup = solve_duplicated(
        bar,
        "rkpm",
        s,
        ["zone1", "zone2"],
        [(E1, 0.0), (E2, 0.0)],
        BCS,
        LOAD,
        "interface",
        integration="vci",
    )
    # single space, homogeneous E1 stiffness + E2 jump: assemble per zone on one space
    space = make_space("rkpm", bar.mesh, s)
    from dolfinx_meshfree.materials.hooke import isotropic_tensor, lame_parameters

    K = 0
    for zone, E in (("zone1", E1), ("zone2", E2)):
        q = cell_quadrature(bar.mesh, 4, bar.cells(zone))
        op = space.operators(q)
        a = np.zeros((q.size, 2, 3, 2, 3))
        a[:, :, 1:, :, 1:] = isotropic_tensor(*lame_parameters(E, 0.0))[:2, :2, :2, :2]
        K = K + assemble_matrix(op, op, a)
    from dolfinx_meshfree.assembly import apply_dirichlet, assemble_vector
    from dolfinx_meshfree.quadrature import facet_quadrature
    from dolfinx_meshfree.solvers.linear import solve

    fq = facet_quadrature(bar.mesh, bar.facets("right"), 5)
    f = np.zeros((fq.size, 2, 3))
    f[:, 0, 0] = T
    b = assemble_vector(space.operators(fq), f)
    left = np.flatnonzero(np.isclose(space.node_coordinates()[:, 0], 0))
    dofs = np.sort(np.r_[2 * left, 2 * left + 1])
    Kc, bc = apply_dirichlet(K, b, dofs, np.zeros(len(dofs)))
    x = solve(Kc, bc).reshape(-1, 2)
    q = cell_quadrature(bar.mesh, 6)
    u, _ = space.operators(q).interpolate(x)
    err_single = 100 * np.sqrt(
        np.sum(q.w * np.sum((u - exact(q.x)) ** 2, 1)) / np.sum(q.w * np.sum(exact(q.x) ** 2, 1))
    )
    assert err_single > 10 * l2_error(sol_dup, bar.mesh)
    assert err_single > 0.05
