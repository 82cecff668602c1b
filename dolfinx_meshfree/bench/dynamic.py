"""Benchmark: one u-p time step of the consolidation column, four ways, in one run.

``python -m dolfinx_meshfree.bench dynamic [--mesh-size 0.12] [--repeat 2] [--json PATH]``

The column of ``column-consolidation`` (Q1/Q1 equal order, projection-stabilised, small
strain, first step dt = 0.1 s after the load) refined to ~20k unknowns. For each path the
Newton residual and tangent of the step are assembled (stress update at the quadrature points
included) and the linear system is solved once (PETSc MUMPS):

* ``fem-dolfinx``: the driver with ``backend="dolfinx"``: the cell integrals are the UFL forms
  of :mod:`dolfinx_meshfree.solvers.dynamic_fem` assembled by ``dolfinx.fem.petsc`` (P', A in
  quadrature functions from the same update_stress; boundary terms as in the other paths);
* ``fem-custom``: the driver's :func:`~dolfinx_meshfree.solvers.dynamic.evaluate` on FE
  operators (the one assembler);
* ``rkpm``, ``rpim``: the same on meshfree operators (shape functions timed separately).

Times are best of ``repeat`` after a warm-up (form and numba JIT excluded); ratios are
relative to ``fem-dolfinx``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from functools import partial

import numpy as np
import scipy.sparse as sp

from dolfinx_meshfree.meshfree import MeshfreeSettings
from dolfinx_meshfree.scenes import column_consolidation as cons
from dolfinx_meshfree.scenes import split_overrides
from dolfinx_meshfree.solvers import dynamic as dyn


def _best(fn, repeat):
    out, best = None, np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _csr(A):
    A.assemble()
    ai, aj, av = A.getValuesCSR()
    return sp.csr_array((av, aj, ai), shape=A.getSize())


def _model(p, method, settings):
    from dolfinx_meshfree.materials.hooke import Hooke
    from dolfinx_meshfree.physics.biot import BiotParameters
    from dolfinx_meshfree.scenes import _column
    from dolfinx_meshfree.solvers.boundary import Pressure

    tm = cons.mesh(p)
    t0 = time.perf_counter()
    su, spp = _column.spaces(tm, method, settings)
    t_space = time.perf_counter() - t0
    params = BiotParameters(rho=p.rho_sat, gravity=(0.0, 0.0), n0=p.n0, beta_w=p.beta_w,
                            mobility=p.mobility, rho_w=p.rho_w)
    model = dyn.Model(
        tm, su, Hooke(p.E, p.nu), params, p_space=spp,
        displacements=_column.oedometric_supports(),
        tractions=[_column.surface_load(p.load * 1e3)],
        pressures=[Pressure("top", lambda x, t: np.zeros(len(x)))],
    )
    opt = dyn.Options(mode="quasi-static", rate="small", quad_degree=2,
                      stabilization="projection", dirichlet="auto", nitsche_alpha=p.nitsche_alpha)
    return model, opt, t_space


def _step_system(s, state, dt):
    U = state.U.copy()
    pred = {"Ut": U, "Vt": None, "Pt": state.P.copy()}
    fixed, vals = dyn.strong_values(s, dt)
    x = np.concatenate([U.ravel(), state.P])
    x[fixed] = vals
    free = np.setdiff1d(np.arange(x.size), fixed)
    return x, free, pred


def _solve_time(K, R, free, repeat):
    def go():
        f = dyn.Factor(dyn.restrict(K, free))
        try:
            return f.solve(-R[free])
        finally:
            f.destroy()

    return _best(go, repeat)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the ratios."""
    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench dynamic")
    ap.add_argument("--mesh-size", type=float, default=0.12, help="column cell size [m]")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    p, _ = split_overrides(cons, {"mesh_size": str(args.mesh_size)})
    dt = 0.1
    rows = {}
    for name in ("fem-custom", "fem-dolfinx", "rkpm", "rpim"):
        method = "fem-q1" if name.startswith("fem") else name
        kernel = "wendland-c2" if name == "rpim" else "spline2"
        settings = replace(MeshfreeSettings(), method=method, kernel=kernel, support=2.0)
        model, opt, t_space = _model(p, method, settings)
        if name == "fem-dolfinx":
            opt = replace(opt, backend="dolfinx")
        t0 = time.perf_counter()
        s = dyn.setup(model, opt)
        t_setup = time.perf_counter() - t0
        state = dyn.initial_state(s)
        x, free, pred = _step_system(s, state, dt)
        nu = s.nu_dofs
        U, P = x[:nu].reshape(-1, 2), x[nu:]
        assemble = partial(_assemble, s, state, U, P, pred, dt)
        assemble()  # warm-up (form JIT, numba JIT)
        t_asm, (R, K) = _best(assemble, args.repeat)
        t_sol, _ = _solve_time(K, R, free, 1)
        rows[name] = {"dofs": int(x.size), "shape_functions": t_space + s.timings[
            "shape_functions"], "setup": t_setup, "assembly": t_asm, "solve": t_sol,
            "nnz": int(K.nnz)}
    ref = rows["fem-dolfinx"]
    for r in rows.values():
        r["assembly_ratio"] = r["assembly"] / ref["assembly"]
        r["solve_ratio"] = r["solve"] / ref["solve"]
    print(f"consolidation column, mesh_size {args.mesh_size} m, one step (assembly + solve)")
    print(f"{'path':12s} {'dofs':>7s} {'nnz':>9s} {'shape[s]':>9s} {'asm[s]':>8s} {'solve[s]':>8s}"
          f" {'asm/dolfinx':>11s} {'solve/dolfinx':>13s}")
    for k, r in rows.items():
        print(f"{k:12s} {r['dofs']:7d} {r['nnz']:9d} {r['shape_functions']:9.3f} "
              f"{r['assembly']:8.3f} {r['solve']:8.3f} {r['assembly_ratio']:11.2f} "
              f"{r['solve_ratio']:13.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


def _assemble(s, state, U, P, pred, dt):
    """The driver's residual and tangent of the step (its cell backend)."""
    ev = dyn.evaluate(s, state, U, P, dt, dt, pred)
    return ev.R, ev.K


if __name__ == "__main__":
    raise SystemExit(main())
