"""Seismic input: loader errors, the synthetic INCM stand-in, response spectra."""

from importlib import resources

import numpy as np
import pytest

from dolfinx_meshfree import seismic
from dolfinx_meshfree.errors import InputError

G = seismic.G


@pytest.fixture(scope="module")
def shipped():
    return seismic.shipped_record()


def test_shipped_record_statistics(shipped):
    r = shipped
    assert r.t.size == 1001 and r.dt == pytest.approx(0.02, abs=1e-12)
    assert r.duration == pytest.approx(20.0, abs=1e-12)
    assert r.pga / G == pytest.approx(0.1, abs=1e-6)
    v, d = seismic.integrate(r)
    # baseline correction: exact to round-off in the generator; the file rounds a to 10
    # significant digits, so allow 1e-9 m/s and 1e-9 m at t = 20 s
    assert abs(v[-1]) < 1e-9 and abs(d[-1]) < 1e-9
    assert np.abs(v).max() > 1e-3  # the check is not vacuous
    f, amp = seismic.fourier_spectrum(r.a, r.dt)
    assert 1.8 <= seismic.peak_frequency(f, amp, smooth_hz=0.5) <= 2.8
    periods = np.logspace(-2, 1, 300)
    psa = seismic.response_spectrum(r.a, r.dt, periods)
    assert 1.8 <= seismic.peak_frequency(1 / periods, psa) <= 2.8
    assert psa[0] == pytest.approx(r.pga, rel=0.02)  # PSA(T -> 0) -> PGA


def test_generator_baseline_exact():
    r = seismic.synthetic_infiernillo(1979)
    v, d = seismic.integrate(r)
    assert abs(v[-1]) < 1e-12 and abs(d[-1]) < 1e-12  # stated tolerance 1e-10
    assert np.max(np.abs(r.a)) / G == pytest.approx(0.1, rel=1e-12)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_other_seeds_peak_near_2_3_hz(seed):
    r = seismic.synthetic_infiernillo(seed)
    periods = np.logspace(-1.5, 0.5, 120)
    psa = seismic.response_spectrum(r.a, r.dt, periods)
    assert 1.8 <= seismic.peak_frequency(1 / periods, psa) <= 2.8
    assert seismic.synthetic_infiernillo(seed).a.tobytes() == r.a.tobytes()  # seeded


def test_shipped_csv_regenerates_bit_for_bit(tmp_path):
    path = seismic.write_synthetic_csv(tmp_path / "x.csv", seed=1979)
    shipped = resources.files("dolfinx_meshfree") / "data" / "infiernillo_synthetic_1979.csv"
    assert path.read_bytes() == shipped.read_bytes()


def test_plot_record(tmp_path, shipped):
    out = seismic.plot_record(shipped, tmp_path / "rec.png")
    assert out.stat().st_size > 10_000


def _harmonic_exact(t, a0, big_omega, omega, zeta):
    """u(t) of u'' + 2 zeta omega u' + omega^2 u = -a0 sin(Omega t), from rest (closed form)."""
    r = big_omega / omega
    den = (1 - r**2) ** 2 + (2 * zeta * r) ** 2
    p0k = -a0 / omega**2
    c, d = p0k * (1 - r**2) / den, p0k * (-2 * zeta * r) / den
    wd = omega * np.sqrt(1 - zeta**2)
    a_h = -d
    b_h = (zeta * omega * a_h - c * big_omega) / wd
    return np.exp(-zeta * omega * t) * (a_h * np.cos(wd * t) + b_h * np.sin(wd * t)) + (
        c * np.sin(big_omega * t) + d * np.cos(big_omega * t)
    )


@pytest.mark.parametrize("f_in", [0.7, 2.3, 6.0])
def test_response_spectrum_against_closed_form_harmonic(f_in):
    dt, a0, zeta = 0.002, 1.0, 0.05
    t = dt * np.arange(int(15 / dt) + 1)
    a = a0 * np.sin(2 * np.pi * f_in * t)
    periods = np.array([0.1, 0.25, 1 / f_in, 0.8, 2.0])
    psa = seismic.response_spectrum(a, dt, periods, zeta)
    omega = 2 * np.pi / periods
    exact = np.array(
        [w**2 * np.abs(_harmonic_exact(t, a0, 2 * np.pi * f_in, w, zeta)).max() for w in omega]
    )
    assert np.allclose(psa, exact, rtol=0.01)
    # resonance: the steady amplitude is a0 / (2 zeta), reached within 15 s for f_in >= 0.7
    assert psa[2] == pytest.approx(a0 / (2 * zeta), rel=0.05)


def test_sdof_exact_for_piecewise_linear_input():
    # a ramp a = t from rest: u = -(t/w^2 - 2 zeta/w^3 + e^{-zwt}(...)); check via lsim-free
    # identity: for zeta = 0, u = -(t - sin(w t)/w) / w^2
    dt, w = 0.05, 2 * np.pi
    t = dt * np.arange(201)
    u = seismic.sdof_response(t, dt, np.array([2 * np.pi / w]), 0.0)[:, 0]
    assert np.allclose(u, -(t - np.sin(w * t) / w) / w**2, atol=1e-12)


def test_base_motion_components(shipped):
    m = seismic.base_motion(shipped)
    assert m.shape == (shipped.t.size, 2) and np.array_equal(m[:, 0], m[:, 1])  # thesis
    assert np.allclose(seismic.base_motion(shipped, "two-thirds")[:, 1], 2 / 3 * shipped.a)
    assert not seismic.base_motion(shipped, "none")[:, 1].any()
    with pytest.raises(InputError):
        seismic.base_motion(shipped, "half")


def _write(path, text):
    path.write_text(text)
    return path


def test_loader_roundtrip_and_units(tmp_path, shipped):
    p = seismic.write_record(shipped, tmp_path / "r.csv", unit="m/s2")
    r = seismic.load_record(p, "m/s2")
    assert np.allclose(r.a, shipped.a, rtol=1e-8, atol=1e-12)
    r_g = seismic.load_record(_write(tmp_path / "g.txt", "0 0.1\n0.01 -0.2\n0.02 0\n"), "g")
    assert np.allclose(r_g.a, [0.1 * G, -0.2 * G, 0.0])


def test_loader_resamples_non_uniform(tmp_path):
    p = _write(tmp_path / "nu.txt", "0 0\n0.01 1\n0.03 3\n0.04 4\n")
    with pytest.raises(InputError, match="dt="):
        seismic.load_record(p, "m/s2")
    r = seismic.load_record(p, "m/s2", dt=0.01)
    assert np.allclose(r.t, [0, 0.01, 0.02, 0.03, 0.04]) and np.allclose(r.a, r.t * 100)


@pytest.mark.parametrize(
    "text, unit, match",
    [
        ("0 1\n0.02 2\n", "gal", "unit"),
        ("0 1\n0.02 nan\n0.04 1\n", "g", "non-finite"),
        ("0 1\n0.02 2\n0.01 1\n", "g", "does not increase"),
        ("0 1\n0.02 2\n0.02 1\n", "g", "does not increase"),
        ("0 1 3\n0.02 2 3\n", "g", "two columns"),
        ("time accel\n0 1\n", "g", "two data rows|numbers"),
        ("t a\nx y\nz w\n", "g", "numbers"),
        ("", "g", "two data rows"),
    ],
)
def test_loader_errors(tmp_path, text, unit, match):
    p = _write(tmp_path / "bad.txt", text)
    with pytest.raises(InputError, match=match):
        seismic.load_record(p, unit)


def test_loader_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        seismic.load_record(tmp_path / "nope.csv", "g")


def test_arias_and_significant_duration():
    dt = 0.01
    t = dt * np.arange(1001)
    a = np.where((t >= 2) & (t <= 8), 1.0, 0.0)  # box of unit acceleration, 6 s long
    r = seismic.Record(t, a)
    assert seismic.arias_intensity(r)[-1] == pytest.approx(np.pi / (2 * G) * 6.0, rel=1e-2)
    assert seismic.significant_duration(r) == pytest.approx(0.9 * 6.0, rel=1e-2)


def test_shipped_strong_part(shipped):
    # docs/infiernillo.md, sources: strong part about 10-15 s within 20 s
    assert 6.0 <= seismic.significant_duration(shipped) <= 15.0
