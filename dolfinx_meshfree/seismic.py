"""Seismic input for the El Infiernillo scene: records, a synthetic INCM stand-in, spectra.

The thesis (Ch. 4 §4.4.2.2; docs/infiernillo.md, sources) applied the INCM record of
14 March 1979 (PGA 0.10 g, dominant frequency about 2.3 Hz, 20 s used, dt = 0.02 s) at the
rigid base, **horizontal and vertical components both equal to the record**. That record is
not public here, so :func:`synthetic_infiernillo` builds a seeded stand-in: Kanai-Tajimi
filtered white noise (f_g = 2.3 Hz) with a Clough-Penzien high-pass, a Saragoni-Hart envelope,
a baseline correction that zeroes the final velocity and displacement, and scaling to the PGA.
The shipped file ``data/infiernillo_synthetic_1979.csv`` is this record for seed 1979, written
by :func:`write_synthetic_csv`. A real record in a two-column file loads with
:func:`load_record`.

Arrays: time ``t`` (n,) [s], uniform step dt; acceleration ``a`` (n,) [m/s^2] inside the
code (files may be in g). Integration of a record (velocity, displacement, SDOF response)
treats the acceleration as piecewise linear between samples and is exact for it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError

__all__ = [
    "G",
    "Record",
    "high_frequency_fraction",
    "VERTICAL_SCALES",
    "arias_intensity",
    "base_motion",
    "baseline_correct",
    "fourier_spectrum",
    "integrate",
    "load_record",
    "peak_frequency",
    "plot_record",
    "response_spectrum",
    "saragoni_hart",
    "sdof_response",
    "shipped_record",
    "significant_duration",
    "synthetic_infiernillo",
    "write_record",
    "write_synthetic_csv",
]

log = logging.getLogger(__name__)

G = 9.80665  #: standard gravity [m/s^2]
UNITS = {"g": G, "m/s2": 1.0}  # file unit -> factor to m/s^2
#: vertical/horizontal ratio presets for :func:`base_motion`
VERTICAL_SCALES = {"thesis": 1.0, "two-thirds": 2.0 / 3.0, "none": 0.0}
SHIPPED = "infiernillo_synthetic_1979.csv"
Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Record:
    """A uniformly sampled acceleration record.

    Attributes:
        t: Times (n,) [s], t[0] = 0 not required, uniform step.
        a: Acceleration (n,) [m/s^2].
        name: What it is (station, generator and seed, file).
    """

    t: Array
    a: Array
    name: str = ""

    @property
    def dt(self) -> float:
        """Time step [s]."""
        return float(self.t[1] - self.t[0])

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def pga(self) -> float:
        """Peak ground acceleration max|a| [m/s^2]."""
        return float(np.max(np.abs(self.a)))


# --------------------------------------------------------------------------- files


def load_record(
    path: str | Path, unit: str, *, dt: float | None = None, rtol: float = 1e-6
) -> Record:
    """Read a two-column text record ``t, a`` (comma, tab or space separated, ``#`` comments).

    Args:
        path: The file.
        unit: Unit of the acceleration column, ``"g"`` or ``"m/s2"`` (no default: records come
            in both).
        dt: If given, resample (linear interpolation) onto a uniform grid of this step from
            t[0] to t[-1]; needed when the file's steps are not uniform.
        rtol: Relative tolerance on the uniformity of the time steps.

    Returns:
        The record in m/s^2.

    Raises:
        InputError: Unknown unit, missing or unreadable file, not two columns, fewer than two
            rows, a non-finite value, time not strictly increasing, or non-uniform steps
            without ``dt``.
    """
    if unit not in UNITS:
        raise InputError(f"unit={unit!r}: choose one of {', '.join(UNITS)} for the record {path}")
    path = Path(path)
    if not path.is_file():
        raise InputError(f"record file {str(path)!r} not found; check the path")
    text = path.read_text(errors="replace").replace(",", " ").replace(";", " ")
    rows = [ln.split("#", 1)[0].split() for ln in text.splitlines()]
    rows = [(i + 1, r) for i, r in enumerate(rows) if r]
    if len(rows) < 2:
        raise InputError(f"record {path}: needs at least two data rows 't a', found {len(rows)}")
    bad = next(((i, r) for i, r in rows if len(r) != 2), None)
    if bad is not None:
        raise InputError(
            f"record {path}, line {bad[0]}: expected two columns 't a', found {len(bad[1])} "
            f"({' '.join(bad[1])[:60]!r}); keep only time and acceleration"
        )
    try:
        data = np.array([[float(v) for v in r] for _, r in rows])
    except ValueError as exc:
        raise InputError(
            f"record {path}: {exc}; the file must hold numbers 't a' (start header lines with '#')"
        ) from None
    finite = np.isfinite(data).all(axis=1)
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        raise InputError(
            f"record {path}, line {rows[k][0]}: non-finite value ({' '.join(rows[k][1])}); "
            "remove or repair the sample"
        )
    t, a = data[:, 0], data[:, 1] * UNITS[unit]
    step = np.diff(t)
    if np.any(step <= 0):
        k = int(np.flatnonzero(step <= 0)[0])
        raise InputError(
            f"record {path}, line {rows[k + 1][0]}: time {t[k + 1]} does not increase after "
            f"{t[k]}; sort the file by time and drop duplicate times"
        )
    if dt is not None:
        if not dt > 0:
            raise InputError(f"dt={dt}: the resampling step must be positive")
        n = int(np.floor((t[-1] - t[0]) / dt * (1 + 1e-12))) + 1
        t_new = t[0] + dt * np.arange(n)
        return Record(t_new, np.interp(t_new, t, a), f"{path.name} (resampled dt={dt})")
    if np.ptp(step) > rtol * step.mean():
        raise InputError(
            f"record {path}: time steps vary from {step.min():g} to {step.max():g} s; the "
            "record needs one uniform step: resample the file onto t = t0 + k dt (for example "
            "with numpy.interp) and give the resampled file (in Python, "
            "seismic.load_record(path, unit, dt=...) resamples it)"
        )
    return Record(t, a, path.name)


def write_record(record: Record, path: str | Path, unit: str = "g", header: str = "") -> Path:
    """Write ``t, a`` as CSV with a ``#`` header (unit stated); fixed format, reproducible."""
    if unit not in UNITS:
        raise InputError(f"unit={unit!r}: choose one of {', '.join(UNITS)}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# {ln}" for ln in header.splitlines()]
    lines.append(f"# t [s], a [{unit}]")
    a = record.a / UNITS[unit] + 0.0  # no "-0"
    lines += [f"{ti:.4f},{ai:.9e}" for ti, ai in zip(record.t, a, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def shipped_record() -> Record:
    """The shipped synthetic stand-in for the INCM record (``data/`` of the package)."""
    with resources.as_file(resources.files("dolfinx_meshfree") / "data" / SHIPPED) as p:
        rec = load_record(p, "g")
    return Record(rec.t, rec.a, "synthetic INCM 1979 stand-in (seed 1979, shipped)")


def write_synthetic_csv(path: str | Path, seed: int = 1979) -> Path:
    """Regenerate the shipped CSV (bit for bit for seed 1979) at ``path``."""
    rec = synthetic_infiernillo(seed)
    header = (
        "Synthetic stand-in for the INCM record, El Infiernillo, 14 March 1979 (NOT the record)\n"
        f"dolfinx_meshfree.seismic.synthetic_infiernillo(seed={seed}): Kanai-Tajimi fg=2.3 Hz "
        "zeta=0.3, Clough-Penzien ff=0.25 Hz,\nSaragoni-Hart envelope, baseline-corrected, "
        "PGA 0.1 g, dt 0.02 s, 20 s"
    )
    return write_record(rec, path, "g", header)


# --------------------------------------------------------------------------- synthesis


def saragoni_hart(t: Array, t_eta: float, eps: float = 0.2, eta: float = 0.05) -> Array:
    """Saragoni-Hart (1974) envelope w = a (t/t_eta)^b exp(-c t/t_eta), peak 1 at eps*t_eta.

    b = -eps ln(eta) / (1 + eps (ln(eps) - 1)), c = b / eps, a = (e / eps)^b, so that
    w(eps t_eta) = 1 and w(t_eta) = eta (the parameters of Boore 2003, eps = 0.2, eta = 0.05).
    """
    b = -eps * np.log(eta) / (1.0 + eps * (np.log(eps) - 1.0))
    c = b / eps
    s = np.maximum(np.asarray(t, dtype=float), 0.0) / t_eta
    return (np.e / eps) ** b * s**b * np.exp(-c * s)


def _kanai_tajimi_cp(f: Array, f_g: float, zeta_g: float, f_f: float, zeta_f: float) -> Array:
    """|H(f)| of the Kanai-Tajimi ground filter times the Clough-Penzien high-pass."""
    r = f / f_g
    kt = (1 + 4 * zeta_g**2 * r**2) / ((1 - r**2) ** 2 + 4 * zeta_g**2 * r**2)
    q = f / f_f
    cp = q**4 / ((1 - q**2) ** 2 + 4 * zeta_f**2 * q**2)
    return np.sqrt(kt * cp)


def baseline_correct(t: Array, a: Array, weight: Array | None = None) -> Array:
    """Acceleration minus w(t) (c0 + c1 t), with c chosen so that v(T) = d(T) = 0.

    Velocity and displacement start at rest and are integrated exactly for piecewise-linear
    acceleration (:func:`integrate`), so the correction is exact to round-off. ``weight``
    (default: ones) shapes the correction; an envelope keeps a(0) and a(T) unchanged.
    """
    w = np.ones_like(a) if weight is None else weight
    q = np.stack([w, w * (t - t[0])])  # (2, n) correction shapes
    dt = t[1] - t[0]
    vq, dq = _integrate(q, dt)
    va, da = _integrate(a[None, :], dt)
    m = np.array([[vq[0, -1], vq[1, -1]], [dq[0, -1], dq[1, -1]]])
    c = np.linalg.solve(m, [va[0, -1], da[0, -1]])
    return a - c @ q


def synthetic_infiernillo(
    seed: int = 1979,
    *,
    pga_g: float = 0.1,
    f_g: float = 2.3,
    zeta_g: float = 0.3,
    f_f: float = 0.25,
    zeta_f: float = 0.6,
    duration: float = 20.0,
    dt: float = 0.02,
) -> Record:
    """Seeded synthetic stand-in for the INCM 1979 record (docs/infiernillo.md, sources).

    Spectral representation (Shinozuka): Fourier amplitudes |H(f)| of a Kanai-Tajimi filter
    (f_g, zeta_g) times a Clough-Penzien high-pass (f_f, zeta_f), with phases uniform in
    [0, 2 pi) from ``numpy.random.default_rng(seed)``; fixed amplitudes (rather than filtered
    Gaussian noise) keep the spectral peak near f_g for every seed. The stationary signal is
    multiplied by a Saragoni-Hart envelope (peak at 0.2 * 0.9 * duration, 5 % at 0.9 *
    duration), baseline-corrected (:func:`baseline_correct`, envelope-shaped, so |v(T)| and
    |d(T)| are round-off, below 1e-10) and scaled to PGA = ``pga_g`` g exactly.

    Returns:
        Record with t = 0, dt, ..., duration (duration/dt + 1 samples), a in m/s^2.
    """
    n = int(round(duration / dt)) + 1
    t = dt * np.arange(n)
    f = np.fft.rfftfreq(n, dt)
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, f.size)
    a = np.fft.irfft(_kanai_tajimi_cp(f, f_g, zeta_g, f_f, zeta_f) * np.exp(1j * phase), n)
    env = saragoni_hart(t, 0.9 * duration)
    a = baseline_correct(t, a * env, env)
    a *= pga_g * G / np.max(np.abs(a))
    return Record(t, a, f"synthetic INCM 1979 stand-in (seed {seed})")


def base_motion(record: Record, vertical: str | float = "thesis") -> Array:
    """Base acceleration (n, 2) [m/s^2]: columns horizontal a_x and vertical a_y.

    ``vertical`` is the ratio a_y / a_x: ``"thesis"`` = 1 (both components equal to the INCM
    record, thesis L11311-11313), ``"two-thirds"`` = 2/3 (the usual engineering ratio, not
    the thesis), ``"none"`` = 0 (horizontal only), or a number.
    """
    if isinstance(vertical, str):
        if vertical not in VERTICAL_SCALES:
            raise InputError(
                f"vertical={vertical!r}: choose one of {', '.join(VERTICAL_SCALES)} or a number"
            )
        vertical = VERTICAL_SCALES[vertical]
    return np.stack([record.a, float(vertical) * record.a], axis=1)


# --------------------------------------------------------------------------- analysis


def _integrate(a: Array, dt: float) -> tuple[Array, Array]:
    """Exact v, d from rest for piecewise-linear a (..., n) along the last axis."""
    v = np.zeros_like(a)
    v[..., 1:] = np.cumsum(0.5 * dt * (a[..., 1:] + a[..., :-1]), axis=-1)
    inc = dt * v[..., :-1] + dt**2 / 6.0 * (2.0 * a[..., :-1] + a[..., 1:])
    d = np.zeros_like(a)
    d[..., 1:] = np.cumsum(inc, axis=-1)
    return v, d


def integrate(record: Record) -> tuple[Array, Array]:
    """Ground velocity [m/s] and displacement [m] (n,) from rest, exact for piecewise-linear a."""
    return _integrate(record.a, record.dt)


def arias_intensity(record: Record) -> Array:
    """Cumulative Arias intensity I_A(t) = pi / (2 g) int_0^t a^2 dt' (n,) [m/s], trapezoidal."""
    a2 = record.a**2
    cum = np.concatenate([[0.0], np.cumsum(0.5 * record.dt * (a2[1:] + a2[:-1]))])
    return np.pi / (2.0 * G) * cum


def significant_duration(record: Record, lo: float = 0.05, hi: float = 0.95) -> float:
    """Time [s] between ``lo`` and ``hi`` fractions of the final Arias intensity (D5-95)."""
    ia = arias_intensity(record)
    t_lo, t_hi = np.interp([lo * ia[-1], hi * ia[-1]], ia, record.t)
    return float(t_hi - t_lo)


def sdof_response(a: Array, dt: float, periods: Array, damping: float = 0.05) -> Array:
    """Relative displacement u (n, nT) of damped oscillators under base acceleration ``a``.

    Solves u'' + 2 zeta w u' + w^2 u = -a(t) from rest by the exact recurrence for
    piecewise-linear excitation (Nigam & Jennings 1969; Chopra, Dynamics of Structures,
    Table 5.2.1), vectorised over the periods. The loop runs over time steps (a recurrence),
    never over periods.
    """
    periods = np.atleast_1d(np.asarray(periods, dtype=float))
    if np.any(periods <= 0) or not 0 <= damping < 1:
        raise InputError("response spectrum: periods must be > 0 and 0 <= damping < 1")
    z = damping
    w = 2.0 * np.pi / periods
    wd = w * np.sqrt(1.0 - z**2)
    e = np.exp(-z * w * dt)
    s, c = np.sin(wd * dt), np.cos(wd * dt)
    zr = z / np.sqrt(1.0 - z**2)
    k = w**2
    A = e * (zr * s + c)
    B = e * s / wd
    C = (
        2 * z / (w * dt) + e * (((1 - 2 * z**2) / (wd * dt) - zr) * s - (1 + 2 * z / (w * dt)) * c)
    ) / k
    D = (1 - 2 * z / (w * dt) + e * ((2 * z**2 - 1) / (wd * dt) * s + 2 * z / (w * dt) * c)) / k
    A1 = -e * w / np.sqrt(1.0 - z**2) * s
    B1 = e * (c - zr * s)
    C1 = (-1 / dt + e * ((w / np.sqrt(1 - z**2) + zr / dt) * s + c / dt)) / k
    D1 = (1 - e * (zr * s + c)) / (k * dt)
    p = -np.asarray(a, dtype=float)
    u = np.zeros((p.size, periods.size))
    ui = np.zeros(periods.size)
    vi = np.zeros(periods.size)
    for i in range(p.size - 1):
        ui, vi = (
            A * ui + B * vi + C * p[i] + D * p[i + 1],
            A1 * ui + B1 * vi + C1 * p[i] + D1 * p[i + 1],
        )
        u[i + 1] = ui
    return u


def response_spectrum(a: Array, dt: float, periods: Array, damping: float = 0.05) -> Array:
    """Pseudo-acceleration spectrum PSA(T) = (2 pi / T)^2 max_t |u| (nT,), units of ``a``."""
    u = sdof_response(a, dt, periods, damping)
    return (2.0 * np.pi / np.atleast_1d(periods)) ** 2 * np.max(np.abs(u), axis=0)


def fourier_spectrum(a: Array, dt: float) -> tuple[Array, Array]:
    """Fourier amplitude spectrum: frequencies f (m,) [Hz] and dt |FFT(a)| (m,) [units of a * s]."""
    return np.fft.rfftfreq(a.size, dt), dt * np.abs(np.fft.rfft(a))


def high_frequency_fraction(a: Array, dt: float, f_cut: float = 10.0) -> float:
    """Fraction of the power of the history ``a`` above ``f_cut`` [Hz] (0..1).

    The chatter indicator of a time integration: a converged dam response to a record whose
    energy lies below ~10 Hz has little power above it, while an unconverged Newton with a
    non-dissipative scheme leaves step-to-step sign alternation, i.e. power at the Nyquist
    frequency 1/(2 dt). The mean is removed first (a static offset is no chatter).
    """
    a = np.asarray(a, dtype=float)
    if a.size < 4:
        raise InputError(f"high_frequency_fraction: need >= 4 samples, got {a.size}")
    f, amp = fourier_spectrum(a - a.mean(), dt)
    power = amp**2
    total = power.sum()
    return float(power[f > f_cut].sum() / total) if total > 0 else 0.0


def peak_frequency(
    f: Array, y: Array, smooth_hz: float = 0.0, band: tuple[float, float] | None = None
) -> float:
    """Frequency of the maximum of ``y(f)``, after a running mean over ``smooth_hz`` [Hz].

    For a response spectrum pass f = 1/T. ``band`` restricts the search to [f_lo, f_hi].
    Uniform f is assumed for the smoothing.
    """
    f, y = np.asarray(f, dtype=float), np.asarray(y, dtype=float)
    if smooth_hz > 0:
        width = max(1, int(round(smooth_hz / (f[1] - f[0]))))
        y = np.convolve(y, np.ones(width) / width, mode="same")
    sel = np.ones(f.size, bool) if band is None else (f >= band[0]) & (f <= band[1])
    if not sel.any():
        raise InputError(f"peak_frequency: no frequency in band {band}")
    return float(f[sel][np.argmax(y[sel])])


def plot_record(record: Record, path: str | Path, damping: float = 0.05) -> Path:
    """PNG of the record: acceleration history, Fourier amplitude and 5 % PSA spectrum."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    periods = np.logspace(-2, 1, 200)
    psa = response_spectrum(record.a, record.dt, periods, damping) / G
    f, amp = fourier_spectrum(record.a, record.dt)
    fig, ax = plt.subplots(3, 1, figsize=(8, 9), constrained_layout=True)
    ax[0].plot(record.t, record.a / G, lw=0.7)
    ax[0].set(xlabel="t [s]", ylabel="a [g]", title=f"{record.name}: PGA {record.pga / G:.3f} g")
    ax[1].plot(f, amp, lw=0.7)
    ax[1].axvline(
        peak_frequency(f, amp, 0.5),
        color="r",
        ls="--",
        lw=0.8,
        label=f"peak (0.5 Hz mean) {peak_frequency(f, amp, 0.5):.2f} Hz",
    )
    ax[1].set(xlabel="f [Hz]", ylabel="|A(f)| [m/s]", xlim=(0, 10), title="Fourier amplitude")
    ax[1].legend()
    ax[2].semilogx(1 / periods, psa)
    ax[2].set(
        xlabel="f = 1/T [Hz]",
        ylabel="PSA [g]",
        title=f"pseudo-acceleration response spectrum, {damping:.0%} damping",
    )
    ax[2].grid(True, which="both", lw=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
