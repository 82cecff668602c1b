"""RBF kernels (kernels_rbf.py): derivatives, supports, Wendland exponents, definiteness."""

import numpy as np
import pytest
from scipy import integrate, special
from scipy.spatial.distance import cdist

from dolfinx_meshfree.meshfree import MeshfreeSettings
from dolfinx_meshfree.meshfree import kernels as window_kernels
from dolfinx_meshfree.meshfree.kernels_rbf import (
    COMPACT_RBFS,
    RBF_KERNELS,
    get_kernel,
    wendland,
    wendland_c2,
    wendland_l,
)

PARAMS = {
    "mq": [{"c": 0.5, "beta": 1.0}, {"c": 0.2, "beta": 3.0}],
    "imq": [{"c": 0.5, "beta": 1.0}, {"c": 1.0, "beta": 2.0}],
    "gaussian-rbf": [{"b": 2.0}, {"b": 30.0}],
    "tps": [{"beta": 1.0}, {"beta": 2.0}, {"beta": 3.0}, {"beta": 4.0}],
    "wendland-c0": [{"dim": 1}, {"dim": 2}, {"dim": 3}],
    "wendland-c2": [{"dim": 1}, {"dim": 3}],
    "wendland-c4": [{"dim": 1}, {"dim": 3}],
    "wendland-c6": [{"dim": 1}, {"dim": 3}],
    "buhmann": [{}],
}
CASES = [(name, p) for name, ps in PARAMS.items() for p in ps]


@pytest.mark.parametrize(("name", "params"), CASES)
def test_kernel_derivative_matches_central_differences(name, params):
    # avoid the kinks: r = 1 for compact kernels, r = 0 for the cone-like ones
    r = np.concatenate([np.linspace(0.013, 0.97, 60), np.linspace(1.03, 2.5, 20)])
    f = RBF_KERNELS[name]
    _, db = f(r, **params)
    h = 1e-6
    fd = (f(r + h, **params)[0] - f(r - h, **params)[0]) / (2 * h)
    assert np.abs(fd - db).max() <= 1e-6 * max(1.0, np.abs(db).max())


@pytest.mark.parametrize("s", [0, 1, 2, 3])
@pytest.mark.parametrize("l", [1, 2, 3, 4, 6])  # noqa: E741
def test_wendland_identities_1190_1193(s, l):  # noqa: E741
    """dB_{l,s}/dr from (1.190)-(1.193) against finite differences; B(0) = 1, B(1) = 0."""
    r = np.linspace(0.01, 0.99, 50)
    b, db = wendland(r, s, l)
    fd = (wendland(r + 1e-6, s, l)[0] - wendland(r - 1e-6, s, l)[0]) / 2e-6
    assert np.allclose(db, fd, rtol=1e-6, atol=1e-8)
    assert wendland(np.array([0.0]), s, l)[0][0] == pytest.approx(1.0)
    v1, d1 = wendland(np.array([1.0, 1.5]), s, l)
    assert np.all(v1 == 0.0)
    assert np.all(d1[1:] == 0.0)


@pytest.mark.parametrize("name", sorted(COMPACT_RBFS))
def test_compact_rbfs_vanish_outside_support(name):
    b, db = RBF_KERNELS[name](np.array([1.0, 1.2, 7.0]))
    assert np.all(b == 0.0) and np.all(db == 0.0)


def test_wendland_exponent_choice_and_thesis_c2():
    """l = floor(d/2) + s + 1; the thesis's Ch. 2 "Wendland C2" is d = 1: (1 - r)^3 (3r + 1)."""
    assert [wendland_l(1, d) for d in (1, 2, 3)] == [2, 3, 3]
    r = np.linspace(0, 1, 11)
    assert np.allclose(wendland_c2(r, dim=1)[0], (1 - r) ** 3 * (3 * r + 1))
    assert np.allclose(wendland_c2(r, dim=2)[0], (1 - r) ** 4 * (4 * r + 1))


def _hankel_2d(fn, omegas):
    """2D Fourier transform of a radial function on [0, 1]: int_0^1 f(r) J0(w r) r dr."""
    return np.array(
        [
            integrate.quad(lambda r, w=w: fn(r) * special.j0(w * r) * r, 0, 1, limit=400)[0]
            for w in omegas
        ]
    )


def test_thesis_d1_wendland_is_not_positive_definite_in_2d():
    """Why l is chosen from the space dimension: the 2D transform of the thesis's d = 1
    Wendland C2 ((1-r)^3 (3r+1)) takes negative values, that of l = 3 does not."""
    w = np.linspace(0.5, 60, 240)
    thesis = _hankel_2d(lambda r: wendland_c2(np.array(r), dim=1)[0], w)
    ours = _hankel_2d(lambda r: wendland_c2(np.array(r), dim=2)[0], w)
    assert thesis.min() < 0
    assert ours.min() > -1e-12 * ours.max()


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("name", sorted(COMPACT_RBFS | {"imq", "gaussian-rbf"}))
def test_positive_definite_kernel_matrices(d, name):
    rng = np.random.default_rng(d)
    x = rng.random((60, d))
    kern = get_kernel(name, MeshfreeSettings(rbf_b=20.0), dim=d)
    scale = 0.6 if name in COMPACT_RBFS else 0.1  # well separated for the global ones
    b = kern(cdist(x, x) / scale)[0]
    assert np.linalg.eigvalsh(b).min() > 0


def test_settings_bind_shape_parameters():
    s = MeshfreeSettings(rbf_c=0.3, rbf_beta=3.0, rbf_b=5.0, wendland_dim=1)
    r = np.array([0.1, 0.7])
    assert np.allclose(get_kernel("mq", s)(r)[0], (r**2 + 0.09) ** 1.5)
    assert np.allclose(get_kernel("imq", s)(r)[0], (r**2 + 0.09) ** -1.5)
    assert np.allclose(get_kernel("gaussian-rbf", s)(r)[0], np.exp(-5 * r**2))
    assert np.allclose(get_kernel("tps", s)(r)[0], r**3)  # beta = 3: (-1)^2 r^3
    assert np.allclose(get_kernel("wendland-c2", s, dim=3)(r)[0], wendland_c2(r, dim=1)[0])


@pytest.mark.parametrize("name", sorted(RBF_KERNELS))
def test_rbf_kernels_are_in_the_shared_registry(name):
    assert name in window_kernels.KERNELS
    kern = window_kernels.get_kernel(name, MeshfreeSettings(), 2)
    r = np.array([0.25, 0.5])
    assert np.allclose(kern(r)[0], get_kernel(name, MeshfreeSettings(), dim=2)(r)[0])
