"""Whole runs with the cell integrals through dolfinx (UFL) equal runs through our assembler."""

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.scenes import column_consolidation as cons
from dolfinx_meshfree.scenes import column_dynamic as dyn
from dolfinx_meshfree.scenes import run_scene, split_overrides


@pytest.mark.parametrize(
    "module, method, sets",
    [
        (cons, "fem-q1", {"strain": "finite", "t_end": "1.0", "dt_first": "0.05"}),
        (cons, "fem-p2", {"cell": "triangle", "p_method": "fem-p1", "t_end": "0.5",
                          "dt_first": "0.05"}),
        (dyn, "fem-q2", {"strain": "finite", "load": "10", "t_end": "0.3"}),
    ],
)
def test_dolfinx_cells_give_the_same_trajectory(module, method, sets):
    hist = {}
    for assembler in ("custom", "dolfinx"):
        p, s = split_overrides(module, dict(sets, assembler=assembler))
        hist[assembler] = module.solve(p, method, s)[1]
    a, b = hist["custom"], hist["dolfinx"]
    assert np.abs(a["u_top"] - b["u_top"]).max() <= 1e-10 * np.abs(a["u_top"]).max()
    assert a["iterations"] == b["iterations"]
    Ua, Ub = a["state"].U, b["state"].U
    assert np.abs(Ua - Ub).max() <= 1e-10 * np.abs(Ua).max()
    if a["state"].P.size:
        Pa, Pb = a["state"].P, b["state"].P
        assert np.abs(Pa - Pb).max() <= 1e-10 * np.abs(Pa).max()


def test_dolfinx_cells_need_fe_spaces():
    with pytest.raises(InputError, match="FE spaces"):
        run_scene("column-dynamic", "rkpm", {"assembler": "dolfinx", "t_end": "0.02"}, None)
