"""RPIM, plain CSRBF, MLS/RBF and the multilevel CSRBF (rbf.py)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from meshfree_clouds import cloud, interior_points, reproduction_error
from meshfree_clouds import settings as mf

from dolfinx_meshfree.errors import InputError, SingularMomentError
from dolfinx_meshfree.meshfree import shape_functions
from dolfinx_meshfree.meshfree.api import settings_radii
from dolfinx_meshfree.meshfree.multiscale import multilevel_csrbf_eval, multilevel_csrbf_fit
from dolfinx_meshfree.meshfree.neighbors import find_neighbors
from dolfinx_meshfree.meshfree.rbf import (
    METHODS,
    pascal_exponents,
    rpim_matrix_condition,
)

RBFS = ["wendland-c0", "wendland-c2", "wendland-c4", "wendland-c6", "buhmann", "mq", "imq",
        "gaussian-rbf", "tps"]  # fmt: skip
COMPACT = RBFS[:5]


def rbf_settings(**kw):
    """Test settings: GSRBF shape parameters scaled to the test clouds (spacing 0.08-0.25) to
    keep the local matrices well conditioned (the thesis's c = 0.5, b = 2 suit unit spacing)."""
    kw.setdefault("rbf_b", 20.0)
    kw.setdefault("rbf_c", 0.15)
    return mf(**kw)


def fd_fixed(name, pts, nodes, s, step=1e-6):
    """Central differences with the neighbour lists of ``pts`` frozen: relative error."""
    radii = settings_radii(nodes, pts, s)
    nbr = find_neighbors(nodes, pts, radii)
    fn = METHODS[name]
    _, dphi, _ = fn(pts, nodes, nbr, radii, s)
    err = 0.0
    for j in range(pts.shape[1]):
        e = np.zeros(pts.shape[1])
        e[j] = step
        fd = (fn(pts + e, nodes, nbr, radii, s)[0] - fn(pts - e, nodes, nbr, radii, s)[0]) / (
            2 * step
        )
        err = max(err, np.abs(fd - dphi[..., j]).max())
    return err / np.abs(dphi).max()


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    d=st.sampled_from([1, 2, 3]),
    kind=st.sampled_from(["regular", "irregular"]),
    kernel=st.sampled_from(RBFS),
)
def test_rpim_linear_augmentation_reproduces_linear_fields(seed, d, kind, kernel):
    nodes = cloud(d, seed, kind)
    pts = interior_points(d, seed, margin=0.0)
    e0, e1 = reproduction_error(nodes, pts, rbf_settings(method="rpim", kernel=kernel), 1)
    assert e0 < 1e-10 and e1 < 1e-10


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kernel", ["wendland-c2", "mq", "tps"])
def test_rpim_quadratic_augmentation_reproduces_quadratics(d, kernel):
    nodes = cloud(d, 7, "irregular")
    pts = interior_points(d, 7)
    s = rbf_settings(method="rpim", kernel=kernel, rbf_augment=2, rbf_beta=2.0 if kernel == "tps"
                     else 1.0, support=2.6 if d == 3 else 2.2)  # fmt: skip
    e0, e1 = reproduction_error(nodes, pts, s, 2)
    assert e0 < 1e-10 and e1 < 1e-10


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kernel", RBFS)
def test_rpim_derivatives_match_central_differences(d, kernel):
    nodes = cloud(d, 11, "irregular")
    pts = interior_points(d, 11)
    assert fd_fixed("rpim", pts, nodes, rbf_settings(method="rpim", kernel=kernel)) < 1e-6


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("method", ["csrbf", "mlsrbf"])
@pytest.mark.parametrize("kernel", COMPACT)
def test_csrbf_mlsrbf_derivatives_match_central_differences(d, method, kernel):
    nodes = cloud(d, 13, "irregular")
    pts = interior_points(d, 13)
    assert fd_fixed(method, pts, nodes, rbf_settings(method=method, kernel=kernel)) < 1e-6


@pytest.mark.parametrize("method", ["rpim", "csrbf"])
@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kind", ["regular", "irregular"])
def test_kronecker_delta_at_nodes(method, d, kind):
    nodes = cloud(d, 5, kind)
    s = rbf_settings(method=method, kernel="wendland-c2" if method == "csrbf" else "mq")
    phi = shape_functions(nodes, nodes, s, gradient=False).phi.toarray()
    assert np.abs(phi - np.eye(len(nodes))).max() < 1e-10


@pytest.mark.parametrize("d", [1, 2, 3])
def test_plain_csrbf_is_not_a_partition_of_unity(d):
    """The thesis's 'lower accuracy' of plain CSRBF (L5325): measured, not hidden."""
    nodes = cloud(d, 3, "irregular")
    pts = interior_points(d, 3, n=40)
    sf = shape_functions(nodes, pts, rbf_settings(method="csrbf", kernel="wendland-c2"))
    defect = np.abs(sf.phi.sum(axis=1) - 1.0)
    # sizeable, systematic deficiency (a few % to tens of %) everywhere but at the nodes
    assert 1e-3 < defect.max() < 1.0
    assert np.median(defect) > 1e-4
    # the linear field is not reproduced either
    e0, _ = reproduction_error(nodes, pts, rbf_settings(method="csrbf", kernel="wendland-c2"), 1)
    assert e0 > 1e-3


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    d=st.sampled_from([1, 2, 3]),
    kind=st.sampled_from(["regular", "irregular"]),
    kernel=st.sampled_from(COMPACT),
    order=st.sampled_from([0, 1, 2]),
)
def test_mlsrbf_reproduces_its_basis(seed, d, kind, kernel, order):
    nodes = cloud(d, seed, kind)
    pts = interior_points(d, seed, margin=0.0)
    s = rbf_settings(method="mlsrbf", kernel=kernel, basis_order=order,
                     support=2.6 if d == 3 and order == 2 else 2.2)  # fmt: skip
    e0, e1 = reproduction_error(nodes, pts, s, order)
    assert e0 < 1e-10 and e1 < 1e-10


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kernel", ["wendland-c2", "wendland-c4", "buhmann"])
@pytest.mark.parametrize("shape", ["radial", "rectangular"])
def test_mlsrbf_equals_rkpm_with_the_same_window(d, kernel, shape):
    """Tabl. 1.3: MLS/RBF is RKPM with a CSRBF window."""
    nodes = cloud(d, 17, "irregular")
    pts = interior_points(d, 17)
    a = shape_functions(nodes, pts, rbf_settings(method="mlsrbf", kernel=kernel,
                                                support_shape=shape))  # fmt: skip
    b = shape_functions(nodes, pts, rbf_settings(method="rkpm", kernel=kernel,
                                                support_shape=shape))  # fmt: skip
    assert abs(a.phi - b.phi).max() < 1e-12
    for j in range(d):
        assert abs(a.dphi[j] - b.dphi[j]).max() < 1e-10 * max(1.0, abs(b.dphi[j]).max())


def test_rpim_condition_numbers_are_reported():
    nodes = cloud(2, 1, "irregular")
    pts = interior_points(2, 1)
    s_mq = rbf_settings(method="rpim", kernel="mq", rbf_c=0.5)  # the thesis's c
    c_mq = shape_functions(nodes, pts, s_mq).condition
    c_w = shape_functions(nodes, pts, rbf_settings(method="rpim", kernel="wendland-c2")).condition
    assert np.all(np.isfinite(c_mq)) and np.all(c_mq >= 1)
    assert c_mq.max() > 100 * c_w.max()  # GSRBF matrices are ill-conditioned (L5319-5325)


def test_rpim_collinear_nodes_raise_the_singular_error():
    """Linear augmentation needs non-collinear neighbours: P^T has no full rank."""
    t = np.linspace(0, 1, 9)
    nodes = np.stack([t, t], axis=1)
    pts = np.array([[0.3, 0.3], [0.55, 0.55]])
    s = rbf_settings(method="rpim", kernel="wendland-c2", radius=0.4)
    with pytest.raises(SingularMomentError, match="neighbour"):
        shape_functions(nodes, pts, s)


def test_rbf_methods_reject_window_kernels():
    nodes = cloud(2, 1, "regular")
    with pytest.raises(InputError, match="radial basis"):
        shape_functions(nodes, nodes[:3], rbf_settings(method="rpim", kernel="spline2"))
    with pytest.raises(InputError, match="compactly supported"):
        shape_functions(nodes, nodes[:3], rbf_settings(method="csrbf", kernel="mq"))


def test_pascal_exponents_order():
    assert pascal_exponents(2, 6).tolist() == [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    e3 = pascal_exponents(3, 10)
    assert e3[4:].tolist() == [[2, 0, 0], [1, 1, 0], [1, 0, 1], [0, 2, 0], [0, 1, 1], [0, 0, 2]]


def test_multilevel_csrbf_interpolates_and_improves_with_levels():
    """Tabl. 1.2: nested sets, shrinking supports; exact at the last nodes, error falls."""
    rng = np.random.default_rng(0)
    nodes = rng.random((900, 2))
    u = np.sin(3 * nodes[:, 0]) * np.cos(2 * nodes[:, 1]) + nodes[:, 0] ** 2
    levels = [np.arange(60), np.arange(250), np.arange(900)]
    radii = [0.6, 0.3, 0.15]
    test = rng.uniform(0.1, 0.9, (300, 2))
    exact = np.sin(3 * test[:, 0]) * np.cos(2 * test[:, 1]) + test[:, 0] ** 2
    errs = []
    for k in range(1, 4):
        fit = multilevel_csrbf_fit(nodes, u, levels[:k], radii[:k])
        errs.append(np.abs(multilevel_csrbf_eval(fit, test)[0] - exact).max())
    assert errs[2] < errs[1] < errs[0]
    fit = multilevel_csrbf_fit(nodes, u, levels, radii)
    val, grad = multilevel_csrbf_eval(fit, nodes)
    assert np.abs(val - u).max() < 1e-10
    h = 1e-6
    gx = multilevel_csrbf_eval(fit, test + [h, 0])[0] - multilevel_csrbf_eval(fit, test - [h, 0])[0]
    assert np.allclose(
        gx / (2 * h), multilevel_csrbf_eval(fit, test)[1][:, 0], rtol=1e-6, atol=1e-6
    )
    # a single level with the finest support is much worse than the hierarchy
    single = multilevel_csrbf_fit(nodes, u, [levels[2]], [radii[2]])
    assert np.abs(multilevel_csrbf_eval(single, test)[0] - exact).max() > errs[2]


def test_multilevel_needs_nested_sets():
    nodes = np.random.default_rng(1).random((20, 2))
    with pytest.raises(InputError, match="nested"):
        multilevel_csrbf_fit(nodes, nodes[:, 0], [np.arange(5, 10), np.arange(8)], [0.5, 0.3])


def test_multilevel_mls_variant_improves_with_levels():
    """Tabl. 1.2, MLS line: multilevel quasi-interpolation with MLS/RBF shape functions."""
    rng = np.random.default_rng(2)
    nodes = rng.random((700, 2))
    u = np.sin(3 * nodes[:, 0]) * np.cos(2 * nodes[:, 1])
    levels = [np.arange(80), np.arange(300), np.arange(700)]
    radii = [0.5, 0.28, 0.18]
    test = rng.uniform(0.15, 0.85, (200, 2))
    exact = np.sin(3 * test[:, 0]) * np.cos(2 * test[:, 1])
    errs = []
    for k in range(1, 4):
        fit = multilevel_csrbf_fit(nodes, u, levels[:k], radii[:k], variant="mls")
        errs.append(np.abs(multilevel_csrbf_eval(fit, test)[0] - exact).max())
    assert errs[2] < errs[1] < errs[0]


@pytest.mark.parametrize("d", [1, 2, 3])
def test_full_rpim_matrix_condition_exceeds_the_factorised_one(d):
    """rpim_matrix_condition reports cond(G) (1.171); GSRBF G is worse than CSRBF G."""
    nodes = cloud(d, 9, "irregular")
    pts = interior_points(d, 9)
    out = {}
    for kernel in ("mq", "wendland-c2"):
        s = rbf_settings(method="rpim", kernel=kernel, rbf_c=0.5)
        radii = settings_radii(nodes, pts, s)
        nbr = find_neighbors(nodes, pts, radii)
        out[kernel] = rpim_matrix_condition(pts, nodes, nbr, radii, s)
        assert np.all(np.isfinite(out[kernel])) and np.all(out[kernel] >= 1)
    assert np.median(out["mq"]) > 10 * np.median(out["wendland-c2"])


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("method", ["rpim", "mlsrbf"])
def test_rectangular_supports(d, method):
    nodes = cloud(d, 6, "irregular")
    pts = interior_points(d, 6)
    s = rbf_settings(method=method, kernel="wendland-c2", support_shape="rectangular")
    e0, e1 = reproduction_error(nodes, pts, s, 1)
    assert e0 < 1e-10 and e1 < 1e-10
