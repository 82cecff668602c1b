"""T3: drained cyclic simple shear of HOSTUN sand at constant normal stresses 50 kPa.

Path (code_aster/LAWYER set-up): eps_xy 0 -> -A (t = 10 s) -> +A (30 s) -> -A (50 s) for
A = 2e-5, 2e-4, 2e-3. No reference numbers are held here; the checks are the physics any
sound cyclic law must show, each one able to fail:

* modulus reduction: the secant modulus of the closed loop (t = 10 -> 50 s) falls with A,
  and at A = 2e-5 (hysteretic domain) stays within 20 % of G_max(p) = G (p/p_ref)^n;
* damping: the loop dissipates (area > 0), and the damping ratio W / (4 pi W_s) rises with A
  and stays below Masing's bound 2/pi;
* a stable loop: drained at fixed p, the peaks at -A, +A, -A agree within 2 %;
* dilatancy below the characteristic state: every in-plane stress ratio stays below
  sin(psi), so every half-cycle contracts (eps_v falls), more at larger A.

Measured (1000 steps): G_sec / G_max = 0.857, 0.353, 0.085; damping 0.012, 0.19, 0.31;
peaks within 0.5 %; eps_v after one loop -8e-9, -7.6e-5, -1.7e-3.
"""

import numpy as np
import pytest

from dolfinx_meshfree.materials.driver import SimpleShearCyclic, simple_shear_cyclic
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, load_hujeux_params

AMPLITUDES = (2e-5, 2e-4, 2e-3)


def _loop(law, amplitude):
    """Loop metrics of one T3 run (tensor shear eps_xy; gamma = 2 eps_xy)."""
    h = simple_shear_cyclic(law, SimpleShearCyclic(amplitude=amplitude, steps=1000))
    t, g, tau = h["t"], 2.0 * h["eps"][:, 3], h["sig"][:, 3]
    ev = h["eps"][:, :3].sum(axis=1)
    i10, i30, i50 = (int(np.argmin(np.abs(t - x))) for x in (10.0, 30.0, 50.0))
    seg = slice(i10, i50 + 1)
    # closed loop -A -> +A -> -A run counter-clockwise in (gamma, tau): positive area
    area = np.sum(0.5 * (tau[seg][1:] + tau[seg][:-1]) * np.diff(g[seg]))
    g_sec = (tau[i30] - tau[i50]) / (g[i30] - g[i50])
    tau_a = 0.5 * (tau[i30] - tau[i50])
    sig = h["sig"]
    ratio = np.max(np.abs(sig[:, 3]) / np.abs(0.5 * (sig[:, 0] + sig[:, 1])))
    return {
        "g_sec": g_sec,
        "area": area,
        "damping": area / (4.0 * np.pi * 0.5 * tau_a * 2.0 * amplitude),
        "peaks": np.abs(tau[[i10, i30, i50]]),
        "ev": ev[[0, i10, i30, i50]],
        "ratio": ratio,
    }


@pytest.fixture(scope="module")
def loops():
    law = load_hujeux_params(hujeux_data_path("hostun"))
    g_max = law.g * (50e3 / abs(law.pref)) ** law.n
    return law, g_max, [_loop(law, a) for a in AMPLITUDES]


def test_t3_modulus_reduction(loops):
    _, g_max, res = loops
    g = np.array([r["g_sec"] for r in res]) / g_max
    assert np.all(np.diff(g) < 0), g  # softer at larger amplitude
    assert 0.8 < g[0] < 1.0 and g[-1] < 0.2, g


def test_t3_hysteretic_damping(loops):
    _, _, res = loops
    d = np.array([r["damping"] for r in res])
    assert np.all([r["area"] > 0 for r in res])  # energy dissipated over the loop
    assert np.all(np.diff(d) > 0) and d[-1] < 2.0 / np.pi, d


def test_t3_stable_loop(loops):
    _, _, res = loops
    for r in res:
        p = r["peaks"]
        assert np.ptp(p) <= 0.02 * p.max(), p


def test_t3_contracts_below_characteristic_state(loops):
    law, _, res = loops
    spsi = np.sin(np.radians(law.angdil))
    for r in res:
        assert r["ratio"] < spsi  # below the characteristic line throughout
        assert np.all(np.diff(r["ev"]) <= 0.0) and r["ev"][-1] < 0.0, r["ev"]
    ev_end = [r["ev"][-1] for r in res]
    assert ev_end[0] > ev_end[1] > ev_end[2]  # more contraction at larger amplitude
