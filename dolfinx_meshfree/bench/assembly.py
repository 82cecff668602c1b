"""Benchmark: plane-strain elasticity assembly, dolfinx vs the custom assembler (FE operators).

``python -m dolfinx_meshfree.bench assembly [--n 200] [--cell triangle] [--repeat 3] [--json PATH]``

Both are timed in the same run, after warm-up (form JIT, numba JIT): best of ``repeat``.
The custom path times the matrix scatter given the pointwise tangent; building the operators
(basix tabulation, once per run in Total Lagrangian) is reported separately.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from dolfinx_meshfree._host import MPI, dolfinx, ufl
from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector, sparsity
from dolfinx_meshfree.io.output import write_json_atomic
from dolfinx_meshfree.physics.elastic import elasticity_tangent, linear_elastic_residual
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.spaces.fe import FESpace


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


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
    pattern = sparsity(op, op)
    t_pattern = time.perf_counter() - t0
    tangent = elasticity_tangent(quad.size, 2, E, nu)
    coef = uh.x.array.reshape(-1, 2)

    def custom_matrix():
        assemble_matrix(op, op, tangent, pattern)

    def custom_vector():
        _, g = op.interpolate(coef)
        assemble_vector(op, linear_elastic_residual(g, np.zeros((quad.size, 2)), E, nu))

    f_fixed = linear_elastic_residual(op.interpolate(coef)[1], np.zeros((quad.size, 2)), E, nu)

    def custom_vector_scatter():
        assemble_vector(op, f_fixed)

    for f in (dolfinx_matrix, dolfinx_vector, custom_matrix, custom_vector, custom_vector_scatter):
        f()  # warm-up: JIT
    res = {
        "mesh": f"{a.n}x{a.n} {a.cell} P{a.degree}",
        "dofs": int(V.dofmap.index_map.size_global * 2),
        "dolfinx_matrix_s": _best(dolfinx_matrix, a.repeat),
        "custom_matrix_s": _best(custom_matrix, a.repeat),
        "dolfinx_vector_s": _best(dolfinx_vector, a.repeat),
        "custom_vector_s": _best(custom_vector, a.repeat),
        "custom_vector_scatter_only_s": _best(custom_vector_scatter, a.repeat),
        "custom_operators_once_s": t_ops,
        "custom_pattern_once_s": t_pattern,
    }
    res["matrix_ratio_custom_over_dolfinx"] = res["custom_matrix_s"] / res["dolfinx_matrix_s"]
    res["vector_ratio_custom_over_dolfinx"] = res["custom_vector_s"] / res["dolfinx_vector_s"]
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for k, val in res.items():
        print(f"{k:34s} {val:.4g}" if isinstance(val, float) else f"{k:34s} {val}")
    if a.json:
        write_json_atomic(a.json, res)
    return 0
