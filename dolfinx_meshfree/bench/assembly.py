"""Benchmark: plane-strain elasticity assembly, dolfinx vs the custom assembler (FE operators).

``python -m dolfinx_meshfree.bench assembly [--n 200] [--cell triangle] [--repeat 3] [--json PATH]``

Both are timed in the same run, after warm-up (form JIT, numba JIT): best of ``repeat``, in
wall time (``*_s``) and in process CPU time (``*_cpu_s``, the fairer figure on a shared
machine; the ratios ``*_ratio_*`` are wall, ``*_cpu_ratio_*`` CPU). The custom matrix is the
scatter given the pointwise tangent, through the :class:`~dolfinx_meshfree.assembly.MatrixPlan`
built once; the custom vector is the whole residual path: Grad u at the points (compiled
gather), the pointwise physics (compiled plane-strain Hooke) and the scatter. Building the
operators (basix tabulation, once per run in Total Lagrangian) and the plan are reported
separately.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from dolfinx_meshfree._host import MPI, dolfinx, ufl
from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector, matrix_plan
from dolfinx_meshfree.io.output import write_json_atomic
from dolfinx_meshfree.physics.elastic import elasticity_tangent, linear_elastic_residual
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.spaces.fe import FESpace


def _best(fn, repeat: int) -> tuple[float, float]:
    """(wall, CPU) seconds: the best of ``repeat`` calls of each."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - t0)
    return min(wall), min(cpu)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the ratios."""
    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench assembly")
    ap.add_argument("--n", type=int, default=200, help="cells per side of the unit square")
    ap.add_argument("--cell", choices=["triangle", "quadrilateral"], default="triangle")
    ap.add_argument("--degree", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", help="write the results here")
    a = ap.parse_args(argv)
    E, nu = 1000.0, 0.3
    ct = getattr(dolfinx.mesh.CellType, a.cell)
    mesh = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, a.n, a.n, ct)
    qdeg = 2 * (a.degree - 1) if a.degree > 1 else 2
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", a.degree, (2,)))
    S = dolfinx.fem.functionspace(mesh, ("Lagrange", a.degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    lmbda, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    eps = lambda w: ufl.sym(ufl.grad(w))  # noqa: E731
    sig = lambda w: lmbda * ufl.tr(eps(w)) * ufl.Identity(2) + 2 * mu * eps(w)  # noqa: E731
    dx = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": qdeg})
    uh = dolfinx.fem.Function(V)
    uh.interpolate(lambda x: np.stack([0.01 * x[0] * x[1], -0.02 * x[0] ** 2]))
    a_form = dolfinx.fem.form(ufl.inner(sig(u), eps(v)) * dx)
    L_form = dolfinx.fem.form(ufl.inner(sig(uh), eps(v)) * dx)
    A = dolfinx.fem.petsc.create_matrix(a_form)
    b = dolfinx.fem.petsc.create_vector(V)

    def dolfinx_matrix():
        A.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(A, a_form)
        A.assemble()

    def dolfinx_vector():
        with b.localForm() as bl:
            bl.set(0.0)
        dolfinx.fem.petsc.assemble_vector(b, L_form)

    t0 = time.perf_counter()
    quad = cell_quadrature(mesh, qdeg)
    op = FESpace(S).operators(quad)
    t_ops = time.perf_counter() - t0
    t0 = time.perf_counter()
    pattern = matrix_plan(op, op)
    t_pattern = time.perf_counter() - t0
    tangent = elasticity_tangent(quad.size, 2, E, nu)
    coef = uh.x.array.reshape(-1, 2)

    def custom_matrix():
        assemble_matrix(op, op, tangent, pattern)

    zero_body = np.zeros((quad.size, 2))

    def custom_vector():
        assemble_vector(op, linear_elastic_residual(op.gradient(coef), zero_body, E, nu))

    f_fixed = linear_elastic_residual(op.gradient(coef), zero_body, E, nu)

    def custom_vector_scatter():
        assemble_vector(op, f_fixed)

    for f in (dolfinx_matrix, dolfinx_vector, custom_matrix, custom_vector, custom_vector_scatter):
        f()  # warm-up: JIT
    res = {
        "mesh": f"{a.n}x{a.n} {a.cell} P{a.degree}",
        "dofs": int(V.dofmap.index_map.size_global * 2),
    }
    timed = {
        "dolfinx_matrix": dolfinx_matrix,
        "custom_matrix": custom_matrix,
        "dolfinx_vector": dolfinx_vector,
        "custom_vector": custom_vector,
        "custom_vector_scatter_only": custom_vector_scatter,
    }
    for name, fn in timed.items():
        res[f"{name}_s"], res[f"{name}_cpu_s"] = _best(fn, a.repeat)
    res["custom_operators_once_s"] = t_ops
    res["custom_plan_once_s"] = t_pattern
    for kind in ("matrix", "vector"):
        res[f"{kind}_ratio_custom_over_dolfinx"] = (
            res[f"custom_{kind}_s"] / res[f"dolfinx_{kind}_s"]
        )
        res[f"{kind}_cpu_ratio_custom_over_dolfinx"] = (
            res[f"custom_{kind}_cpu_s"] / res[f"dolfinx_{kind}_cpu_s"]
        )
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for k, val in res.items():
        print(f"{k:34s} {val:.4g}" if isinstance(val, float) else f"{k:34s} {val}")
    if a.json:
        write_json_atomic(a.json, res)
    return 0
