"""Every method of the package through a Galerkin solve: the irregular 36-node patch test.

Thesis §2.3.2: a linear displacement field must be reproduced exactly by a method whose
shape functions are linearly complete, provided the integration satisfies the integration
constraint. Gauss quadrature of rational meshfree shape functions does not, so the meshfree
methods fail the patch test with ``integration=gauss`` and pass it with the variationally
consistent correction ``integration=vci``: the pair of assertions tells a quadrature error
(fixed by VCI) from a missing consistency (not fixed by anything). Shepard, SPH and plain
CSRBF are not linearly complete and must keep failing with VCI.

Measured (irregular layout, errors in percent): with VCI every linearly complete method is at
round-off (1e-13 .. 3e-13) except h-p clouds (2.5e-9: its enrichment is solved in a least
squares sense); with Gauss the meshfree methods sit at 0.08 % (EFGM, RKPM, MLS/RK) to 6 % (PIM).
"""

import pytest

from dolfinx_meshfree.scenes import run_scene

# method -> the settings it needs on this layout (PIM's moment matrix is singular at aligned
# boundary nodes: its own remedy; C-PUM needs a support that reaches 3 non-aligned nodes)
COMPLETE = {
    "fem-p1": {},
    "fem-p2": {},
    "dem": {},
    "efgm": {},
    "hpclouds": {},
    "rkpm": {},
    "mlsrk": {},
    "rki": {},
    "rpim": {},
    "mlsrbf": {},
    "pim": {"pim_remedy": "rpim"},
    "cpum": {"support": "2.5"},
}
INCOMPLETE = ("shepard", "sph", "csrbf")


def _errors(method, integration, extra):
    params = {"layout": "irregular", "integration": integration, **extra}
    return run_scene("patch36", method, params, None)["errors"]


@pytest.mark.parametrize("method", sorted(COMPLETE))
def test_linearly_complete_methods_pass_with_vci(method):
    e = _errors(method, "vci", COMPLETE[method])
    bound = 1e-7 if method == "hpclouds" else 1e-10  # percent
    assert e["e_u"] < bound and e["e_energy"] < 100 * bound, e


@pytest.mark.parametrize("method", sorted(set(COMPLETE) - {"fem-p1", "fem-p2"}))
def test_meshfree_methods_fail_with_gauss(method):
    """The integration error VCI removes is really there (else the VCI test proves nothing)."""
    e = _errors(method, "gauss", COMPLETE[method])
    assert e["e_u"] > 1e-3, e


@pytest.mark.parametrize("method", INCOMPLETE)
def test_incomplete_methods_fail_even_with_vci(method):
    e = _errors(method, "vci", {})
    assert e["e_u"] > 0.5, e
