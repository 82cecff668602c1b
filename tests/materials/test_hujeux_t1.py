"""T1: drained triaxial compression of HOSTUN sand at 50, 100, 200 kPa (docs/hujeux.md §9)."""

import numpy as np
import pytest
from _hujeux_refs import T1

from dolfinx_meshfree.materials.driver import TriaxialDrained, triaxial_drained
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, hujeux_radii, load_hujeux_params

# Measured (steps=400, i.e. 5e-4 axial strain per step; default substep_tol=0.05, drift_tol=1e-8):
# worst |dq|/q = 0.94 % (50 kPa, 1 %); worst eps_v relative error 5.6 % at 100 kPa, 10 %, where
# the reference is near zero (-8.2e-4; absolute error 4.6e-5, within the 2e-4 alternative);
# worst absolute eps_v error 5.1e-4 at 50 kPa, 20 % (1.6 % relative). Acceptance: 3 % in q and
# 5 % (or 2e-4 absolute) in eps_v at every tabulated strain; r1, r4 within 2 %, 3 %.
Q_TOL = 0.03
EV_REL, EV_ABS = 0.05, 2e-4


def _check(p0, steps):
    law = load_hujeux_params(hujeux_data_path("hostun"))
    h = triaxial_drained(law, TriaxialDrained(p0=p0, eps_max=0.2, steps=steps))
    ezz = -h["eps"][:, 2]
    q = h["sig"][:, 0] - h["sig"][:, 2]  # sigma_xx - sigma_zz > 0 in compression
    ev = h["eps"][:, :3].sum(axis=1)
    for eps, q_ref, ev_ref, r1_ref, r4_ref in T1[p0]:
        i = int(np.argmin(np.abs(ezz - eps)))
        assert abs(ezz[i] - eps) < 1e-9
        assert abs(q[i] / 1e3 - q_ref) <= Q_TOL * q_ref, (eps, q[i] / 1e3, q_ref)
        if ev_ref is not None:
            err = abs(ev[i] - ev_ref)
            assert err <= max(EV_REL * abs(ev_ref), EV_ABS), (eps, ev[i], ev_ref)
        r = hujeux_radii(h["states"][i])["r"][0]
        assert abs(r[0] - r1_ref) <= 0.02 * r1_ref and abs(r[1] - r[0]) < 1e-9
        assert abs(r[3] - r4_ref) <= 0.03 * r4_ref
        assert hujeux_radii(h["states"][i])["drift"][0] < 1e-6


@pytest.mark.parametrize("p0", sorted(T1))
def test_t1_drained_triaxial(p0):
    _check(p0, 400)


@pytest.mark.validate
@pytest.mark.parametrize("p0", sorted(T1))
def test_t1_drained_triaxial_fine(p0):
    _check(p0, 4000)
