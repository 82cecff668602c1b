"""Dispatcher: batching, CSR layout, diagnostics, settings from strings."""

import dataclasses
import typing

import numpy as np
import pytest
import scipy.sparse as sp
from meshfree_clouds import cloud, interior_points
from meshfree_clouds import settings as mf

from dolfinx_meshfree.meshfree import METHODS, MeshfreeSettings, ShapeFunctions, shape_functions
from dolfinx_meshfree.meshfree.api import REGISTRY
from dolfinx_meshfree.params import apply_overrides, parse_value


def test_method_names_contract():
    assert METHODS == (
        "shepard",
        "dem",
        "efgm",
        "hpclouds",
        "sph",
        "rkpm",
        "mlsrk",
        "rki",
        "cpum",
        "pim",
        "rpim",
        "mlsrbf",
        "csrbf",
    )
    assert {"shepard", "dem", "efgm", "hpclouds", "sph", "rkpm", "mlsrk", "rki"} <= set(REGISTRY)


@pytest.mark.parametrize("method", ["efgm", "rkpm", "sph", "rki", "hpclouds", "shepard"])
def test_batches_do_not_change_the_result(method):
    nodes = cloud(2, 81, "irregular")
    pts = interior_points(2, 81, n=57)
    a = shape_functions(nodes, pts, mf(method=method, batch_size=10_000))
    b = shape_functions(nodes, pts, mf(method=method, batch_size=7))
    assert isinstance(a, ShapeFunctions) and isinstance(a.phi, sp.csr_array)
    assert a.phi.shape == (57, a.ndof) and len(a.dphi) == 2
    for x, y in zip([a.phi, *a.dphi], [b.phi, *b.dphi], strict=True):
        assert abs(x - y).max() < 1e-14
    assert np.array_equal(a.neighbor_count, b.neighbor_count)
    assert np.array_equal(np.isnan(a.condition), np.isnan(b.condition))


def test_gradient_false_and_diagnostics():
    nodes = cloud(3, 82, "irregular")
    pts = interior_points(3, 82)
    sf = shape_functions(nodes, pts, mf(method="efgm", support=2.6), gradient=False)
    assert sf.dphi == () and sf.ndof == len(nodes)
    assert np.array_equal(sf.neighbor_count, np.diff(sf.phi.indptr))
    assert np.all((sf.condition >= 1) & (sf.condition < 1e6))
    assert np.all(np.isnan(shape_functions(nodes, pts, mf(method="sph", support=2.6)).condition))


def test_one_dimensional_input_shapes():
    nodes = np.linspace(0, 1, 11)
    sf = shape_functions(nodes, np.array([0.25, 0.5]), mf(method="rkpm"))
    assert sf.phi.shape == (2, 11)


def test_every_field_is_settable_from_a_string():
    hints = typing.get_type_hints(MeshfreeSettings)
    sample = {int: "2", float: "1.5", bool: "true", str: "efgm"}
    for f in dataclasses.fields(MeshfreeSettings):
        ann = hints[f.name]
        origin = typing.get_origin(ann)
        if origin is typing.Literal:
            text = typing.get_args(ann)[0]
        elif origin is tuple:
            text = "0.5,0.25"
        else:
            text = sample[ann]
        parse_value(text, ann, f.name)  # must not raise
    s = apply_overrides(
        MeshfreeSettings(), {"method": "efgm", "support": "1.5", "interpolating": "true"}
    )
    assert s.method == "efgm" and s.support == 1.5 and s.interpolating is True


def test_csr_arrays_are_canonical_and_independent():
    nodes = cloud(2, 83, "irregular")
    pts = interior_points(2, 83, n=30)
    sf = shape_functions(nodes, pts, mf(method="rkpm"))
    ref = [a.toarray() for a in (sf.phi, *sf.dphi)]
    for a in (sf.phi, *sf.dphi):
        assert a.indices is not sf.phi.indices or a is sf.phi
        b = a.copy()
        b.has_sorted_indices = False
        b.sort_indices()
        assert np.array_equal(b.indices, a.indices)  # already sorted within rows
    sf.phi.data[:] = 0.0
    sf.phi.eliminate_zeros()  # in place on phi only
    assert all(np.array_equal(a.toarray(), r) for a, r in zip(sf.dphi, ref[1:], strict=True))


def test_given_radii_reproduce_the_serial_supports_on_a_subset():
    """MPI use: radii from the global node set, passed with a local subset of nodes."""
    from dolfinx_meshfree.meshfree import settings_radii

    nodes = cloud(2, 84, "irregular")
    pts = np.array([[0.2, 0.3], [0.25, 0.21]])
    s = mf(method="rkpm")
    full = shape_functions(nodes, pts, s).phi.toarray()
    radii = settings_radii(nodes, pts, s)
    keep = np.flatnonzero(np.linalg.norm(nodes - [0.22, 0.25], axis=1) < 0.6)  # "owned + ghost"
    part = shape_functions(nodes[keep], pts, s, radii=radii[keep]).phi.toarray()
    assert np.allclose(part, full[:, keep], atol=1e-14)
    with pytest.raises(Exception, match="radii must be positive"):
        shape_functions(nodes, pts, s, radii=radii[:3])
