"""Integration techniques: weights, consistency, patch tests, and the failures of plain Gauss."""

import numpy as np
import pytest

from dolfinx_meshfree.assembly import assemble_matrix, sparsity
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.integration import (
    cell_areas,
    grid_quadrature,
    integration_operators,
    nodal_weights,
    scni_operators,
    stress_point_quadrature,
)
from dolfinx_meshfree.meshfree import settings_radii
from dolfinx_meshfree.scenes import load_scene, run_scene, split_overrides
from dolfinx_meshfree.spaces import make_space


def errors(scene, method, **over):
    return run_scene(scene, method, {k: str(v) for k, v in over.items()}, None)["errors"]


def patch(name="patch36", method="rkpm", **over):
    scene = load_scene(name)
    p, s = split_overrides(scene, {k: str(v) for k, v in over.items()})
    tm = scene.mesh(p)
    return tm, make_space(method, tm.mesh, s)


# --- linear patch tests (acceptance of issue 4)


@pytest.mark.parametrize("method", ["fem-p1", "fem-p2"])
@pytest.mark.parametrize(
    "case", [("patch36", "regular"), ("patch36", "irregular"), ("patch15", "")]
)
def test_fem_patch(case, method):
    scene, layout = case
    e = errors(scene, method, **({"layout": layout} if layout else {}))
    assert max(e.values()) < 1e-10


@pytest.mark.parametrize("method", ["efgm", "rkpm", "rpim"])
@pytest.mark.parametrize(
    "case", [("patch36", "regular"), ("patch36", "irregular"), ("patch15", "")]
)
@pytest.mark.parametrize("integration", ["vci", "scni"])
def test_meshfree_consistent_integration_passes(integration, case, method):
    scene, layout = case
    over = {"layout": layout} if layout else {}
    dirichlet = "strong" if integration == "vci" and method == "rpim" else "nitsche"
    e = errors(scene, method, integration=integration, dirichlet=dirichlet, **over)
    assert max(e.values()) < 1e-8


@pytest.mark.parametrize("layout", ["regular", "irregular"])
def test_plain_gauss_fails_and_shrinks_with_degree(layout):
    e = [
        errors("patch36", "rkpm", layout=layout, dirichlet="nitsche", quad_degree=q)["e_u"]
        for q in (2, 4, 12)
    ]
    assert e[0] > 1e-3 and e[2] < e[1] < e[0]


@pytest.mark.parametrize("integration", ["grid", "nodal", "stress-points"])
def test_inconsistent_schemes_fail_patch(integration):
    e = errors("patch36", "rkpm", layout="irregular", dirichlet="nitsche", integration=integration)
    assert e["e_u"] > 1e-4


def test_patch5_single_cell_thesis_setting():
    """One 2 x 2 Gauss cell, modified weights, radius 1.2: symmetric layout passes, an
    asymmetric one fails in u_y only (u_x exact by symmetry), FE passes on its triangles."""
    assert max(errors("patch5", "rkpm", interior="0.5,0.5").values()) < 1e-8
    e = errors("patch5", "rkpm", interior="0.5,0.9")
    assert e["e_ux"] < 1e-8 < 1e-2 < e["e_uy"]
    assert max(errors("patch5", "fem-p1", interior="0.75,0.75").values()) < 1e-10
    # a rectangular support adapted to a node moved along y passes to round-off (Tabl. 2.4);
    # the thesis's exact h = (0.5, 1) leaves the corner nodes with 2 neighbours, singular for
    # the nodal matrix our spaces build (the thesis evaluated only the 4 Gauss points)
    for y in ("0.6", "0.9"):
        e = errors(
            "patch5",
            "rkpm",
            interior=f"0.5,{y}",
            support_shape="rectangular",
            radius_axes="0.6,1.1",
            radius=0,
        )
        assert e["e_u"] < 1e-8 and max(e.values()) < 1e-6  # gradients near nodes: ~1e-8


# --- weights and operators


def test_grid_quadrature_covers_domain():
    tm, _ = patch("patch15")
    q = grid_quadrature(tm.mesh, 5, (3,))
    assert q.w.sum() == pytest.approx(4.0) and q.size == 9 * 9
    tm, _ = patch("plate-hole")  # cells cut by the hole: area only approximate
    q = grid_quadrature(tm.mesh, 5)
    assert q.w.sum() == pytest.approx(25 - np.pi / 4, rel=2e-2)


def test_stress_points_integrate_quadratics():
    tm, _ = patch("patch36", layout="irregular")
    q = stress_point_quadrature(tm.mesh)
    x, y = q.x.T
    assert q.w.sum() == pytest.approx(4.0)
    assert np.sum(q.w * x * y) == pytest.approx(4.0)  # int_0^2 int_0^2 xy = 4
    assert np.sum(q.w * x**2) == pytest.approx(16 / 3)


def test_nodal_weights_beissel_belytschko():
    """(2.6): on a regular grid with one radius, corner : edge : interior = 1/4 : 1/2 : 1
    (within the discreteness of the support fractions)."""
    tm, space = patch("patch36", radius=0.5)
    X = space.node_coordinates()
    w = nodal_weights(tm.mesh, X, settings_radii(X, X, space.settings), degree=8)
    assert w.sum() == pytest.approx(4.0)
    corner = np.all(np.isclose(X % 2, 0), axis=1)
    inner = np.all((X > 0.7) & (X < 1.3), axis=1)  # supports entirely inside
    assert w[corner].mean() / w[inner].mean() == pytest.approx(0.25, rel=0.02)


def test_scni_smoothed_gradients_exact_for_linear_fields():
    tm, space = patch("patch36", layout="irregular")
    op = scni_operators(tm.mesh, space)
    _, g = op.interpolate(space.node_coordinates())
    assert np.allclose(g, np.eye(2), atol=1e-12)
    assert op.w.sum() == pytest.approx(cell_areas(tm.mesh).sum())


def test_vci_restores_discrete_divergence_theorem():
    from dolfinx_meshfree.integration import boundary_quadrature

    tm, space = patch("patch36", layout="irregular")
    test, trial, _ = integration_operators("vci", tm.mesh, space, 2)
    bq = boundary_quadrature(tm.mesh, 3)
    bop = space.operators(bq)
    for k in range(2):
        lhs = test.dphi[k].T @ test.w
        rhs = bop.phi.T @ (bq.w * bq.normal[:, k])
        raw = trial.dphi[k].T @ trial.w
        assert np.allclose(lhs, rhs, atol=1e-13) and not np.allclose(raw, rhs, atol=1e-6)


def test_fe_space_rejects_nodal_integration():
    with pytest.raises(InputError):
        run_scene("patch36", "fem-p1", {"integration": "nodal"}, None)


def test_sparsity_pattern_many_shared_points():
    """Node pairs sharing >= 256 points: the int64 pattern keeps them (assembly.sparsity's
    int8 product wraps around); the matrix equals a dense product."""
    tm, space = patch("patch15")
    q = grid_quadrature(tm.mesh, 31, (16,))
    op = space.operators(q)
    a = np.zeros((q.size, 1, 3, 1, 3))
    a[:, 0, 1, 0, 1] = a[:, 0, 2, 0, 2] = 1.0
    K = assemble_matrix(op, op, a, sparsity(op, op)).toarray()
    dense = sum(d.toarray().T @ (q.w[:, None] * d.toarray()) for d in op.dphi)
    assert np.allclose(K, dense, atol=1e-12)


def test_nodal_boundary_weights_2_7():
    """(2.7): boundary weights sum to the edge length; end nodes get about half; a nodal
    cantilever run uses them (and is far less accurate than Gauss)."""
    from dolfinx_meshfree.integration import nodal_boundary_quadrature

    tm, space = patch("patch36", radius=0.5)
    X = space.node_coordinates()
    q = nodal_boundary_quadrature(
        tm.mesh, tm.facets("right"), X, settings_radii(X, X, space.settings)
    )
    assert q.w.sum() == pytest.approx(2.0) and q.size == 6
    ends = np.isclose(q.x[:, 1], 0) | np.isclose(q.x[:, 1], 2)
    middle = np.isclose(q.x[:, 1], 0.8) | np.isclose(q.x[:, 1], 1.2)  # supports inside the edge
    assert q.w[ends].mean() / q.w[middle].mean() == pytest.approx(0.5, rel=0.02)
    assert np.allclose(q.normal, [1, 0])
    nodal = run_scene("cantilever", "rkpm", {"integration": "nodal"}, None)["metrics"]
    gauss = run_scene("cantilever", "rkpm", {}, None)["metrics"]
    assert np.isfinite(nodal["tip_error"]) and nodal["tip_error"] > gauss["tip_error"]
