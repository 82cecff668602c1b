"""T5, T6: undrained triaxial paths of HOSTUN sand against code_aster wtnv133a and wtnv134a.

Both start from an elastic isotropic consolidation to p0 (code_aster: ``ELAS``, then
``ETAT_INIT=_F(SIGM=...)`` with no internal variables, so nmhuj initialises them from the
stress: the isotropic mechanism starts on its surface, r_4 = p0 / (d |p_c0|), and active).
Incompressible water (``UN_SUR_K = 1e-12``: storage 1e-12 of the skeleton's) is eps_v = 0.

Tolerances: code_aster's own PRECISION against the same LAWYER values (1-7 %, per point, in
``_hujeux_refs.py``): our explicit kernel is held to what code_aster's implicit one is.
Measured worst |error| / tolerance: T5 (200 steps) 0.34 (q at 0.1 %: +1.0 % of 3 %), 4000
steps 0.18; T6 (2200 steps, 0.025 s) 0.68 (eps_v^p at 10 s: -0.7 % of 1 %; code_aster itself
-0.15 %), 4400 steps 0.58. Before the fixes of issue 15 (start-on-surface mechanisms not
active, spurious isotropic reversals, T6 loaded in compression first) T5 missed p' by 65 % and
T6 eps_v^p by 7-12x.
"""

import numpy as np
import pytest
from _hujeux_refs import T5_WTNV133A, T6_WTNV134A

from dolfinx_meshfree.materials.driver import (
    TriaxialUndrained,
    TriaxialUndrainedCyclic,
    triaxial_undrained,
    triaxial_undrained_cyclic,
)
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, hujeux_radii, load_hujeux_params


def _law(integration="explicit"):
    return load_hujeux_params(hujeux_data_path("hostun"), integration=integration)


def _response(h, i):
    """The code_aster quantities of step i of a triaxial history."""
    s = h["sig"][i]
    R = hujeux_radii(h["states"][i])
    return {
        "q": abs(s[0] - s[2]),  # VMIS of an axisymmetric stress
        "tr": s[:3].sum(),
        "r1": R["r"][0, 0],
        "r4": R["r"][0, 3],
        "r4c": R["rc"][0, 3],
        "evp": R["eps_v_p"][0],
    }


def _errors(h, x, refs):
    """[(quantity, abscissa, value, reference, relative error / tolerance)]."""
    rows = []
    for name, at, ref, tol in refs:
        i = int(np.argmin(np.abs(x - at)))
        assert abs(x[i] - at) < 1e-9 * max(1.0, at)
        v = _response(h, i)[name]
        rows.append((name, at, v, ref, abs(v / ref - 1.0) / tol))
    return rows


def _t5(steps, integration="explicit"):
    h = triaxial_undrained(_law(integration), TriaxialUndrained(p0=50e3, eps_max=0.02, steps=steps))
    assert np.allclose(h["eps"][:, :3].sum(axis=1), 0.0, atol=1e-15)  # undrained
    return h, _errors(h, -h["eps"][:, 2], T5_WTNV133A)


def _t6(steps, integration="explicit"):
    h = triaxial_undrained_cyclic(_law(integration), TriaxialUndrainedCyclic(steps=steps))
    assert np.allclose(h["eps"][:, :3].sum(axis=1), 0.0, atol=1e-15)
    return h, _errors(h, h["t"], T6_WTNV134A)


def _assert_within(rows):
    bad = [r for r in rows if not r[4] <= 1.0]
    assert not bad, "\n".join(f"{n} at {a:g}: {v:.5g} vs {r:.5g}" for n, a, v, r, _ in bad)


INTEGRATIONS = pytest.mark.parametrize("integration", ["explicit", "implicit"])


# implicit: backward Euler is first order in the step; at 200 steps (1e-4 axial strain, 10
# steps to the first table point, trial mobilisation change 0.245: one accuracy sub-step) q
# at 0.1 % is 5.2 % low (1.75 x its 3 % tolerance), so it is held at 1000 steps (measured
# worst 0.40, 4000 steps 0.15)
@pytest.mark.parametrize(
    "steps, integration",
    [(200, "explicit"), (1000, "implicit"),
     pytest.param(4000, "explicit", marks=pytest.mark.validate),
     pytest.param(4000, "implicit", marks=pytest.mark.validate)],
)  # fmt: skip
def test_t5_undrained_triaxial_wtnv133a(steps, integration):
    h, rows = _t5(steps, integration)
    _assert_within(rows)
    # phase transformation: p' first falls (contractant), then rises (dilatant)
    tr = h["sig"][:, :3].sum(axis=1)
    i_min = int(np.argmax(tr))  # least compressive
    assert 1e-3 < -h["eps"][i_min, 2] < 1e-2 and tr[-1] < tr[0]


@INTEGRATIONS
@pytest.mark.parametrize("steps", [2200, pytest.param(4400, marks=pytest.mark.validate)])
def test_t6_undrained_cyclic_triaxial_wtnv134a(steps, integration):
    h, rows = _t6(steps, integration)
    _assert_within(rows)
    R = hujeux_radii(h["states"][-1])
    assert np.isclose(R["r"][0, 0], R["r"][0, 1])  # planes yz and zx load alike
    assert h["max_residual"] < 2e-3
