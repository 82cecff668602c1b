"""Essential-boundary techniques: each one passes (or fails as it should) a linear patch test."""

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.scenes import load_scene, run_scene, split_overrides
from dolfinx_meshfree.spaces import make_space
from dolfinx_meshfree.spaces.coupled import coupled_space


def errors(scene, method, **over):
    return run_scene(scene, method, {k: str(v) for k, v in over.items()}, None)["errors"]


@pytest.mark.parametrize("technique", ["strong", "lagrange", "nitsche"])
@pytest.mark.parametrize("layout", ["regular", "irregular"])
def test_fem_patch_every_technique(technique, layout):
    e = errors("patch36", "fem-p1", layout=layout, dirichlet=technique)
    assert max(e.values()) < 1e-10


@pytest.mark.parametrize("layout", ["regular", "irregular"])
@pytest.mark.parametrize("technique", ["nitsche", "lagrange", "fe-line", "fe-row"])
@pytest.mark.parametrize("method", ["efgm", "rkpm"])
def test_meshfree_patch_consistent_techniques_with_vci(technique, method, layout):
    """With VCI the only remaining error would come from the BC technique: none is left."""
    e = errors("patch36", method, layout=layout, dirichlet=technique, integration="vci")
    assert max(e.values()) < 1e-8


@pytest.mark.parametrize("technique", ["nitsche", "lagrange", "fe-line", "fe-row"])
def test_same_techniques_fail_with_plain_gauss(technique):
    """...and without VCI the patch test fails: the tests above can fail."""
    e = errors("patch36", "rkpm", layout="irregular", dirichlet=technique, quad_degree=2)
    assert e["e_u"] > 1e-4


@pytest.mark.parametrize("method", ["rkpm", "rpim"])
def test_strong_interpolating_with_vci(method):
    """Strong imposition on an interpolating space: VCI drops the Dirichlet facets from its
    constraint (test functions are taken to vanish there), so the patch test passes."""
    e = errors(
        "patch36",
        method,
        layout="irregular",
        dirichlet="strong",
        integration="vci",
        interpolating="true",
    )
    assert max(e.values()) < 1e-8


def test_strong_interpolating_gauss_is_inconsistent():
    """Interior modified-weight functions do not vanish between boundary nodes: strong
    imposition leaves an O(1) % error that more Gauss points do not remove (patch15)."""
    lo = errors("patch15", "rkpm", quad_degree=11)["e_u"]
    hi = errors("patch15", "rkpm", quad_degree=21)["e_u"]
    assert lo > 1.0 and abs(hi - lo) < 0.1 * lo


def test_penalty_error_falls_like_one_over_alpha():
    e = [
        errors(
            "patch36",
            "rkpm",
            layout="irregular",
            dirichlet="penalty",
            integration="vci",
            nitsche_alpha=a,
        )["e_u"]
        for a in (1e2, 1e4)
    ]
    assert 1e-4 < e[1] < e[0] / 20


@pytest.mark.parametrize("ramp", ["linear", "smooth"])
@pytest.mark.parametrize("exclude", [False, True])
@pytest.mark.parametrize("technique", ["fe-line", "fe-row"])
def test_coupled_shape_functions(technique, exclude, ramp):
    """(1.46)-(1.53): partition of unity, linear reproduction of values and gradients,
    Kronecker property at the Dirichlet nodes, ramp R~ = R^2 (3 - 2R)."""
    scene = load_scene("patch36")
    p, s = split_overrides(scene, {"layout": "irregular"})
    tm = scene.mesh(p)
    space = coupled_space(
        tm,
        make_space("rkpm", tm.mesh, s),
        ["bottom", "right", "top", "left"],
        technique,
        smooth=ramp == "smooth",
        exclude=exclude,
    )
    q = cell_quadrature(tm.mesh, 4)
    op = space.operators(q)
    X = space.node_coordinates()
    u, g = op.interpolate(X)
    assert np.allclose(u, q.x, atol=1e-12)
    assert np.allclose(g, np.eye(2), atol=1e-10)
    assert np.allclose(op.phi.sum(axis=1), 1.0, atol=1e-12)
    N = space.nodal_matrix().toarray()
    fe = np.flatnonzero(space.fe_nodes)
    assert np.allclose(N[fe], np.eye(len(X))[fe], atol=1e-12)
    _, _, R, _ = space.ramp(q)
    smooth = coupled_space(tm, make_space("rkpm", tm.mesh, s), ["bottom"], technique, smooth=False)
    _, _, R1, _ = smooth.ramp(q)
    assert np.all((R >= 0) & (R <= 1)) and np.any(R1 < 1)
    if technique == "fe-row":  # the first row of cells is pure FE
        assert space.fe_nodes.sum() > 20


def test_fe_row_ramp_formula():
    scene = load_scene("patch36")
    p, s = split_overrides(scene, {})
    tm = scene.mesh(p)
    mf = make_space("rkpm", tm.mesh, s)
    lin = coupled_space(tm, mf, ["left"], "fe-line", smooth=False)
    smo = coupled_space(tm, mf, ["left"], "fe-line", smooth=True)
    q = cell_quadrature(tm.mesh, 3)
    _, _, R, dR = lin.ramp(q)
    _, _, Rs, dRs = smo.ramp(q)
    assert np.allclose(Rs, R**2 * (3 - 2 * R))
    assert np.allclose(dRs, (6 * R * (1 - R))[:, None] * dR)
    assert 0 < np.count_nonzero(R < 1) < len(R)


def test_coupling_rejects_fe_space():
    scene = load_scene("patch36")
    with pytest.raises(InputError):
        run_scene("patch36", "fem-p1", {"dirichlet": "fe-line"}, None)
    assert scene.NAME == "patch36"
