"""Benchmark: the distributed static FE or meshfree solve of plate-hole, on 1 and N ranks.

``mpiexec -n N python -m dolfinx_meshfree.bench distributed [--mesh-size 0.012]
[--method fem-p1|fem-p2|efgm|rkpm|rpim] [--support 2.0] [--repeat 2] [--petsc KEY=VALUE ...]
[--json PATH]``; ``--halo 1.5,2,3`` measures instead the meshfree halo (nodes per rank) for
each support factor (space only, no solve).

Meshfree methods: the distributed space (owned nodes, exact supports, halo by box exchange;
``space``, timed once, collective) and then the same passes as FE (Nitsche data for EFGM /
RKPM, as the scene's ``dirichlet=auto``); the stage-by-stage breakdown is FE-only.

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


def _stages(tm, space, p, qdeg, options) -> dict[str, tuple[float, float]]:  # noqa: ANN001
    """(wall of the slowest rank, this rank's CPU) of each stage of the distributed solve.

    The steps of ``solve_linear``'s distributed path, one by one, each between barriers: the
    two local stages (operators, local assembly) involve no communication, so their CPU
    time is the work of the rank; the global stages include MPI waits (busy-polled by MPICH).
    """
    from dolfinx_meshfree import distributed as dist
    from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector, sparsity
    from dolfinx_meshfree.integration import integration_operators
    from dolfinx_meshfree.materials.hooke import isotropic_tensor, lame_parameters
    from dolfinx_meshfree.quadrature import facet_quadrature
    from dolfinx_meshfree.solvers.boundary import boundary_nodes

    comm = tm.mesh.comm
    out: dict[str, tuple[float, float]] = {}
    state: dict[str, object] = {}

    def timed(name, fn) -> None:  # noqa: ANN001
        comm.Barrier()
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        out[name] = (comm.allreduce(wall, op=MPI.MAX), cpu)

    def operators() -> None:
        _, state["op"], state["quad"] = integration_operators(
            "gauss", tm.mesh, space, qdeg, distributed=True)

    def local_assembly() -> None:
        op, quad = state["op"], state["quad"]
        C = isotropic_tensor(*lame_parameters(p.E, p.nu))[:2, :2, :2, :2]
        a = np.zeros((quad.size, 2, 3, 2, 3))
        a[:, :, 1:, :, 1:] = C
        state["K"] = assemble_matrix(op, op, a, sparsity(op, op))
        b = np.zeros(space.n * 2)
        for tr in plate_hole.problem(p)[1]:
            fq = facet_quadrature(tm.mesh, tm.facets(tr.group), qdeg + 1)
            f = np.zeros((fq.size, 2, 3))
            f[:, :, 0] = tr.value(fq.x, fq.normal, 0.0)
            b += assemble_vector(space.operators(fq), f)
        state["b"] = b

    def global_system() -> None:
        dofs = [boundary_nodes(tm, space, "left") * 2, boundary_nodes(tm, space, "bottom") * 2 + 1]
        dofs = np.unique(np.concatenate(dofs))
        state["layout"] = layout = dist.dof_layout(space, 2)
        state["A"], state["bv"] = dist.global_system(
            state["K"], state["b"], layout, dofs, np.zeros(len(dofs)))

    def solve() -> None:
        state["x"] = dist.solve_local(state["A"], state["bv"], state["layout"], options,
                                      space.node_coordinates())

    from dolfinx_meshfree.scenes import plate_hole

    for name, fn in [("operators", operators), ("local_assembly", local_assembly),
                     ("global_system", global_system), ("solve", solve)]:
        timed(name, fn)
    state["A"].destroy()
    state["bv"].destroy()
    return out


def _settings(a: argparse.Namespace, support: float):  # noqa: ANN202
    from dolfinx_meshfree.meshfree import MeshfreeSettings
    from dolfinx_meshfree.spaces import RBF_DEFAULT_KERNEL

    return MeshfreeSettings(method=a.method, support=support,
                            kernel=RBF_DEFAULT_KERNEL.get(a.method, "spline2"))


def _halo_sweep(tm, a: argparse.Namespace, supports: list[float]) -> int:  # noqa: ANN001
    """Halo nodes (ghosts) per rank of the distributed meshfree space for each support."""
    from dolfinx_meshfree.spaces import make_space

    comm = tm.mesh.comm
    rows = []
    for s in supports:  # a handful of support factors
        comm.Barrier()
        t0 = time.perf_counter()
        space = make_space(a.method, tm.mesh, _settings(a, s), distributed=True)
        wall = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        im = space.index_map
        ghosts = comm.gather(im.num_ghosts, root=0)
        owned = comm.gather(im.size_local, root=0)
        rows.append({"support": s, "owned_nodes_per_rank": owned,
                     "ghost_nodes_per_rank": ghosts, "space_wall": wall})
        if comm.rank == 0:
            ratio = ", ".join(f"{g / max(o, 1):.3f}" for g, o in zip(ghosts, owned, strict=True))
            print(f"support {s:g}: owned {owned}, halo {ghosts} (halo / owned {ratio}), "
                  f"space {wall:.2f} s")
        del space
    if comm.rank == 0 and a.json:
        write_json_atomic(a.json, {"ranks": comm.size, "method": a.method,
                                   "mesh_size": a.mesh_size, "halo": rows})
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; rank 0 prints (and writes) the results."""
    from dolfinx_meshfree.scenes import plate_hole
    from dolfinx_meshfree.solvers.static import solve_elasticity
    from dolfinx_meshfree.spaces import fe_space, make_space, quadrature_degree

    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench distributed")
    ap.add_argument("--mesh-size", type=float, default=0.012,
                    help="plate-hole mesh_size [m] (0.012: 5.5e5 P1 DOFs)")
    ap.add_argument("--method", default="fem-p1",
                    choices=["fem-p1", "fem-p2", "efgm", "rkpm", "rpim"])
    ap.add_argument("--support", type=float, default=2.0, help="meshfree support factor")
    ap.add_argument("--halo", default=None, metavar="S1,S2,...",
                    help="meshfree: halo nodes per rank for these support factors (no solve)")
    ap.add_argument("--repeat", type=int, default=2,
                    help="passes after the warm-up pass (0: report the first pass)")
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
    meshfree = a.method not in ("fem-p1", "fem-p2")
    if meshfree and a.halo:
        return _halo_sweep(tm, a, [float(v) for v in a.halo.split(",")])
    t0 = time.perf_counter()
    if meshfree:
        space = make_space(a.method, tm.mesh, _settings(a, a.support), distributed=True)
        index_map, qdeg = space.index_map, quadrature_degree(a.method, meshfree=4)
    else:
        space = fe_space(tm.mesh, a.method)
        index_map, qdeg = space.V.dofmap.index_map, quadrature_degree(a.method)
    t_space = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    dirichlet, tractions = plate_hole.problem(p)
    best: dict[str, float] = {}
    cpu_best = np.inf
    for k in range(a.repeat + 1):
        comm.Barrier()
        c0 = time.process_time()
        sol = solve_elasticity(tm, space, p.E, p.nu, dirichlet, tractions, quad_degree=qdeg,
                               petsc_options=options)
        cpu = time.process_time() - c0
        if k == 0 and a.repeat > 0:  # warm-up
            continue
        wall = {s: comm.allreduce(v, op=MPI.MAX) for s, v in sol.timings.items()}
        if not best or sum(wall.values()) < sum(best.values()):
            best = wall
        cpu_best = min(cpu_best, cpu)
    if a.repeat == 0:
        sol = None  # one pass only (large cases): free its operators before the report
    dofs = index_map.size_global * 2
    stages = {} if meshfree else _stages(tm, space, p, qdeg, options)
    stage_cpu = comm.gather({k: v[1] for k, v in stages.items()}, root=0)
    rss = comm.gather(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, root=0)
    cpus = comm.gather(cpu_best, root=0)
    owned = comm.gather(index_map.size_local * 2, root=0)
    ghosts = comm.gather(index_map.num_ghosts, root=0)
    if comm.rank == 0:
        result = {
            "ranks": comm.size, "method": a.method, "mesh_size": a.mesh_size, "dofs": dofs,
            "support": a.support if meshfree else None, "space_wall": t_space,
            "ghost_nodes_per_rank": ghosts,
            "petsc": options, "mesh_wall": t_mesh, "wall": best,
            "assembly_plus_solve": best["assembly"] + best["solve"],
            "cpu_per_rank": cpus, "max_rss_mb_per_rank": rss,
            "max_rss_mb_per_rank_after_mesh": rss_mesh, "owned_dofs_per_rank": owned,
            "stage_wall": {k: v[0] for k, v in stages.items()}, "stage_cpu_per_rank": stage_cpu,
        }
        print(f"{comm.size} rank(s), {dofs} DOFs ({a.method}), owned per rank {owned}")
        print(f"  mesh (gmsh on rank 0 + partition) {t_mesh:.2f} s; space {t_space:.2f} s; "
              f"ghost nodes per rank {ghosts}")
        for s, v in best.items():
            print(f"  {s:16s} {v:8.3f} s (slowest rank)")
        print(f"  assembly + solve {result['assembly_plus_solve']:.3f} s")
        print(f"  CPU per rank (one pass) {', '.join(f'{c:.2f}' for c in cpus)} s")
        if stages:
            print("  stages one by one (wall of the slowest rank; CPU per rank):")
        for k, v in stages.items():
            cpus_k = ", ".join(f"{c[k]:.2f}" for c in stage_cpu)
            print(f"    {k:16s} {v[0]:8.3f} s; CPU {cpus_k} s")
        print(f"  peak RSS per rank {', '.join(f'{r:.0f}' for r in rss)} MB (after the mesh: "
              f"{', '.join(f'{r:.0f}' for r in rss_mesh)} MB)")
        if a.json:
            write_json_atomic(a.json, result)
    return 0
