"""Initial state from an existing stress, and tension handling."""

from dataclasses import replace

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, hujeux_radii, load_hujeux_params


def test_initial_state_from_k0_stress():
    law = load_hujeux_params(hujeux_data_path("hostun"))
    sig0 = np.array([np.diag([-50e3, -50e3, -100e3]), -80e3 * np.eye(3)])
    R = hujeux_radii(law.initial_state(sig0))
    sphi = np.sin(np.radians(law.phi))
    pk, qk = 75e3, 25e3  # planes yz and zx of the K0 point
    F = 1 - law.b * np.log(pk / 1e6)
    assert np.allclose(R["r"][0, :2], qk / (sphi * pk * F))  # on its surface: r = rho
    assert np.isclose(R["r"][0, 2], law.rd_ela)  # plane xy: isotropic -> r_el
    assert np.isclose(R["r"][0, 3], (200e3 / 3) / (law.d * 1e6))
    assert np.allclose(R["r"][1, :3], law.rd_ela) and np.isclose(R["r"][1, 3], 80e3 / 2.5e6)
    assert np.all(R["rc"][:, :3] == law.rd_cyc) and np.all(R["rc"][:, 3] == law.ri_cyc)
    assert np.all(R["eps_v_p"] == 0) and np.all(R["mode"] == 0)
    # the first loading step continues on the surface (plastic at once)
    d_eps = np.zeros((2, 3, 3))
    d_eps[:, 2, 2] = -1e-5
    _, _, st = law.update(sig0, law.initial_state(sig0), d_eps)
    assert st["hujeux"][0, 27] == 1.0  # mechanism 1 active


def test_initial_state_over_consolidation_limit():
    law = load_hujeux_params(hujeux_data_path("hostun"))
    sig0 = -3e6 * np.eye(3)[None]  # |p| > d |pco| = 2.5 MPa
    with pytest.raises(InputError, match="init_pc='harden'"):
        law.initial_state(sig0)
    R = hujeux_radii(replace(law, init_pc="harden").initial_state(sig0))
    pc = law.pco * np.exp(-law.beta * R["eps_v_p"][0])
    assert np.isclose(R["r"][0, 3], 1.0) and np.isclose(law.d * abs(pc), 3e6)
    with pytest.raises(InputError, match="not in compression"):
        law.initial_state(np.zeros((1, 3, 3)))


def test_tension_keeps_planes_compressive():
    law = load_hujeux_params(hujeux_data_path("hostun"))
    sig = -20e3 * np.eye(3)[None]
    st = law.initial_state(sig)
    d_eps = np.zeros((1, 3, 3))
    d_eps[0, 0, 0] = 1e-3  # strong extension in x
    for _ in range(20):
        sig, D, st = law.update(sig, st, d_eps)
        assert np.all(np.isfinite(sig)) and np.all(np.isfinite(D))
    for k in range(3):  # capped at -1e-6 |p_ref| before the drift correction; stays < 0
        i, j = (k + 1) % 3, (k + 2) % 3
        assert 0.5 * (sig[0, i, i] + sig[0, j, j]) < 0.0
    assert st["hujeux"][0, 51] > 0  # the cap (or the cut-off) acted


def test_consolidated_state_starts_inside_every_surface():
    """Core set, K0-like stresses: the harden start returns the stress at t = 0, this one not."""
    law = load_hujeux_params(hujeux_data_path("core"), init_pc="harden")
    sv = np.array([-0.3e6, -1.0e6, -2.5e6])  # vertical stress at three depths [Pa]
    sig0 = np.zeros((3, 3, 3))
    sig0[:, 1, 1], sig0[:, 0, 0], sig0[:, 2, 2] = sv, 0.5 * sv, 0.5 * sv
    zero = np.zeros_like(sig0)
    s_h, _, _ = law.update(sig0, law.initial_state(sig0), zero)
    assert np.abs(s_h - sig0).max() > 1e3  # the plain start is inconsistent here (core: b = 0.9)
    st = law.consolidated_state(sig0)
    s_c, _, _ = law.update(sig0, st, zero)
    assert np.abs(s_c - sig0).max() <= 1e-9 * np.abs(sig0).max()
    R = hujeux_radii(st)
    pc = law.pco * np.exp(-law.beta * R["eps_v_p"])
    assert np.all(np.abs(pc) >= abs(law.pco)) and np.all(R["eps_v_p"] <= 0)  # hardened only
    assert np.allclose(np.abs(pc), law.consolidated_pc(sig0))
    assert np.all(R["r"][:, 3] <= 1.0) and np.all(R["r"][:, :3] <= 0.98 + 1e-12)


def _small_cycle(law, sig0, st, amplitude):
    """Stress after a shear-compression strain cycle 0 -> +a -> -a -> 0 and its plastic trace."""
    de = np.zeros((len(sig0), 3, 3))
    de[:, 0, 1] = de[:, 1, 0] = amplitude
    de[:, 1, 1] = -0.5 * amplitude
    sig, state = sig0, st
    for f in (1.0, -2.0, 1.0):
        sig, _, state = law.update(sig, state, f * de)
    return sig, hujeux_radii(state)["eps_v_p"] - hujeux_radii(st)["eps_v_p"]


@pytest.mark.parametrize("zone", ["core", "rockfill"])
def test_overconsolidated_start_has_an_elastic_range(zone):
    """ocr = 1.3: a 1e-5 strain cycle is elastic (the stress comes back, no plastic strain);
    ocr = 1: the same cycle plastifies (every mechanism starts on its surface)."""
    law = load_hujeux_params(hujeux_data_path(zone), init_pc="harden")
    sv = np.array([-0.3e6, -1.0e6, -2.5e6])
    sig0 = np.zeros((3, 3, 3))
    sig0[:, 1, 1], sig0[:, 0, 0], sig0[:, 2, 2] = sv, 0.6 * sv, 0.6 * sv
    sig0[:, 0, 1] = sig0[:, 1, 0] = 0.1 * sv
    nc, oc = law.consolidated_state(sig0), law.consolidated_state(sig0, ocr=1.3)
    pc_nc = law.pco * np.exp(-law.beta * hujeux_radii(nc)["eps_v_p"])
    pc_oc = law.pco * np.exp(-law.beta * hujeux_radii(oc)["eps_v_p"])
    assert np.allclose(pc_oc, 1.3 * pc_nc, rtol=1e-12)
    assert np.array_equal(hujeux_radii(oc)["r"], hujeux_radii(nc)["r"])  # same surfaces' radii
    s_oc, devp_oc = _small_cycle(law, sig0, oc, 1e-5)
    # back to the start but for the hypoelastic path dependence of K(p), G(p) (~2e-8)
    assert np.abs(s_oc - sig0).max() < 1e-7 * np.abs(sig0).max() and np.all(devp_oc == 0)
    s_nc, devp_nc = _small_cycle(law, sig0, nc, 1e-5)
    assert np.abs(s_nc - sig0).max() > 1e-5 * np.abs(sig0).max() and np.any(devp_nc != 0)


def test_ocr_below_one_is_refused():
    law = load_hujeux_params(hujeux_data_path("core"), init_pc="harden")
    with pytest.raises(InputError, match="ocr=0.9"):
        law.consolidated_state(np.diag([-1e5, -1e5, -1e5])[None], ocr=0.9)


def test_elastic_tangent_is_hooke_at_the_end_pressure():
    """tangent='elastic' gives C(K(p), G(p)) at the end state; 'continuum' is softer there."""
    law = load_hujeux_params(hujeux_data_path("hostun"))
    sig0 = np.diag([-50e3, -50e3, -80e3])[None]
    d_eps = np.zeros((1, 3, 3))
    d_eps[0, 2, 2] = -2e-4  # plastic: mechanisms 1, 2 load
    s_el, D_el, _ = replace(law, tangent="elastic").update(sig0, law.initial_state(sig0), d_eps)
    s_co, D_co, st = law.update(sig0, law.initial_state(sig0), d_eps)
    assert np.array_equal(s_el, s_co) and st["hujeux"][0, 27] == 1.0
    c = (np.trace(s_el[0]) / 3.0 / law.pref) ** law.n
    K, G = law.k * c, law.g * c
    eye = np.eye(3)
    C = (K - 2 * G / 3) * np.einsum("ij,kl->ijkl", eye, eye) + G * (
        np.einsum("ik,jl->ijkl", eye, eye) + np.einsum("il,jk->ijkl", eye, eye)
    )
    assert np.allclose(D_el[0], C, rtol=1e-12, atol=1e-9 * K)
    assert D_co[0, 2, 2, 2, 2] < 0.9 * C[2, 2, 2, 2]
