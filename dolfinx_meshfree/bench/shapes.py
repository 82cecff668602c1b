"""Shape-function throughput: ``python -m dolfinx_meshfree.bench shapes [--json P] [--points N]``.

For N points (default 10^5) in the unit square, 101 x 101 nodes, linear basis, spline2 window
(RBF methods: Wendland C2), support = 2 c_I, this times value + gradient evaluation with
:func:`dolfinx_meshfree.meshfree.shape_functions` and reports *evaluations per second*, one
evaluation being one (point, neighbour) pair.  Rates are per CPU-second of this process (the
library is single-threaded here; on a shared machine wall time also counts other jobs);
the wall-clock rate is reported too.

The reference is a straightforward per-point Python loop (kept below: a k-d tree ball query,
then small numpy arrays per point, as the thesis's MoveFree does per ``loopPoint``), timed on a
subset of points; ``speedup_vs_loop`` is the ratio of the two rates.  PIM and RPIM come from
the polynomial/RBF modules and are skipped if those are not installed.

Methods of :data:`NUMPY_TWIN` are timed a second time with ``backend="numpy"`` (the vectorised
reference path of the compiled kernel) in the same run: ``numpy_evals_per_s`` and
``speedup_vs_numpy``.  Methods of :data:`TARGETS` also report ``target_evals_per_s`` and
``ratio_to_target`` (the rate of the default backend over the target).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from dolfinx_meshfree.meshfree import MeshfreeSettings, settings_radii, shape_functions
from dolfinx_meshfree.meshfree.api import REGISTRY
from dolfinx_meshfree.meshfree.kernels import get_kernel

Array = npt.NDArray[np.float64]

#: (method, kernel) pairs benchmarked.
CASES = {"efgm": "spline2", "rkpm": "spline2", "rpim": "wendland-c2", "pim": "spline2"}

#: Methods with a numba kernel whose numpy path is timed too (RPIM: meshfree/_rbf_jit.py).
NUMPY_TWIN = ("rpim",)

#: Throughput targets, evaluations per CPU-second (issue 16: compiled RPIM >= 1.5e6).
TARGETS = {"rpim": 1.5e6}


def _loop_mls(nodes: Array, points: Array, radii: Array, s: MeshfreeSettings, rk: bool) -> int:
    """Per-point loop EFGM (1.15) / RKPM (1.100) with full derivatives, linear basis."""
    kernel = get_kernel(s.kernel, s, nodes.shape[1])
    tree = cKDTree(nodes)
    evals = 0
    d = nodes.shape[1]
    for x in points:  # the straightforward reference: one point at a time
        nb = np.array(
            [
                i
                for i in tree.query_ball_point(x, radii.max())
                if np.linalg.norm(x - nodes[i]) < radii[i]
            ]
        )
        delta = x - nodes[nb]
        dist = np.linalg.norm(delta, axis=1)
        r = dist / radii[nb]
        w, dwr = kernel(r)
        dw = (dwr / (radii[nb] ** 2 * np.where(r > 0, r, 1.0)))[:, None] * delta
        if rk:
            P = np.hstack([np.ones((len(nb), 1)), delta])  # p(x - x_I)
            dP = np.zeros((len(nb), d + 1, d))
            dP[:, 1:, :] = np.eye(d)
        else:
            P = np.hstack([np.ones((len(nb), 1)), nodes[nb]])  # p(x_I)
        M = P.T @ (w[:, None] * P)
        Minv = np.linalg.inv(M)
        if rk:
            b = Minv[:, 0]
            phi = w * (P @ b)
            dphi = np.empty((len(nb), d))
            for j in range(d):
                dM = dP[:, :, j].T @ (w[:, None] * P) + P.T @ (w[:, None] * dP[:, :, j])
                dM += P.T @ (dw[:, j, None] * P)
                db = -Minv @ dM @ b
                dphi[:, j] = (dP[:, :, j] @ b + P @ db) * w + (P @ b) * dw[:, j]
        else:
            p = np.concatenate([[1.0], x])
            V = Minv @ p
            phi = w * (P @ V)
            dphi = np.empty((len(nb), d))
            for j in range(d):
                dM = P.T @ (dw[:, j, None] * P)
                dp = np.zeros(d + 1)
                dp[1 + j] = 1.0
                Vj = Minv @ (dp - dM @ V)
                dphi[:, j] = w * (P @ Vj) + dw[:, j] * (P @ V)
        evals += phi.size + 0 * dphi.size
    return evals


def _loop_rpim(nodes: Array, points: Array, radii: Array, s: MeshfreeSettings) -> int:
    """Per-point loop RPIM (1.172)-(1.173): local G = [[B, P], [P^T, 0]] per point."""
    kernel = get_kernel(s.kernel, s, nodes.shape[1])
    tree = cKDTree(nodes)
    rad = float(radii.max())
    evals = 0
    for x in points:
        nb = np.array(tree.query_ball_point(x, rad))
        X = nodes[nb]
        n, d = X.shape
        B = kernel(np.linalg.norm(X[:, None] - X[None], axis=-1) / rad)[0]
        P = np.hstack([np.ones((n, 1)), X])
        G = np.block([[B, P], [P.T, np.zeros((d + 1, d + 1))]])
        delta = x - X
        dist = np.linalg.norm(delta, axis=1)
        bx, dbx = kernel(dist / rad)
        rhs = [np.concatenate([bx, [1.0], x])]
        for j in range(d):
            g = dbx / rad * delta[:, j] / np.where(dist > 0, dist, 1.0)
            e = np.zeros(d + 1)
            e[1 + j] = 1.0
            rhs.append(np.concatenate([g, e]))
        sol = np.linalg.solve(G, np.array(rhs).T)  # G symmetric: phi = G^-1 [b; p]
        evals += sol[:n, 0].size
    return evals


def _loop_pim(nodes: Array, points: Array, s: MeshfreeSettings) -> int:
    """Per-point loop PIM (1.161)-(1.163): the m = d + 1 nearest nodes, phi = p^T P^-1."""
    tree = cKDTree(nodes)
    d = nodes.shape[1]
    evals = 0
    for x in points:
        _, nb = tree.query(x, k=d + 1)
        P = np.hstack([np.ones((d + 1, 1)), nodes[nb] - x])
        Pinv = np.linalg.inv(P)
        phi = Pinv[0]
        dphi = Pinv[1:]
        evals += phi.size + 0 * dphi.size
    return evals


def _rate(fn, *args) -> tuple[float, float, int]:  # noqa: ANN001
    """(evals per CPU-second, evals per wall-second, evals) of ``fn(*args) -> evals``."""
    c0, t0 = time.process_time(), time.perf_counter()
    evals = fn(*args)
    c, t = time.process_time() - c0, time.perf_counter() - t0
    return evals / max(c, 1e-9), evals / max(t, 1e-9), evals


def run(n_points: int, loop_points: int = 2000, seed: int = 0, repeat: int = 2) -> dict:
    """Benchmark every available method of :data:`CASES`; returns the JSON-able result."""
    g = np.linspace(0.0, 1.0, 101)
    nodes = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    points = np.random.default_rng(seed).random((n_points, 2))
    sub = points[:loop_points]
    out: dict = {"points": n_points, "nodes": len(nodes), "dim": 2, "methods": {}}
    for method, kernel in CASES.items():
        if method not in REGISTRY:
            continue
        s = MeshfreeSettings(
            method=method, kernel=kernel, basis_order=1, support=2.0, derivatives="fast"
        )

        def vec(s=s) -> int:  # noqa: ANN001
            return shape_functions(nodes, points, s).phi.nnz

        shape_functions(nodes, points[:100], s)  # warm-up (imports, numba cache)
        runs = [_rate(vec) for _ in range(repeat)]  # best of ``repeat`` (shared machines)
        cpu_rate, wall_rate, evals = max(runs)
        radii = settings_radii(nodes, sub, s)
        if method in ("efgm", "rkpm"):
            loop = (_loop_mls, nodes, sub, radii, s, method == "rkpm")
        elif method == "rpim":
            loop = (_loop_rpim, nodes, sub, radii, s)
        else:
            loop = (_loop_pim, nodes, sub, s)
        loop_cpu = max(_rate(*loop)[0] for _ in range(repeat))  # best of ``repeat`` too
        res = {
            "evals_per_s": cpu_rate,
            "speedup_vs_loop": cpu_rate / loop_cpu,
            "wall_evals_per_s": wall_rate,
            "loop_evals_per_s": loop_cpu,
            "neighbors_mean": evals / n_points,
        }
        if method in NUMPY_TWIN:
            s_np = dataclasses.replace(s, backend="numpy")

            def vec_np(s_np=s_np) -> int:  # noqa: ANN001
                return shape_functions(nodes, points, s_np).phi.nnz

            np_cpu = max(_rate(vec_np)[0] for _ in range(repeat))
            res.update(numpy_evals_per_s=np_cpu, speedup_vs_numpy=cpu_rate / np_cpu)
        if method in TARGETS:
            res.update(
                target_evals_per_s=TARGETS[method], ratio_to_target=cpu_rate / TARGETS[method]
            )
        out["methods"][method] = res
    return out


def main(argv: list[str]) -> int:
    """CLI entry: print a table, optionally write ``--json``."""
    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench shapes")
    ap.add_argument("--json", type=Path, default=None, help="write the result as JSON here")
    ap.add_argument("--points", type=int, default=100_000, help="evaluation points (2D)")
    ap.add_argument("--loop-points", type=int, default=2000, help="points for the loop reference")
    args = ap.parse_args(argv)
    res = run(args.points, args.loop_points)
    for name, r in res["methods"].items():
        print(
            f"{name:6s} {r['evals_per_s']:.3e} evals/s (cpu)  {r['wall_evals_per_s']:.3e} (wall)"
            f"  x{r['speedup_vs_loop']:.1f} vs loop  ({r['neighbors_mean']:.1f} nbrs/pt)"
        )
        if "numpy_evals_per_s" in r:
            print(
                f"{'':6s} numpy path {r['numpy_evals_per_s']:.3e} evals/s (cpu)"
                f"  x{r['speedup_vs_numpy']:.1f} compiled vs numpy"
            )
        if "target_evals_per_s" in r:
            print(
                f"{'':6s} target {r['target_evals_per_s']:.3e} evals/s:"
                f"  ratio {r['ratio_to_target']:.2f}"
            )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp.write_text(json.dumps(res, indent=2))
        tmp.replace(args.json)
    return 0
