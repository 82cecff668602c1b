"""Adaptive steps for u-p consolidation (dynamic.simulate, adapt_tol): accuracy per step."""

import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.scenes import column_consolidation as cons
from dolfinx_meshfree.scenes import split_overrides
from dolfinx_meshfree.solvers.dynamic import Options


def _metrics(**sets):
    params, _ = split_overrides(cons, {k: str(v) for k, v in sets.items()})
    return cons.solve(params, "fem-q1", None)[0]["metrics"]


def test_adaptive_steps_reach_the_grid_accuracy_with_fewer_steps():
    fixed = _metrics(mesh_size=1.0)
    adaptive = _metrics(mesh_size=1.0, adaptive="on")  # adapt_tol = 3e-3
    assert adaptive["terzaghi_error"] <= fixed["terzaghi_error"]
    assert adaptive["steps"] < 0.6 * fixed["steps"]
    assert adaptive["rejected_steps"] <= 3
    tight = _metrics(mesh_size=1.0, adaptive="on", adapt_tol=1e-3)  # the tolerance counts
    assert tight["steps"] > adaptive["steps"]
    assert tight["terzaghi_error"] < adaptive["terzaghi_error"]
    assert "rejected_steps" not in fixed


def test_adaptive_options_are_checked():
    with pytest.raises(InputError, match="adaptive steps"):
        Options(mode="dynamic", adapt_tol=1e-3)
    with pytest.raises(InputError, match="adaptive steps"):
        Options(mode="quasi-static", adapt_tol=1e-3, adapt_first=0.0)
