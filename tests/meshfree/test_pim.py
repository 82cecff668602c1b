"""PIM (pim.py): reproduction, derivatives, Kronecker property, singular layouts and remedies."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from meshfree_clouds import cloud, interior_points, reproduction_error
from meshfree_clouds import settings as mf

from dolfinx_meshfree.errors import SingularMomentError
from dolfinx_meshfree.meshfree import shape_functions
from dolfinx_meshfree.meshfree.api import settings_radii
from dolfinx_meshfree.meshfree.neighbors import find_neighbors
from dolfinx_meshfree.meshfree.pim import mta_select, pim

GAUSS = 0.5 + np.array([-1.0, 1.0]) / (2 * np.sqrt(3.0))
GP = np.array([[a, b] for a in GAUSS for b in GAUSS])  # P5's 2 x 2 Gauss points on [0, 1]^2
CORNERS = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # P5 without x_i
DIAGONAL = np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]])  # P5 corners + x_i = (0.5, 0.5)


def pim_settings(**kw):
    kw.setdefault("method", "pim")
    kw.setdefault("kernel", "wendland-c2")
    return mf(**kw)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    d=st.sampled_from([1, 2, 3]),
    kind=st.sampled_from(["regular", "irregular"]),
    order=st.sampled_from([1, 2]),
    remedy=st.sampled_from(["mta", "rpim"]),
)
@example(seed=101, d=2, kind="irregular", order=2, remedy="mta")  # gradient 1.24e-10
def test_pim_with_mta_or_rpim_reproduces_the_complete_basis(seed, d, kind, order, remedy):
    """Regular 2D/3D grids make P singular at many points (coplanar / co-linear nearest
    nodes); MTA and the switch to RPIM restore a regular system with full reproduction.

    The gradients carry the round-off of the moment solve (nearly singular P on irregular
    clouds): 1.24e-10 at the example above, so they get 1e-9; a wrong derivative is O(1).
    """
    nodes = cloud(d, seed, kind)
    pts = interior_points(d, seed, margin=0.0)
    s = pim_settings(basis_order=order, pim_remedy=remedy, support=2.6 if d == 3 else 2.2)
    e0, e1 = reproduction_error(nodes, pts, s, order)
    assert e0 < 1e-10 and e1 < 1e-9


@pytest.mark.parametrize("order", [0, 1, 2])
@pytest.mark.parametrize("kind", ["regular", "irregular"])
def test_plain_pim_1d_reproduces(order, kind):
    nodes = cloud(1, 4, kind)
    pts = interior_points(1, 4, n=30, margin=0.0)
    e0, e1 = reproduction_error(nodes, pts, pim_settings(basis_order=order), order)
    assert e0 < 1e-10 and e1 < 1e-10


@pytest.mark.parametrize("d", [1, 2])
def test_pascal_pim_reproduces_linear(d):
    """m = N_xi (1.158): all neighbours, first N_xi Pascal terms (>= 3 terms: linear)."""
    nodes = cloud(d, 1, "irregular")
    pts = interior_points(d, 1)
    s = pim_settings(pim_basis="pascal", support=1.6)
    e0, e1 = reproduction_error(nodes, pts, s, 1)
    assert e0 < 1e-10 and e1 < 1e-10


def _frozen_fd(pts, nodes, s, step=1e-6):
    radii = settings_radii(nodes, pts, s)
    nbr = find_neighbors(nodes, pts, radii)
    # PIM picks the m nearest neighbours: drop points where the m-th and (m+1)-th are tied
    dist = np.sort(
        np.where(nbr.mask, np.linalg.norm(nodes[nbr.safe_index] - pts[:, None], axis=-1), 9), 1
    )
    m = {0: 1, 1: pts.shape[1] + 1, 2: (pts.shape[1] + 1) * (pts.shape[1] + 2) // 2}
    m = m[s.basis_order] if pts.shape[1] < 3 or s.basis_order < 2 else 10
    keep = (
        (dist[:, m] - dist[:, m - 1] > 1e3 * step) if dist.shape[1] > m else np.ones(len(pts), bool)
    )
    pts = pts[keep]
    nbr = find_neighbors(nodes, pts, radii)
    _, dphi, cond = pim(pts, nodes, nbr, radii, s)
    assert np.all(cond < 1e12)
    err = 0.0
    for j in range(pts.shape[1]):
        e = np.zeros(pts.shape[1])
        e[j] = step
        fd = (pim(pts + e, nodes, nbr, radii, s)[0] - pim(pts - e, nodes, nbr, radii, s)[0]) / (
            2 * step
        )
        err = max(err, np.abs(fd - dphi[..., j]).max())
    return err / np.abs(dphi).max()


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("remedy", ["none", "mta", "rpim"])
def test_pim_derivatives_match_central_differences(d, order, remedy):
    nodes = cloud(d, 21, "irregular")
    if remedy == "none":  # jitter the boundary nodes too, so no P is singular
        nodes = nodes + 0.01 * np.random.default_rng(3).standard_normal(nodes.shape)
    pts = interior_points(d, 21, n=20)
    s = pim_settings(basis_order=order, pim_remedy=remedy, support=2.6 if d == 3 else 2.2)
    assert _frozen_fd(pts, nodes, s) < 1e-6


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("order", [1, 2])
def test_pim_is_interpolating(d, order):
    nodes = cloud(d, 2, "irregular")
    s = pim_settings(basis_order=order, pim_remedy="mta")
    phi = shape_functions(nodes, nodes, s, gradient=False).phi.toarray()
    assert np.abs(phi - np.eye(len(nodes))).max() < 1e-10


# ---------------------------------------------------------------- singular layouts, remedies
def _corner_settings(**kw):
    return pim_settings(pim_basis="pascal", radius=2.0, **kw)


def test_pascal_pim_on_the_p5_corners_is_singular():
    """The 4 boundary nodes of P5 seen from its Gauss points: m = N_xi = 4 gives the Pascal
    basis {1, x, y, x^2}, and x^2 = x on both node columns: P is singular (Fig. 1.21 kind)."""
    with pytest.raises(SingularMomentError, match=r"condition inf"):
        shape_functions(CORNERS, GP, _corner_settings())


@pytest.mark.parametrize("remedy", ["rpim", "rotate", "mta"])
def test_remedies_fix_the_p5_corner_layout(remedy):
    sf = shape_functions(CORNERS, GP, _corner_settings(pim_remedy=remedy))
    assert np.all(sf.condition < 1e6)
    e0, e1 = reproduction_error(CORNERS, GP, _corner_settings(pim_remedy=remedy), 1)
    assert e0 < 1e-10 and e1 < 1e-10
    phi = shape_functions(CORNERS, CORNERS, _corner_settings(pim_remedy=remedy)).phi.toarray()
    assert np.abs(phi - np.eye(4)).max() < 1e-10


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_perturbation_gives_a_pu_but_an_order_one_defect(seed):
    """(2.20): P becomes regular and phi a partition of unity, but phi reproduces the basis
    only at the moved nodes.  On an exactly singular layout the defect at the true nodes does
    not vanish with eps (the x^2 coefficient grows like 1/eps) and cond(P) grows like 1/eps:
    the thesis's "very sensitive to eps" (L7547), asserted rather than hidden."""
    defects, conds = [], []
    for eps in (0.1, 0.01):
        s = _corner_settings(pim_remedy="perturb", pim_epsilon=eps, seed=seed)
        sf = shape_functions(CORNERS, GP, s)
        assert np.all(np.isfinite(sf.condition)) and np.all(sf.condition < 1e12)
        assert np.abs(sf.phi.sum(axis=1) - 1).max() < 1e-12
        defects.append(reproduction_error(CORNERS, GP, s, 1)[0])
        conds.append(sf.condition.max())
    assert min(defects) > 0.05 and defects[1] > 0.5 * defects[0]
    assert 3 < conds[1] / conds[0] < 30


def _diagonal_settings(**kw):
    return pim_settings(radius=2.0, **kw)


def test_collinear_p5_nodes_with_a_linear_basis_are_singular():
    with pytest.raises(SingularMomentError):
        shape_functions(DIAGONAL, GP, _diagonal_settings())


def test_rotation_and_linear_rpim_cannot_fix_collinear_nodes():
    """Documented limitations: span{1, x, y} is rotation invariant, and RPIM augmented with
    the linear basis needs P of full column rank."""
    with pytest.raises(SingularMomentError):
        shape_functions(DIAGONAL, GP, _diagonal_settings(pim_remedy="rotate"))
    with pytest.raises(SingularMomentError):
        shape_functions(DIAGONAL, GP, _diagonal_settings(pim_remedy="rpim"))


@pytest.mark.parametrize(
    "remedy, extra",
    [("mta", {}), ("perturb", {}), ("rpim", {"rbf_augment": 0, "pim_basis": "pascal"})],
)
def test_remedies_fix_collinear_nodes(remedy, extra):
    s = _diagonal_settings(pim_remedy=remedy, **extra)
    sf = shape_functions(DIAGONAL, GP, s)
    assert np.all(sf.condition < 1e12)
    assert np.abs(sf.phi.sum(axis=1) - 1).max() < 1e-12
    assert np.abs(np.asarray(sf.dphi[0].sum(axis=1))).max() < 1e-10
    phi = shape_functions(DIAGONAL, DIAGONAL, s, gradient=False).phi.toarray()
    if remedy != "perturb":  # perturbed nodes interpolate at the moved positions
        assert np.abs(phi - np.eye(3)).max() < 1e-10


def test_mta_keeps_the_along_line_field_on_collinear_nodes():
    """MTA drops the y column: 1 and x survive, so u = x is still reproduced."""
    sf = shape_functions(DIAGONAL, GP, _diagonal_settings(pim_remedy="mta"))
    assert np.abs(sf.phi @ DIAGONAL[:, 0] - GP[:, 0]).max() < 1e-12
    assert np.abs(sf.dphi[0] @ DIAGONAL[:, 0] - 1.0).max() < 1e-12


def test_mta_select_on_known_matrices():
    # rows: nodes 1, 2 (x = 0 and 1) twice; columns 1, x, x^2 -> x^2 is dependent
    p = np.array([[[1, 0, 0], [1, 1, 1], [1, 0, 0], [1, 1, 1]]], float)
    rows, cols = mta_select(p, np.ones((1, 4), bool))
    assert cols.tolist() == [[True, True, False]]
    assert rows.sum() == 2 and rows[0, 0] and rows[0, 1]


@pytest.mark.parametrize("remedy", ["rpim", "rotate", "mta", "perturb"])
def test_remedy_derivatives_match_central_differences(remedy):
    """Derivatives of the remedied functions (rotation: through the rotation's Jacobian)."""
    s = _corner_settings(pim_remedy=remedy)
    radii = np.full(4, 2.0)
    pts = GP + np.array([0.013, -0.021])
    nbr = find_neighbors(CORNERS, pts, radii)
    _, dphi, cond = pim(pts, CORNERS, nbr, radii, s)
    assert np.all(cond < 1e12)
    for j in range(2):
        e = np.zeros(2)
        e[j] = 1e-6
        fd = pim(pts + e, CORNERS, nbr, radii, s)[0] - pim(pts - e, CORNERS, nbr, radii, s)[0]
        assert np.abs(fd / 2e-6 - dphi[..., j]).max() < 1e-6 * np.abs(dphi).max()


@pytest.mark.parametrize("remedy", ["perturb", "rotate", "mta", "rpim"])
def test_remedies_do_not_depend_on_batching(remedy):
    """Seeded remedies use per-node directions and per-try angles, not per-batch draws."""
    pts = np.concatenate([GP, GP + 0.05, GP - 0.07])
    a = shape_functions(CORNERS, pts, _corner_settings(pim_remedy=remedy, batch_size=2))
    b = shape_functions(CORNERS, pts, _corner_settings(pim_remedy=remedy, batch_size=1000))
    assert abs(a.phi - b.phi).max() < 1e-14
    assert abs(a.dphi[1] - b.dphi[1]).max() < 1e-12
