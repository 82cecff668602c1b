"""T2: isotropic load-unload-reload 100 -> 300 -> 100 -> 340 kPa; fixes the c_cyc factor.

Decision: the cyclic isotropic hardening uses c_cyc' = 2 * CCYC (code_aster's convention,
``Hujeux.ccyc_factor = 2``). With it every tabulated r_4, r_4^c, eps_v^p is within 1.2 %
(measured); with the psd convention (factor 1) eps_v^p is off by 28-540 % after unloading.
"""

import numpy as np
from _hujeux_refs import T2

from dolfinx_meshfree.materials.driver import IsotropicCycle, isotropic_cycle
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, hujeux_radii, load_hujeux_params

STEPS = 200


def _run(factor):
    law = load_hujeux_params(hujeux_data_path("hostun"), ccyc_factor=factor)
    h = isotropic_cycle(law, IsotropicCycle(steps=STEPS))
    p = -h["sig"][:, :3].mean(axis=1)
    errs = []
    for branch, p_ref, r4, r4c, evp in T2:
        lo = (branch - 1) * STEPS
        i = lo + int(np.argmin(np.abs(p[lo : lo + STEPS + 1] - p_ref)))
        assert abs(p[i] - p_ref) < 1e-3 * p_ref
        R = hujeux_radii(h["states"][i])
        errs.append(
            (
                abs(R["r"][0, 3] / r4 - 1),
                abs(R["rc"][0, 3] / r4c - 1),
                abs(R["eps_v_p"][0] / evp - 1),
            )
        )
    return np.array(errs)


def test_t2_isotropic_cycle_ccyc_doubled():
    errs = _run(2.0)
    assert errs.max() <= 0.03, errs


def test_t2_rejects_undoubled_ccyc():
    errs = _run(1.0)
    assert errs[2:, 2].max() > 0.2  # psd's c_cyc' = c_cyc misses the unloading branch
