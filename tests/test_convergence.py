"""Optimal convergence of FE solves through the custom assembler; plate-hole refinement."""

import numpy as np
import pytest

from dolfinx_meshfree.materials.hooke import lame_parameters
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.metrics import elastic_error_indicators
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.scenes import run_scene
from dolfinx_meshfree.solvers.boundary import Displacement
from dolfinx_meshfree.solvers.static import solve_elasticity
from dolfinx_meshfree.spaces import make_space

E, NU = 1000.0, 0.3
LMBDA, MU = lame_parameters(E, NU)
PI = np.pi


def u_exact(x):
    s = np.sin(PI * x[:, 0]) * np.sin(PI * x[:, 1])
    return np.stack([s, s], axis=1)


def grad_exact(x):
    cs = PI * np.cos(PI * x[:, 0]) * np.sin(PI * x[:, 1])
    sc = PI * np.sin(PI * x[:, 0]) * np.cos(PI * x[:, 1])
    g = np.stack([np.stack([cs, sc], -1), np.stack([cs, sc], -1)], -2)
    return g


def body(x):
    """b = -div sigma = -[(lambda + mu) grad div u + mu lap u] for u = (s, s)."""
    s = np.sin(PI * x[:, 0]) * np.sin(PI * x[:, 1])
    cc = np.cos(PI * x[:, 0]) * np.cos(PI * x[:, 1])
    comp = (LMBDA + MU) * PI**2 * (cc - s) - 2 * MU * PI**2 * s
    return -np.stack([comp, comp], axis=1)


def l2_error(method, cell, n):
    tm = build(builders.rectangle, lx=1.0, ly=1.0, nx=n, ny=n, cell=cell)
    space = make_space(method, tm.mesh)
    zero = lambda x, t: np.zeros((len(x), 2))  # noqa: E731
    bcs = [Displacement(g, (0, 1), zero) for g in ("bottom", "right", "top", "left")]
    degree = 2 if method.endswith("2") else 1
    sol = solve_elasticity(tm, space, E, NU, bcs, quad_degree=2 * degree + 1, body=body)
    q = cell_quadrature(tm.mesh, 2 * degree + 3)
    err = elastic_error_indicators(
        space.operators(q), q.x, sol.coefficients, u_exact, grad_exact, E, NU
    )
    return err["e_u"], err["e_energy"]


@pytest.mark.parametrize(
    "method, cell, rate",
    [("fem-p1", "triangle", 1.9), ("fem-q1", "quadrilateral", 1.9),
     ("fem-p2", "triangle", 2.9), ("fem-q2", "quadrilateral", 2.9)],
)
def test_manufactured_l2_rate(method, cell, rate):
    ns = [8, 16, 32] if method.endswith("1") else [4, 8, 16]
    errs = np.array([l2_error(method, cell, n)[0] for n in ns])
    slope = np.polyfit(np.log(1.0 / np.array(ns)), np.log(errs), 1)[0]
    assert slope >= rate, (errs, slope)


def test_plate_hole_fem_p2_decreases_under_refinement():
    e = [
        run_scene("plate-hole", "fem-p2", {"mesh_size": str(h)}, None)["errors"]
        for h in (1.0, 0.5, 0.25)
    ]
    eu = [x["e_u"] for x in e]
    een = [x["e_energy"] for x in e]
    assert eu[0] > eu[1] > eu[2] and een[0] > een[1] > een[2]
    assert eu[2] < 0.05  # percent


def l2_error_meshfree(method, n):
    """Manufactured solution on an n x n node grid, the same as :func:`l2_error`.

    The nodes are the quadrilateral mesh's vertices; the essential condition is the method's
    ``auto`` technique (Nitsche for EFGM/RKPM, strong elimination for interpolating RPIM),
    integrated with degree 4 on the cells (the rational shape functions are not polynomials).
    """
    tm = build(builders.rectangle, lx=1.0, ly=1.0, nx=n, ny=n, cell="quadrilateral")
    space = make_space(method, tm.mesh)
    zero = lambda x, t: np.zeros((len(x), 2))  # noqa: E731
    bcs = [Displacement(g, (0, 1), zero) for g in ("bottom", "right", "top", "left")]
    sol = solve_elasticity(tm, space, E, NU, bcs, quad_degree=4, body=body)
    q = cell_quadrature(tm.mesh, 6)
    err = elastic_error_indicators(
        space.operators(q), q.x, sol.coefficients, u_exact, grad_exact, E, NU
    )
    return err["e_u"], err["e_energy"]


# measured at n = 6, 12, 24 (percent): EFGM = RKPM (linear MLS and RK bases coincide)
# e_u 0.1120, 0.02472, 0.004943, rates L2 2.25, energy 1.21; RPIM e_u 3.483, 0.7768, 0.1690,
# rates 2.18 and 1.32. Linear-basis theory: L2 rate 2, energy rate 1.
@pytest.mark.parametrize(
    "method, finest",
    [("efgm", 0.004943), ("rkpm", 0.004943), ("rpim", 0.1690)],
)
def test_meshfree_manufactured_rates(method, finest):
    ns = np.array([6, 12, 24])
    errs = np.array([l2_error_meshfree(method, n) for n in ns])
    h = np.log(1.0 / ns)
    rate_l2 = np.polyfit(h, np.log(errs[:, 0]), 1)[0]
    rate_energy = np.polyfit(h, np.log(errs[:, 1]), 1)[0]
    assert rate_l2 >= 1.9 and rate_energy >= 0.95, (errs, rate_l2, rate_energy)
    # the finest error within 5 % of its measured value: a changed method shows here
    assert errs[-1, 0] == pytest.approx(finest, rel=0.05), errs
