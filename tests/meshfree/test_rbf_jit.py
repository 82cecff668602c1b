"""The numba back end of RPIM / plain CSRBF (meshfree/_rbf_jit.py) equals the numpy path."""

import numpy as np
import pytest
from meshfree_clouds import cloud, interior_points, reproduction_error
from meshfree_clouds import settings as mf

from dolfinx_meshfree.errors import SingularMomentError
from dolfinx_meshfree.meshfree import settings_radii, shape_functions
from dolfinx_meshfree.meshfree.kernels_rbf import get_kernel
from dolfinx_meshfree.meshfree.neighbors import find_neighbors
from dolfinx_meshfree.meshfree.rbf import METHODS

pytest.importorskip("numba")

RBFS = ["wendland-c0", "wendland-c2", "wendland-c4", "wendland-c6", "buhmann", "mq", "imq",
        "gaussian-rbf", "tps"]  # fmt: skip
COMPACT = RBFS[:5]


def rbf_settings(**kw):
    """GSRBF shape parameters scaled to the test clouds, as in test_rbf_methods.py."""
    kw.setdefault("rbf_b", 20.0)
    kw.setdefault("rbf_c", 0.15)
    return mf(**kw)


def both(nodes, pts, **kw):
    """(numpy, numba) raw method output (phi, dphi, cond) on the same neighbour lists."""
    s = rbf_settings(backend="numpy", **kw)
    radii = settings_radii(nodes, pts, s)
    nbr = find_neighbors(nodes, pts, radii)
    fn = METHODS[s.method]
    jit = rbf_settings(backend="numba", **kw)
    return fn(pts, nodes, nbr, radii, s), fn(pts, nodes, nbr, radii, jit)


def assert_same(a, b):
    """phi, dphi to ~1e-12 relative (looser only as cond * eps where cond is large); cond too."""
    finite = np.isfinite(a[2])
    assert np.array_equal(finite, np.isfinite(b[2]))
    cmax = a[2][finite].max() if finite.any() else 1.0
    tol = max(1e-12, 4e-15 * cmax)
    for x, y in zip(a[:2], b[:2], strict=True):
        assert np.abs(x - y).max() <= tol * max(1.0, np.abs(x).max())
    assert np.all(np.abs(a[2][finite] - b[2][finite]) <= tol * a[2][finite])


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kind", ["regular", "irregular"])
@pytest.mark.parametrize("kernel", RBFS)
@pytest.mark.parametrize("aug", [0, 1, 2])
def test_rpim_numba_equals_numpy(d, kind, kernel, aug):
    nodes = cloud(d, 31, kind)
    pts = np.concatenate([interior_points(d, 31, n=25, margin=0.0), nodes[:3]])  # and on nodes
    kw = dict(method="rpim", kernel=kernel, rbf_augment=aug, support=2.6 if d == 3 else 2.2)
    assert_same(*both(nodes, pts, **kw))


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kernel", COMPACT)
@pytest.mark.parametrize("shape", ["radial", "rectangular"])
def test_csrbf_numba_equals_numpy(d, kernel, shape):
    nodes = cloud(d, 32, "irregular")
    pts = np.concatenate([interior_points(d, 32, n=25), nodes[:3]])
    assert_same(*both(nodes, pts, method="csrbf", kernel=kernel, support_shape=shape))


OTHER = [{"rbf_beta": 2.0, "kernel": "tps"}, {"rbf_beta": 3.0, "kernel": "mq"},
         {"wendland_dim": 1, "kernel": "wendland-c2"},
         {"support_shape": "rectangular", "kernel": "wendland-c4"}]  # fmt: skip


@pytest.mark.parametrize("kw", OTHER)
def test_rpim_numba_equals_numpy_other_parameters(kw):
    nodes = cloud(2, 33, "irregular")
    pts = interior_points(2, 33, n=30, margin=0.0)
    assert_same(*both(nodes, pts, method="rpim", rbf_augment=2, **kw))


@pytest.mark.parametrize("kernel", RBFS)
def test_compiled_kernels_equal_kernels_rbf(kernel):
    from dolfinx_meshfree.meshfree._rbf_jit import kernel_parameters, rbf_values

    r = np.concatenate([[0.0, 1e-9, 0.5, 1.0, 1.3], np.linspace(0.0, 1.2, 97)])
    for s in (rbf_settings(rbf_beta=1.0), rbf_settings(rbf_beta=2.0), rbf_settings(rbf_beta=3.0)):
        for dim in (1, 2, 3):
            b0, db0 = get_kernel(kernel, s, dim=dim)(r)
            kid, par = kernel_parameters(kernel, s.wendland_dim or dim, s.rbf_c, s.rbf_beta,
                                         s.rbf_b)  # fmt: skip
            b1, db1 = rbf_values(kid, r, par)
            assert np.allclose(b1, b0, rtol=1e-14, atol=1e-15)
            assert np.allclose(db1, db0, rtol=1e-13, atol=1e-14)


def collinear(d, offset):
    """Nodes on a line (2D) or a plane (3D), displaced off it by ``offset``."""
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 1.0, 11)
    if d == 2:
        nodes = np.stack([t, 0.5 * t], axis=1)
        nodes[1::2, 1] += offset
        return nodes, np.array([[0.3, 0.15], [0.55, 0.275], [0.8, 0.4]])
    g = np.stack(np.meshgrid(t[::2], t[::2], indexing="ij"), axis=-1).reshape(-1, 2)
    nodes = np.column_stack([g, 0.3 * g[:, 0] + 0.2 * g[:, 1]])
    nodes[::3, 2] += offset * rng.uniform(0.5, 1.0, nodes[::3].shape[0])
    pts = np.array([[0.3, 0.5, 0.19], [0.7, 0.4, 0.29]])
    return nodes, pts


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("offset", [0.0, 1e-10, 1e-3])
@pytest.mark.parametrize("kernel", ["wendland-c2", "mq"])
def test_near_singular_layouts_give_the_same_decision(d, offset, kernel):
    """Collinear / coplanar nodes make P rank-deficient: the same points fail on both paths."""
    nodes, pts = collinear(d, offset)
    kw = dict(method="rpim", kernel=kernel, radius=0.45)
    a, b = both(nodes, pts, **kw)
    limit = rbf_settings(**kw).max_condition
    with np.errstate(invalid="ignore"):
        assert np.array_equal(a[2] > limit, b[2] > limit)
    if offset == 1e-3:  # well posed: a real comparison
        assert np.all(a[2] < limit)
        assert_same(a, b)
    else:
        assert np.all(a[2] > limit)
    outcomes = []
    for backend in ("numpy", "numba"):
        try:
            shape_functions(nodes, pts, rbf_settings(backend=backend, **kw))
            outcomes.append("ok")
        except SingularMomentError as e:
            outcomes.append(str(e))
    assert outcomes[0].split("condition")[0] == outcomes[1].split("condition")[0]
    assert (outcomes[0] == "ok") == (offset == 1e-3)


def test_too_few_neighbours_and_duplicate_nodes():
    """c < k and an exactly repeated node (singular B): flagged on both paths alike."""
    nodes = cloud(2, 34, "irregular")
    nodes = np.concatenate([nodes, nodes[27:28]])  # a repeated interior node
    pts = np.concatenate([nodes[27:28] + 0.01, interior_points(2, 34, n=5)])
    for kw in (dict(method="csrbf", kernel="wendland-c2"), dict(method="rpim", kernel="imq")):
        a, b = both(nodes, pts, **kw)
        assert np.isinf(a[2][0]) or a[2][0] > 1e12
        assert np.array_equal(a[2] > 1e12, b[2] > 1e12)
    a, b = both(cloud(2, 34, "regular"), np.array([[0.5, 0.5]]), method="rpim",
                kernel="wendland-c2", rbf_augment=2, radius=0.14)  # fmt: skip
    assert np.isinf(a[2]).all() and np.isinf(b[2]).all()  # 4 nodes < 6 quadratic terms


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("kind", ["regular", "irregular"])
@pytest.mark.parametrize("kernel", ["wendland-c2", "buhmann", "mq", "gaussian-rbf", "tps"])
def test_numba_partition_of_unity_and_linear_reproduction(d, kind, kernel):
    nodes = cloud(d, 35, kind)
    pts = interior_points(d, 35, n=30, margin=0.0)
    s = rbf_settings(method="rpim", kernel=kernel, backend="numba")
    sf = shape_functions(nodes, pts, s)
    assert np.abs(sf.phi.sum(axis=1) - 1.0).max() < 1e-12
    for j in range(d):
        assert np.abs(sf.dphi[j].sum(axis=1)).max() < 1e-10
    e0, e1 = reproduction_error(nodes, pts, s, 1)
    assert e0 < 1e-12 and e1 < 1e-10


def test_backend_selects_the_path(monkeypatch):
    """backend=numpy never enters the compiled kernel; auto and numba do."""
    from dolfinx_meshfree.meshfree import _rbf_jit

    calls = []
    real = _rbf_jit.rpim_core
    monkeypatch.setattr(_rbf_jit, "rpim_core", lambda *a: calls.append(1) or real(*a))
    nodes, pts = cloud(2, 36, "irregular"), interior_points(2, 36)
    for backend, expect in (("numpy", 0), ("auto", 1), ("numba", 2)):
        shape_functions(nodes, pts, rbf_settings(method="rpim", kernel="wendland-c2",
                                                 backend=backend))  # fmt: skip
        assert len(calls) == expect
