"""C-PUM (cpum.py): reproduction, derivatives, Kronecker property, closed forms, stars."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from meshfree_clouds import cloud, interior_points, reproduction_error
from meshfree_clouds import settings as mf

from dolfinx_meshfree.errors import InputError, SingularMomentError
from dolfinx_meshfree.meshfree import shape_functions
from dolfinx_meshfree.meshfree.api import settings_radii
from dolfinx_meshfree.meshfree.cpum import cpum, modified_shepard, star_coefficients
from dolfinx_meshfree.meshfree.neighbors import find_neighbors


def cpum_settings(order=1, **kw):
    """Supports that give every star m - 1 independent nodes (see cpum.py)."""
    kw.setdefault("support", 2.6 if order == 1 else 4.0)
    kw.setdefault("cpum_ratio", 0.4 if order == 1 else 0.3)
    return mf(method="cpum", basis_order=order, **kw)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    d=st.sampled_from([1, 2, 3]),
    kind=st.sampled_from(["regular", "irregular"]),
    order=st.sampled_from([1, 2]),
    alpha=st.sampled_from(["thesis", "minnorm"]),
    kernel=st.sampled_from(["spline2", "quartic", "wendland-c2"]),
)
def test_cpum_reproduces_the_complete_basis(seed, d, kind, order, alpha, kernel):
    nodes = cloud(d, seed, kind)
    pts = interior_points(d, seed, margin=0.0)
    s = cpum_settings(order, cpum_alpha=alpha, kernel=kernel)
    e0, e1 = reproduction_error(nodes, pts, s, order)
    assert e0 < 1e-10 and e1 < 1e-10


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kind", ["regular", "irregular"])
def test_krysl_belytschko_pair_scaling_reproduces_linear(d, kind):
    s = cpum_settings(1, cpum_scale="pair")
    nodes = cloud(d, 8, kind)
    e0, e1 = reproduction_error(nodes, interior_points(d, 8), s, 1)
    assert e0 < 1e-10 and e1 < 1e-10


def test_pair_scaling_is_refused_above_linear():
    with pytest.raises(InputError, match="pair"):
        shape_functions(cloud(2, 0), interior_points(2, 0), cpum_settings(2, cpum_scale="pair"))


def _star_defect(nodes, coef):
    """max_I |sum_J C_J^(I)(x) q(x_J) - q(x)| for q = ((x - x_I)_1)^2 at x = x_I + y."""
    y = np.array([0.05, -0.03])
    yy = y / coef.scale[..., None]
    p = np.stack([yy[..., 0], yy[..., 1], yy[..., 0] ** 2, yy[..., 0] * yy[..., 1],
                  yy[..., 1] ** 2], -1)  # fmt: skip
    c = np.einsum("nti,nti->nt", coef.alpha, p) * (coef.star >= 0)
    xs = nodes[np.where(coef.star >= 0, coef.star, 0)]
    q = (xs[..., 0] - nodes[coef.nodes][:, None, 0]) ** 2
    return np.abs(np.einsum("nt,nt->n", c, q) - y[0] ** 2).max()


def test_per_pair_scales_break_quadratic_reproduction():
    """The digest's pitfall 11: with h_J = |x_J - x_I| (1.145) at order 2 the conditions
    (1.150) mix scales and V_I stops reproducing quadratics; one scale per star is exact.
    (This is why cpum_scale='pair' is refused above the linear basis.)"""
    nodes = cloud(2, 3, "irregular")
    which = np.arange(len(nodes))
    hmin = np.full(len(nodes), 4.0 / 7)
    good = star_coefficients(nodes, which, 0.3 * hmin, hmin, 2, "thesis", "star")
    bad = star_coefficients(nodes, which, 0.3 * hmin, hmin, 2, "thesis", "pair")
    assert np.all(np.isfinite(good.cond)) and np.all(np.isfinite(bad.cond))
    assert _star_defect(nodes, good) < 1e-12
    assert _star_defect(nodes, bad) > 1e-6


@pytest.mark.parametrize(
    "d, order, kernel",
    [(d, o, "spline2") for d in (1, 2, 3) for o in (1, 2)]
    + [(2, 1, k) for k in ("quartic", "spline1", "sinusoidal", "wendland-c2", "wendland-c4")],
)
def test_cpum_derivatives_match_central_differences(d, order, kernel):
    nodes = cloud(d, 31, "irregular")
    pts = interior_points(d, 31, n=15)
    s = cpum_settings(order, kernel=kernel)
    radii = settings_radii(nodes, pts, s)
    nbr = find_neighbors(nodes, pts, radii)
    _, dphi, cond = cpum(pts, nodes, nbr, radii, s)
    assert np.all(np.isfinite(cond))
    err = 0.0
    for j in range(d):
        e = np.zeros(d)
        e[j] = 1e-6
        fd = (
            cpum(pts + e, nodes, nbr, radii, s)[0] - cpum(pts - e, nodes, nbr, radii, s)[0]
        ) / 2e-6
        err = max(err, np.abs(fd - dphi[..., j]).max())
    assert err / np.abs(dphi).max() < 1e-6


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("kind", ["regular", "irregular"])
def test_cpum_is_interpolating(d, order, kind):
    nodes = cloud(d, 4, kind)
    phi = shape_functions(nodes, nodes, cpum_settings(order), gradient=False).phi.toarray()
    assert np.abs(phi - np.eye(len(nodes))).max() < 1e-10


def test_modified_shepard_closed_form_1_44():
    """W~_I = W_I / [W_I + (1 - W_I) sum_{J != I} W_J / (1 - W_J)] (1.44)."""
    rng = np.random.default_rng(0)
    w = rng.uniform(0.05, 0.95, (5, 6))
    wt, _ = modified_shepard(w, np.zeros(w.shape + (2,)))
    a = w / (1 - w)
    closed = w / (w + (1 - w) * (a.sum(axis=1, keepdims=True) - a))
    assert np.allclose(wt, closed) and np.allclose(wt.sum(axis=1), 1.0)
    w[0, 2] = 1.0  # at node 2
    wt, _ = modified_shepard(w, np.zeros(w.shape + (2,)))
    assert np.allclose(wt[0], np.eye(6)[2])


def test_degenerate_stars_raise_the_singular_error():
    """Collinear nodes: no star has 2 independent directions for the linear 2D basis."""
    t = np.linspace(0.0, 1.0, 11)
    nodes = np.stack([t, 2 * t], axis=1)
    with pytest.raises(SingularMomentError):
        shape_functions(nodes, nodes[3:5] + [0.01, 0.0], cpum_settings(1))


def test_uncovered_points_are_reported():
    """A point that no Shepard window reaches cannot be a partition of unity."""
    nodes = cloud(2, 0, "regular")
    s = cpum_settings(1, cpum_ratio=0.05)
    with pytest.raises(SingularMomentError):
        shape_functions(nodes, np.array([[0.5, 0.5]]), s)  # midway between grid nodes


@pytest.mark.parametrize("ratio", [0.0, 1.0, 1.5])
def test_cpum_ratio_is_validated(ratio):
    with pytest.raises(InputError, match="cpum_ratio"):
        shape_functions(cloud(2, 0), interior_points(2, 0), cpum_settings(1, cpum_ratio=ratio))
