import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials import DruckerPrager, drucker_prager_cone

EYE = np.eye(3)


def _dev_dir():
    N = np.array([[1.0, 0.3, 0.0], [0.3, -0.4, 0.2], [0.0, 0.2, -0.6]])
    N -= np.trace(N) / 3 * EYE
    return N / np.linalg.norm(N)


def _on_surface(law, p0, N):
    """Stress with mean p0 and deviatoric part along N, exactly on the yield cone."""
    eta, xi, _ = law.coefficients
    sqrt_j2 = xi * law.c - eta * p0
    return p0 * EYE + np.sqrt(2.0) * sqrt_j2 * N


@pytest.mark.parametrize("psi", [None, 10.0])
@pytest.mark.parametrize("matching", ["plane-strain", "compression"])
def test_radial_path_exact(psi, matching):
    """From a point on the cone, a radial strain increment a N + b EYE has a linear exact rate."""
    law = DruckerPrager(E=30e6, nu=0.3, phi=30.0, c=10e3, psi=psi, matching=matching)
    eta, xi, eta_bar = law.coefficients
    G = law.E / (2 * (1 + law.nu))
    K = law.E / (3 * (1 - 2 * law.nu))
    N = _dev_dir()
    p0 = -100e3
    sig0 = _on_surface(law, p0, N)[None]
    a, b = 2e-3, -1e-4  # deviatoric and volumetric parts (||dev d_eps|| = a, tr = 3b)
    d_eps = (a * N + b * EYE)[None]
    # exact solution of the rate problem: dgamma = (sqrt2 G a + eta K 3b) / (G + K eta eta_bar)
    dgamma = (np.sqrt(2) * G * a + eta * K * 3 * b) / (G + K * eta * eta_bar)
    p_exact = p0 + K * 3 * b - K * eta_bar * dgamma
    sqrt_j2_exact = xi * law.c - eta * p_exact
    sig_exact = p_exact * EYE + np.sqrt(2) * sqrt_j2_exact * N
    state = law.initial_state(sig0)
    sigma, _, new = law.update(sig0, state, d_eps)
    assert np.allclose(sigma[0], sig_exact, rtol=0, atol=1e-9 * abs(p0))
    # the same path in 100 steps gives the same answer (radial: the map is exact)
    s, st = sig0, state
    for _ in range(100):
        s, _, st = law.update(s, st, d_eps / 100)
    assert np.allclose(s[0], sig_exact, rtol=0, atol=1e-8 * abs(p0))
    assert abs(law.yield_function(sigma)[0]) < 1e-8 * abs(p0)
    assert np.isclose(new["gamma"][0], dgamma, rtol=1e-9)


@pytest.mark.parametrize("psi", [None, 0.0, 15.0])
@pytest.mark.parametrize("case", ["elastic", "cone", "apex"])
def test_consistent_tangent_matches_finite_differences(psi, case):
    law = DruckerPrager(E=20e6, nu=0.25, phi=33.0, c=5e3, psi=psi)
    N = _dev_dir()
    p0 = -80e3
    eta, xi, _ = law.coefficients
    sig0 = (p0 * EYE + 0.3 * np.sqrt(2) * (xi * law.c - eta * p0) * N)[None]
    rng = np.random.default_rng(1)
    B = rng.normal(size=(3, 3))
    B = 0.5 * (B + B.T)
    if case == "elastic":
        d_eps = 1e-6 * B
    elif case == "cone":
        d_eps = 3e-3 * N + 2e-4 * B
    else:
        d_eps = 0.05 * EYE + 1e-4 * B  # strong volumetric extension -> apex
    d_eps = d_eps[None]
    state = law.initial_state(sig0)
    sigma, D, _ = law.update(sig0, state, d_eps)
    h = 1e-7 * max(np.abs(d_eps).max(), 1e-4)
    D_fd = np.zeros((3, 3, 3, 3))
    for k in range(3):
        for m in range(3):
            E = np.zeros((3, 3))
            E[k, m] += 0.5
            E[m, k] += 0.5
            sp, _, _ = law.update(sig0, state, d_eps + h * E[None])
            sm, _, _ = law.update(sig0, state, d_eps - h * E[None])
            D_fd[:, :, k, m] = (sp[0] - sm[0]) / (2 * h)
    Dsym = 0.5 * (D[0] + D[0].transpose(0, 1, 3, 2))  # d sigma / d (symmetric) d_eps
    scale = np.abs(law.C).max()
    assert np.abs(Dsym - D_fd).max() <= 1e-6 * scale
    if case == "apex":
        assert np.allclose(sigma[0], law.coefficients[1] * law.c / law.coefficients[0] * EYE)


def test_apex_return():
    law = DruckerPrager(E=10e6, nu=0.3, phi=30.0, c=20e3)
    eta, xi, _ = law.coefficients
    sig0 = np.zeros((1, 3, 3))
    d_eps = (0.02 * EYE + 1e-4 * _dev_dir())[None]
    sigma, D, st = law.update(sig0, law.initial_state(sig0), d_eps)
    assert np.allclose(sigma[0], xi * law.c / eta * EYE, atol=1e-9)
    assert np.all(D == 0.0)
    assert st["gamma"][0] > 0


def test_non_associated_plastic_flow_direction():
    """Plastic strain: tr(d eps_p) = eta_bar * dgamma, ||dev d eps_p|| = dgamma / sqrt 2."""
    law = DruckerPrager(E=30e6, nu=0.3, phi=35.0, c=0.0, psi=5.0)
    eta, xi, eta_bar = law.coefficients
    assert eta_bar < eta
    N = _dev_dir()
    sig0 = _on_surface(law, -100e3, N)[None]
    st0 = law.initial_state(sig0)
    sigma, D, st = law.update(sig0, st0, (4e-3 * N)[None])
    dep = st["eps_p"][0]
    dg = st["gamma"][0]
    assert np.isclose(np.trace(dep), eta_bar * dg, rtol=1e-9)
    dev = dep - np.trace(dep) / 3 * EYE
    assert np.isclose(np.linalg.norm(dev), dg / np.sqrt(2), rtol=1e-9)
    # non-associated tangent is not major-symmetric
    Dm = D[0].reshape(9, 9)
    assert np.abs(Dm - Dm.T).max() > 1e-3 * np.abs(Dm).max()


def test_cone_matching_formulas():
    eta, xi = drucker_prager_cone(30.0, "compression")
    s = np.sin(np.radians(30))
    assert np.isclose(eta, 6 * s / (np.sqrt(3) * (3 - s)))
    eta, xi = drucker_prager_cone(30.0, "plane-strain")
    t = np.tan(np.radians(30))
    assert np.isclose(eta, 3 * t / np.sqrt(9 + 12 * t * t))
    assert np.isclose(xi, 3 / np.sqrt(9 + 12 * t * t))


@pytest.mark.parametrize(
    "kw, word",
    [
        (dict(E=-1.0, nu=0.3, phi=30.0), "E"),
        (dict(E=1e6, nu=0.3, phi=95.0), "phi"),
        (dict(E=1e6, nu=0.3, phi=30.0, psi=40.0), "psi"),
        (dict(E=1e6, nu=0.3, phi=0.0, c=0.0), "c="),
        (dict(E=1e6, nu=0.3, phi=30.0, matching="outer"), "matching"),
    ],
)
def test_bad_parameters(kw, word):
    with pytest.raises(InputError, match=word):
        DruckerPrager(**kw)
