"""Singular moment matrices raise SingularMomentError (or are fixed by auto_enlarge)."""

import numpy as np
import pytest
from meshfree_clouds import cloud
from meshfree_clouds import settings as mf

from dolfinx_meshfree.errors import InputError, SingularMomentError
from dolfinx_meshfree.meshfree import MeshfreeSettings, shape_functions


@pytest.mark.parametrize("method", ["efgm", "dem", "rkpm", "mlsrk", "rki", "hpclouds"])
@pytest.mark.parametrize("derivatives", ["full", "fast"])
def test_collinear_nodes_linear_2d_basis_raise(method, derivatives):
    t = np.linspace(0.0, 1.0, 9)
    nodes = np.stack([t, 0.5 * t + 0.1], axis=1)  # on a line
    pts = np.array([[0.31, 0.255], [0.5, 0.35]])
    s = mf(method=method, basis_order=1, derivatives=derivatives)
    with pytest.raises(SingularMomentError, match=r"point 0 at \[0\.31"):
        shape_functions(nodes, pts, s)


def test_message_names_neighbours_and_fix():
    t = np.linspace(0.0, 1.0, 9)
    nodes = np.stack([t, np.zeros_like(t)], axis=1)
    with pytest.raises(SingularMomentError) as err:
        shape_functions(nodes, np.array([[0.5, 0.0]]), mf(method="efgm"))
    msg = str(err.value)
    assert "neighbour" in msg and "support" in msg and "auto_enlarge" in msg


def test_too_few_neighbours_raise_and_auto_enlarge_fixes():
    nodes = cloud(2, 51, "irregular")
    pts = np.random.default_rng(1).random((40, 2))
    tight = MeshfreeSettings(method="efgm", basis_order=2, support=1.0, support_k=1)
    with pytest.raises(SingularMomentError):
        shape_functions(nodes, pts, tight)
    sf = shape_functions(nodes, pts, MeshfreeSettings(**{**tight.__dict__, "auto_enlarge": True}))
    assert np.all(sf.condition < 1e12)
    assert np.allclose(sf.phi.sum(axis=1), 1.0)


def test_uncovered_point_raises_for_shepard():
    nodes = cloud(1, 52, "regular")
    with pytest.raises(SingularMomentError, match="0 neighbour"):
        shape_functions(nodes, np.array([[5.0]]), mf(method="shepard"))


def test_nearest_mode_covers_every_point():
    nodes = cloud(2, 53, "irregular")
    pts = np.random.default_rng(2).random((100, 2))
    s = MeshfreeSettings(method="efgm", support=0.5, neighbor_mode="nearest")
    sf = shape_functions(nodes, pts, s)
    assert np.all(sf.neighbor_count >= 5)


@pytest.mark.parametrize(
    "key,value",
    [
        ("method", "fem-p1"),
        ("kernel", "gaussian"),
        ("support", -1.0),
        ("basis_order", 3),
        ("derivatives", "lu"),
        ("support_shape", "elliptic"),
        ("batch_size", 0),
        ("backend", "cuda"),
        ("rki_primitive", "fem"),
        ("sph_volume", "voronoi"),
    ],
)
def test_check_names_bad_value(key, value):
    with pytest.raises(InputError, match=key):
        MeshfreeSettings(**{key: value}).check()


def test_global_rbf_is_not_a_window():
    nodes = cloud(1, 54, "regular")
    with pytest.raises(InputError, match="compact support"):
        shape_functions(nodes, nodes, mf(method="efgm", kernel="mq"))
