"""T4: drained plane-strain biaxial compression (code_aster/LAWYER parameter set of T4).

p0 = 100 kPa, then eps_yy to -20 % at sigma_xx = -100 kPa, eps_zz = 0 (sigma_zz free). No
reference numbers are held here; the physics checks, each able to fail:

* plane strain: sigma_zz stays the intermediate principal stress;
* the flow rule's sign: while every in-plane ratio q_k/|p_k| of the mechanisms that harden
  in a step is below sin(psi), the step's plastic volume change is a contraction (Roscoe
  dilatancy, isotropic mechanism compacting); the plastic volume reaches its minimum (zero
  rate: the characteristic state) where the governing plane xy reaches sin(psi) (within
  +0.03: planes yz, zx and the isotropic mechanism still contract there);
* contractant then dilatant: eps_v has an interior minimum and rises at the end;
* peak then softening of q = sigma_xx - sigma_yy, no drift off the yield surfaces.

Measured (500 steps): eps_v^p minimum at eps_yy = -5.8 %, ratio_xy = 0.557 (sin psi = 0.545);
peak q = 278.4 kPa at 16 %; eps_v -8.3e-3 at 6 % -> -1.9e-3 at 20 %.
"""

from dataclasses import replace

import numpy as np
import pytest

from dolfinx_meshfree.materials.driver import BiaxialPlaneStrain, biaxial_plane_strain
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, hujeux_radii, load_hujeux_params

T4_SET = {"k": 148e6, "g": 68e6, "n": 0.0, "beta": 30.0, "pco": -0.4e6, "amon": 0.017,
          "cmon": 0.08, "ccyc": 0.04, "rd_ela": 0.01, "rd_cyc": 0.01, "ri_ela": 1e-4,
          "ri_cyc": 1e-4}  # fmt: skip


@pytest.fixture(scope="module")
def t4():
    law = replace(load_hujeux_params(hujeux_data_path("hostun")), **T4_SET)
    h = biaxial_plane_strain(law, BiaxialPlaneStrain(steps=500))
    R = [hujeux_radii(st) for st in h["states"]]
    return law, h, np.array([x["eps_v_p"][0] for x in R]), np.array([x["r"][0] for x in R]), R


def _ratios(sig):
    """q_k / |p_k| of planes yz, zx, xy, shape (n, 3)."""
    s = sig[:, :3]
    pairs = ((1, 2), (2, 0), (0, 1))
    return np.stack([np.abs(s[:, i] - s[:, j]) / np.abs(s[:, i] + s[:, j]) for i, j in pairs], 1)


def test_t4_plane_strain_intermediate_stress(t4):
    _, h, *_ = t4
    sx, sy, sz = h["sig"][1:, 0], h["sig"][1:, 1], h["sig"][1:, 2]
    assert np.all(sy < sz) and np.all(sz < sx)  # compression negative: sigma_yy major


def test_t4_dilatancy_sign_and_characteristic_state(t4):
    law, h, evp, r, _ = t4
    spsi = np.sin(np.radians(law.angdil))
    rk = _ratios(h["sig"])
    dev, dr = np.diff(evp), np.diff(r, axis=0)
    checked = 0
    for n in range(len(dev)):
        hard = dr[n, :3] > 0
        if hard.any() and np.all(rk[n, :3][hard] < spsi):
            assert dev[n] < 0.0, (n, rk[n], dev[n])
            checked += 1
    assert checked >= 10
    i_min = int(np.argmin(evp))
    assert 0 < i_min < len(evp) - 1
    assert spsi <= rk[i_min, 2] <= spsi + 0.03, rk[i_min]


def test_t4_contractant_then_dilatant_and_softening(t4):
    _, h, _, _, R = t4
    ev = h["eps"][:, :3].sum(axis=1)
    i_min = int(np.argmin(ev))
    assert 0.02 < -h["eps"][i_min, 1] < 0.15 and ev[-1] > ev[i_min] + 5e-3
    assert ev[-1] - ev[-2] > 0.0  # still dilating at 20 %
    q = h["sig"][:, 0] - h["sig"][:, 1]
    i_pk = int(np.argmax(q))
    assert 0 < i_pk < len(q) - 1 and q[-1] < q[i_pk]
    assert max(x["drift"][0] for x in R) < 1e-6
