import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dolfinx_meshfree.meshfree.neighbors import (
    enlarge_to_cover,
    find_neighbors,
    node_spacing,
    radius_classes,
    support_radii,
)


def brute(nodes, points, radii):
    delta = points[:, None, :] - nodes[None]
    if radii.ndim == 1:
        return np.linalg.norm(delta, axis=-1) < radii[None]
    return np.all(np.abs(delta) < radii[None], axis=-1)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), d=st.sampled_from([1, 2, 3]), rect=st.booleans())
def test_find_neighbors_matches_brute_force(seed, d, rect):
    rng = np.random.default_rng(seed)
    nodes = rng.random((60, d))
    points = rng.random((25, d))
    radii = 0.1 + 0.3 * rng.random((60, d) if rect else 60)
    radii[:10] *= 3.0  # a few large supports: two radius classes
    for nbr in (
        find_neighbors(nodes, points, radii),
        find_neighbors(nodes, points, radii, classes=radius_classes(nodes, radii)),
    ):
        dense = np.zeros((25, 60), bool)
        q, s = np.nonzero(nbr.mask)
        dense[q, nbr.index[q, s]] = True
        assert np.array_equal(dense, brute(nodes, points, radii))
        assert np.all(nbr.index[~nbr.mask] == -1)
        assert np.array_equal(nbr.count, dense.sum(1))
    assert len(radius_classes(nodes, radii)) == 2


def test_node_spacing_regular_grid():
    g = np.linspace(0, 1, 11)
    nodes = np.stack(np.meshgrid(g, g * 3, indexing="ij"), -1).reshape(-1, 2)
    c = node_spacing(nodes, 1)
    assert np.allclose(c, 0.1)
    cax = node_spacing(nodes, 3, per_axis=True)  # anisotropic grid: hx = 0.1, hy = 0.3
    inner = (nodes[:, 0] > 0.05) & (nodes[:, 0] < 0.95)
    assert np.allclose(cax[inner, 0], 0.1) and np.allclose(cax[:, 1], 0.3)


def test_support_radii_modes():
    nodes = np.linspace(0, 1, 11)[:, None]
    assert np.allclose(support_radii(nodes, support=2.0, k=2), [0.4] + [0.2] * 9 + [0.4])
    assert np.allclose(support_radii(nodes, support=2.0, k=2, radius=0.33), 0.33)
    r = support_radii(nodes, support=1.0, k=1, shape="rectangular", radius_axes=(0.25,))
    assert r.shape == (11, 1) and np.allclose(r, 0.25)


@pytest.mark.parametrize("rect", [False, True])
def test_enlarge_to_cover_gives_count_neighbours(rect):
    rng = np.random.default_rng(3)
    nodes = rng.random((80, 2))
    points = rng.random((200, 2))
    radii = np.full((80, 2) if rect else 80, 1e-3)
    new = enlarge_to_cover(nodes, points, radii, 6)
    assert np.all(find_neighbors(nodes, points, new).count >= 6)
    assert np.all(new >= radii)
