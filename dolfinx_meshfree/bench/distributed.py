"""Benchmark: the distributed static FE solve of plate-hole, on 1 and N ranks.

``mpiexec -n N python -m dolfinx_meshfree.bench distributed [--mesh-size 0.012]
[--method fem-p1] [--repeat 2] [--petsc KEY=VALUE ...] [--json PATH]``

The mesh is built once (gmsh on rank 0, partitioned by dolfinx; not timed as a stage). Each
pass is :func:`dolfinx_meshfree.solvers.static.solve_elasticity` on the distributed path
(``petsc_options``): quadrature and FE operators on the owned cells (``shape_functions``), local
assembly by the one assembler + PETSc COO assembly + Dirichlet elimination (``assembly``), the
KSP solve (``solve``; CG + GAMG with the rigid-body near null space by default). The first
pass warms up (numba cache, PETSc set-up) and is not reported; the best of ``repeat`` passes
is. Wall times are those of the slowest rank; CPU time (process_time, robust to other jobs on
the cores; MPI waits busy-poll and count) and peak memory (max RSS, after the mesh stage and
at the end: rank 0 also holds gmsh's whole mesh) are reported per rank.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from dolfinx_meshfree._host import MPI
from dolfinx_meshfree.io.output import write_json_atomic

DEFAULT_PETSC = {"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": "1e-10"}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; rank 0 prints (and writes) the results."""
    from dolfinx_meshfree.scenes import plate_hole
    from dolfinx_meshfree.solvers.static import solve_elasticity
    from dolfinx_meshfree.spaces import fe_space, quadrature_degree

    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench distributed")
    ap.add_argument("--mesh-size", type=float, default=0.012,
                    help="plate-hole mesh_size [m] (0.012: 5.5e5 P1 DOFs)")
    ap.add_argument("--method", default="fem-p1", choices=["fem-p1", "fem-p2"])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--petsc", action="append", default=None, metavar="KEY=VALUE",
                    help="PETSc options (default: CG + GAMG, rtol 1e-10)")
    ap.add_argument("--json", help="write the results here (rank 0)")
    a = ap.parse_args(argv)
    options = DEFAULT_PETSC if a.petsc is None else dict(i.split("=", 1) for i in a.petsc)
    comm = MPI.COMM_WORLD
    p = plate_hole.Parameters(mesh_size=a.mesh_size)
    t0 = time.perf_counter()
    tm = plate_hole.mesh(p)
    t_mesh = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    rss_mesh = comm.gather(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, root=0)
    space = fe_space(tm.mesh, a.method)
    dirichlet, tractions = plate_hole.problem(p)
    qdeg = quadrature_degree(a.method)
    best: dict[str, float] = {}
    cpu_best = np.inf
    for k in range(a.repeat + 1):
        comm.Barrier()
        c0 = time.process_time()
        sol = solve_elasticity(tm, space, p.E, p.nu, dirichlet, tractions, quad_degree=qdeg,
                               petsc_options=options)
        cpu = time.process_time() - c0
        if k == 0:  # warm-up
            continue
        wall = {s: comm.allreduce(v, op=MPI.MAX) for s, v in sol.timings.items()}
        if not best or sum(wall.values()) < sum(best.values()):
            best = wall
        cpu_best = min(cpu_best, cpu)
    dofs = space.V.dofmap.index_map.size_global * 2
    rss = comm.gather(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, root=0)
    cpus = comm.gather(cpu_best, root=0)
    owned = comm.gather(space.V.dofmap.index_map.size_local * 2, root=0)
    if comm.rank == 0:
        result = {
            "ranks": comm.size, "method": a.method, "mesh_size": a.mesh_size, "dofs": dofs,
            "petsc": options, "mesh_wall": t_mesh, "wall": best,
            "assembly_plus_solve": best["assembly"] + best["solve"],
            "cpu_per_rank": cpus, "max_rss_mb_per_rank": rss,
            "max_rss_mb_per_rank_after_mesh": rss_mesh, "owned_dofs_per_rank": owned,
        }
        print(f"{comm.size} rank(s), {dofs} DOFs ({a.method}), owned per rank {owned}")
        print(f"  mesh (gmsh on rank 0 + partition) {t_mesh:.2f} s")
        for s, v in best.items():
            print(f"  {s:16s} {v:8.3f} s (slowest rank)")
        print(f"  assembly + solve {result['assembly_plus_solve']:.3f} s")
        print(f"  CPU per rank (one pass) {', '.join(f'{c:.2f}' for c in cpus)} s")
        print(f"  peak RSS per rank {', '.join(f'{r:.0f}' for r in rss)} MB (after the mesh: "
              f"{', '.join(f'{r:.0f}' for r in rss_mesh)} MB)")
        if a.json:
            write_json_atomic(a.json, result)
    return 0
