"""FEM through the custom assembler equals dolfinx's own assembly to round-off."""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from dolfinx_meshfree._host import MPI, dolfinx, ufl
from dolfinx_meshfree.assembly import (
    assemble_matrix,
    assemble_matrix_reference,
    assemble_vector,
    assemble_vector_reference,
)
from dolfinx_meshfree.physics.elastic import (
    elasticity_tangent,
    linear_elastic_residual,
    neo_hookean_residual_tangent,
)
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.spaces.fe import FESpace

E, NU = 1000.0, 0.3
CELLS = [dolfinx.mesh.CellType.triangle, dolfinx.mesh.CellType.quadrilateral]


def distorted_mesh(cell, n=5):
    m = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, n, n - 1, cell)
    x = m.geometry.x
    x[:, 0] += 0.07 * np.sin(3.0 * x[:, 1]) * x[:, 0]  # non-affine quads, skewed triangles
    x[:, 1] += 0.05 * np.cos(2.0 * x[:, 0]) * x[:, 1]
    return m


def petsc_to_scipy(A):
    A.assemble()
    ai, aj, av = A.getValuesCSR()
    return sp.csr_array((av, aj, ai), shape=A.getSize())


def dolfinx_matrix(a):
    return petsc_to_scipy(dolfinx.fem.petsc.assemble_matrix(dolfinx.fem.form(a)))


def dolfinx_vector(L):
    return dolfinx.fem.petsc.assemble_vector(dolfinx.fem.form(L)).array.copy()


def rel(A, B):
    A, B = sp.csr_array(A), sp.csr_array(B)
    return abs(A - B).max() / abs(B).max()


def relv(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def setup(cell, degree):
    m = distorted_mesh(cell)
    q = 2 * degree
    dx = ufl.Measure("dx", domain=m, metadata={"quadrature_degree": q})
    quad = cell_quadrature(m, q)
    return m, dx, quad


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("cell", CELLS)
def test_poisson_matrix_and_vector(cell, degree):
    m, dx, quad = setup(cell, degree)
    V = dolfinx.fem.functionspace(m, ("Lagrange", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    x = ufl.SpatialCoordinate(m)
    K_ref = dolfinx_matrix((ufl.inner(ufl.grad(u), ufl.grad(v)) + 3.0 * u * v) * dx)
    b_ref = dolfinx_vector((x[0] * v + ufl.inner(ufl.as_vector((1.0, x[1])), ufl.grad(v))) * dx)
    op = FESpace(V).operators(quad)
    a = np.zeros((quad.size, 1, 3, 1, 3))
    a[:, 0, 0, 0, 0] = 3.0
    a[:, 0, 1, 0, 1] = a[:, 0, 2, 0, 2] = 1.0
    f = np.stack([quad.x[:, 0], np.ones(quad.size), quad.x[:, 1]], axis=1)[:, None, :]
    assert rel(assemble_matrix(op, op, a), K_ref) <= 1e-12
    assert rel(assemble_matrix_reference(op, op, a), K_ref) <= 1e-12
    assert relv(assemble_vector(op, f), b_ref) <= 1e-12
    assert relv(assemble_vector_reference(op, f), b_ref) <= 1e-12


def eps(u):
    return ufl.sym(ufl.grad(u))


def sigma(u):
    lmbda, mu = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))
    return lmbda * ufl.tr(eps(u)) * ufl.Identity(2) + 2 * mu * eps(u)


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("cell", CELLS)
def test_plane_strain_elasticity(cell, degree):
    m, dx, quad = setup(cell, degree)
    V = dolfinx.fem.functionspace(m, ("Lagrange", degree, (2,)))
    S = dolfinx.fem.functionspace(m, ("Lagrange", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    uh = dolfinx.fem.Function(V)
    uh.interpolate(lambda x: np.stack([0.01 * x[0] * x[1], -0.02 * x[0] ** 2]))
    x = ufl.SpatialCoordinate(m)
    body = ufl.as_vector((x[1], 1.0))
    K_ref = dolfinx_matrix(ufl.inner(sigma(u), eps(v)) * dx)
    b_ref = dolfinx_vector((ufl.inner(sigma(uh), eps(v)) - ufl.inner(body, v)) * dx)
    op = FESpace(S).operators(quad)
    _, grad_u = op.interpolate(uh.x.array.reshape(-1, 2))
    body_q = np.stack([quad.x[:, 1], np.ones(quad.size)], axis=1)
    K = assemble_matrix(op, op, elasticity_tangent(quad.size, 2, E, NU))
    b = assemble_vector(op, linear_elastic_residual(grad_u, body_q, E, NU))
    assert rel(K, K_ref) <= 1e-12
    assert relv(b, b_ref) <= 1e-12


@pytest.mark.parametrize("degree", [1, 2])
@pytest.mark.parametrize("cell", CELLS)
def test_total_lagrangian_neo_hookean(cell, degree):
    m, dx, quad = setup(cell, degree)
    V = dolfinx.fem.functionspace(m, ("Lagrange", degree, (2,)))
    S = dolfinx.fem.functionspace(m, ("Lagrange", degree))
    uh = dolfinx.fem.Function(V)
    # large rotation + stretch: a genuinely finite-strain state
    th = 0.6
    uh.interpolate(
        lambda x: np.stack(
            [
                (np.cos(th) - 1) * x[0] - np.sin(th) * x[1] + 0.2 * x[0] * x[1],
                np.sin(th) * x[0] + (np.cos(th) - 1) * x[1] + 0.1 * x[0] ** 2,
            ]
        )
    )
    v = ufl.TestFunction(V)
    lmbda, mu = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))
    F = ufl.variable(ufl.Identity(2) + ufl.grad(uh))
    J = ufl.det(F)
    psi = mu / 2 * (ufl.tr(F.T * F) - 2) - mu * ufl.ln(J) + lmbda / 2 * ufl.ln(J) ** 2
    R = ufl.inner(ufl.diff(psi, F), ufl.grad(v)) * dx
    b_ref = dolfinx_vector(R)
    K_ref = dolfinx_matrix(ufl.derivative(R, uh, ufl.TrialFunction(V)))
    op = FESpace(S).operators(quad)
    _, grad_u = op.interpolate(uh.x.array.reshape(-1, 2))
    f, a = neo_hookean_residual_tangent(grad_u, E, NU)
    assert relv(assemble_vector(op, f), b_ref) <= 1e-12
    assert rel(assemble_matrix(op, op, a), K_ref) <= 1e-12


@pytest.mark.parametrize("cell", CELLS)
def test_mixed_up_biot_like_blocks(cell):
    """Displacement P2 / pressure P1 blocks of a linear Biot-like form, all four blocks."""
    m, dx, quad = setup(cell, 2)
    V = dolfinx.fem.functionspace(m, ("Lagrange", 2, (2,)))
    Q = dolfinx.fem.functionspace(m, ("Lagrange", 1))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    p, q = ufl.TrialFunction(Q), ufl.TestFunction(Q)
    kappa, storage = 0.3, 0.01
    ref = {
        "uu": dolfinx_matrix(ufl.inner(sigma(u), eps(v)) * dx),
        "up": dolfinx_matrix(-p * ufl.div(v) * dx),
        "pu": dolfinx_matrix(-q * ufl.div(u) * dx),
        "pp": dolfinx_matrix(-(storage * p * q + kappa * ufl.inner(ufl.grad(p), ufl.grad(q))) * dx),
    }
    opu = FESpace(dolfinx.fem.functionspace(m, ("Lagrange", 2))).operators(quad)
    opp = FESpace(Q).operators(quad)
    nq = quad.size
    a_up = np.zeros((nq, 2, 3, 1, 3))
    a_pu = np.zeros((nq, 1, 3, 2, 3))
    for i in range(2):
        a_up[:, i, 1 + i, 0, 0] = -1.0  # -p div v
        a_pu[:, 0, 0, i, 1 + i] = -1.0  # -q div u
    a_pp = np.zeros((nq, 1, 3, 1, 3))
    a_pp[:, 0, 0, 0, 0] = -storage
    a_pp[:, 0, 1, 0, 1] = a_pp[:, 0, 2, 0, 2] = -kappa
    ours = {
        "uu": assemble_matrix(opu, opu, elasticity_tangent(nq, 2, E, NU)),
        "up": assemble_matrix(opu, opp, a_up),
        "pu": assemble_matrix(opp, opu, a_pu),
        "pp": assemble_matrix(opp, opp, a_pp),
    }
    for key in ref:
        assert ours[key].shape == ref[key].shape
        assert rel(ours[key], ref[key]) <= 1e-12, key


def test_sparsity_counts_many_shared_points():
    """A node pair seen by 256 points must stay in the pattern (no small-integer wrap-around)."""
    from dolfinx_meshfree.assembly import sparsity
    from dolfinx_meshfree.spaces.base import PointOperators

    nq = 256
    index = np.tile([0, 1], (nq, 1)).astype(np.int64)
    values = np.ones((nq, 2, 3))
    op = PointOperators(index=index, values=values, w=np.ones(nq), n=2)
    assert sparsity(op, op).nnz == 4
    a = np.zeros((nq, 1, 3, 1, 3))
    a[:, 0, 0, 0, 0] = 1.0
    assert np.allclose(assemble_matrix(op, op, a).toarray(), nq)


def padded_operators(seed=0, nq=40, n=9, m=5):
    """Random meshfree-like operators: a varying number of neighbours, padding at the end."""
    from dolfinx_meshfree.spaces.base import PointOperators

    rng = np.random.default_rng(seed)
    index = np.full((nq, m), -1, dtype=np.int64)
    values = np.zeros((nq, m, 3))
    for q in range(nq):  # test data, not a hot path
        k = rng.integers(1, m + 1)
        index[q, :k] = rng.choice(n, k, replace=False)
        values[q, :k] = rng.standard_normal((k, 3))
    return PointOperators(index=index, values=values, w=rng.random(nq) + 0.1, n=n)


def test_matrix_plan_blocks_equal_reference():
    """The plan's CSR scatter equals the scipy reference for every component pairing."""
    from dolfinx_meshfree.assembly import matrix_plan

    rng = np.random.default_rng(1)
    op_a, op_b = padded_operators(1), padded_operators(2, n=6, m=3)
    op_b = dataclasses.replace(op_b, w=op_a.w)  # the same quadrature points
    for test, trial in ((op_a, op_a), (op_a, op_b), (op_b, op_a)):
        plan = matrix_plan(test, trial)
        for ct, cs in ((1, 1), (2, 1), (1, 2), (2, 2)):
            a = rng.standard_normal((len(test.w), ct, 3, cs, 3))
            K = assemble_matrix(test, trial, a, plan)
            K_ref = assemble_matrix_reference(test, trial, a)
            assert K.shape == (test.n * ct, trial.n * cs)
            assert rel(K, K_ref) <= 1e-13
            assert K.has_canonical_format
            # one structure per plan and component counts, with explicit zeros kept
            K2 = assemble_matrix(test, trial, 0.0 * a, plan)
            assert np.array_equal(K2.indices, K.indices) and np.array_equal(K2.indptr, K.indptr)
            assert not np.any(K2.data)


@pytest.mark.parametrize("ct, cs, nk", [(1, 1, 3), (2, 1, 3), (1, 2, 3), (2, 2, 3), (3, 3, 4)])
def test_unrolled_scatter_equals_the_loop_kernel_bit_for_bit(ct, cs, nk):
    """The generated scatter (scalar locals) makes the loop kernel's matrix, bit for bit."""
    from dolfinx_meshfree import assembly
    from dolfinx_meshfree.assembly import matrix_plan
    from dolfinx_meshfree.spaces.base import PointOperators

    rng = np.random.default_rng(7)
    op = padded_operators(5, nq=60, n=12, m=6)
    if nk == 4:  # 3D: value + 3 derivatives
        op = PointOperators(op.index, rng.standard_normal(op.index.shape + (4,)), op.w, op.n)
    plan = matrix_plan(op, op)
    a = rng.standard_normal((len(op.w), ct, nk, cs, nk))
    a[:, :, 0, :, 1:] = 0.0  # zero blocks, as the momentum tangent has
    indptr, indices = plan.structure(ct, cs)
    out = {}
    for name, kernel in (("unrolled", assembly._scatter_unrolled(ct, cs, nk)),
                         ("loops", assembly._scatter_csr(ct, cs, nk))):
        data = np.zeros(indices.size)
        kernel(plan.nodes.indptr.astype(np.int64), plan.slot, op.index, op.values, op.values,
               a, op.w, data)
        out[name] = data
    assert np.array_equal(out["unrolled"], out["loops"]) and np.any(out["loops"])
    assert assembly._matrix_scatter(ct, cs, nk) is assembly._scatter_unrolled(ct, cs, nk)
    K = assemble_matrix(op, op, a, plan)
    assert np.array_equal(K.data, out["loops"])
    assert rel(K, assemble_matrix_reference(op, op, a)) <= 1e-13


def test_matrix_plan_rejects_a_pattern_without_the_pairs():
    from dolfinx_meshfree.assembly import matrix_plan

    op = padded_operators(3)
    short = sp.csr_array(sp.eye_array(op.n, format="csr"))  # diagonal only
    with pytest.raises(ValueError, match="lacks pairs"):
        matrix_plan(op, op, short)
    with pytest.raises(ValueError, match="lacks pairs"):  # a node pattern given directly
        assemble_matrix(op, op, np.ones((len(op.w), 1, 3, 1, 3)), short)


def test_compiled_interpolation_equals_reference():
    op = padded_operators(4)
    coef = np.random.default_rng(5).standard_normal((op.n, 3))
    u, g = op.interpolate(coef)
    u_ref, g_ref = op.interpolate_reference(coef)
    assert np.allclose(u, u_ref, rtol=1e-14, atol=1e-14)
    assert np.allclose(g, g_ref, rtol=1e-14, atol=1e-14)
    assert np.array_equal(op.value(coef), u) and np.array_equal(op.gradient(coef), g)
    u1, g1 = op.interpolate(coef[:, 1])
    assert u1.shape == (len(op.w),) and g1.shape == (len(op.w), 2)
    assert np.array_equal(u1, u[:, 1]) and np.array_equal(op.gradient(coef[:, 1]), g[:, 1])


def test_compiled_elastic_integrand_equals_numpy():
    rng = np.random.default_rng(6)
    for d in (2, 3):
        g, b = rng.standard_normal((50, d, d)), rng.standard_normal((50, d))
        f = linear_elastic_residual(g, b, E, NU)
        f_ref = linear_elastic_residual(g, b, E, NU, backend="numpy")
        assert np.allclose(f, f_ref, rtol=1e-14, atol=1e-12 * E)
