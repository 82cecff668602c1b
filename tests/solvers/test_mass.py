"""Lumped mass (solvers/mass.py): total mass kept, positive, frequencies close to consistent."""

from dataclasses import replace

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.scenes import column_dynamic as dyn
from dolfinx_meshfree.scenes import split_overrides
from dolfinx_meshfree.solvers.mass import lumped_mass, lumping_rule
from dolfinx_meshfree.solvers.modal import ElasticZone, natural_frequencies
from dolfinx_meshfree.spaces import make_space

RHO = 1820.0


def _column(cell="quadrilateral", size=1.0):
    return build(builders.column, height=10.0, width=2.0, mesh_size=size, cell=cell)


@pytest.mark.parametrize(
    "method, cell, rule",
    [("fem-q1", "quadrilateral", "row-sum"), ("fem-q2", "quadrilateral", "hrz"),
     ("fem-p2", "triangle", "hrz"), ("rkpm", "quadrilateral", "row-sum"),
     ("rpim", "quadrilateral", "hrz")],
)
def test_lumped_mass_keeps_the_total_and_is_positive(method, cell, rule):
    tm = _column(cell)
    space = make_space(method, tm.mesh)
    assert lumping_rule(space, "lumped-hrz") == "hrz"
    if rule == "row-sum" or method.startswith("fem"):
        assert lumping_rule(space) == rule
    quad = cell_quadrature(tm.mesh, 4)
    m = lumped_mass(space.operators(quad), quad.cell, RHO, rule)
    assert m.shape == (space.n,)
    assert np.all(m > 0)
    assert m.sum() == pytest.approx(RHO * 10.0 * 2.0, rel=1e-10)


def test_row_sum_of_quadratic_triangles_is_refused():
    """P2 vertex row sums are zero (int phi_vertex = 0 on a triangle): HRZ is the rule."""
    tm = _column("triangle")
    space = make_space("fem-p2", tm.mesh)
    quad = cell_quadrature(tm.mesh, 4)
    with pytest.raises(InputError, match="mass=consistent"):
        lumped_mass(space.operators(quad), quad.cell, RHO, "row-sum")


def _frequencies(method, size, mass):
    tm = _column(size=size)
    zones = {"domain": ElasticZone(1e6, 0.4, RHO)}
    return natural_frequencies(tm, make_space(method, tm.mesh), zones, [("bottom", (0, 1))],
                               n_modes=3, quad_degree=4, mass=mass).frequencies


def test_lumped_frequencies_converge_to_consistent():
    """Q1: lumping lowers the frequencies; the gap is O(h^2) (falls ~4x when h halves)."""
    gap = []
    for size in (1.0, 0.5):
        fc, fl = (_frequencies("fem-q1", size, m) for m in ("consistent", "lumped"))
        assert np.all(fl < fc)
        gap.append(np.abs(fl / fc - 1.0))
    assert np.all(gap[0] < 0.05) and np.all(gap[1] < 0.3 * gap[0]), gap
    fc, fl = (_frequencies("fem-q2", 1.0, m) for m in ("consistent", "lumped"))  # HRZ
    assert np.all(np.abs(fl / fc - 1.0) < 0.01), (fc, fl)


def test_column_dynamic_lumped_period():
    """The P wave column: the lumped period is as accurate as the consistent one (1 %).

    The front arrives later and more spread (measured 13.7 % against 0.2 % at h = 1, dt =
    0.01, trapezoidal rule: the lumped mass lowers the high frequencies, docs/performance.md).
    """
    out = {}
    for mass in ("consistent", "lumped"):
        params, _ = split_overrides(dyn, {"mass": mass})
        out[mass] = dyn.solve(params, "fem-q1", None)[0]["metrics"]
    assert out["lumped"]["period_error"] < 0.01 and out["consistent"]["period_error"] < 0.01
    assert out["consistent"]["arrival_error"] < out["lumped"]["arrival_error"] < 0.2
    with pytest.raises(InputError, match="custom"):
        dyn.solve(replace(split_overrides(dyn, {"mass": "lumped"})[0], assembler="dolfinx"),
                  "fem-q1", None)
