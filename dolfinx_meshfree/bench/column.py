"""Benchmark: ``column-consolidation`` accuracy and in-process CPU per method, mesh and step grid.

``python -m dolfinx_meshfree.bench column [--mesh-size 1.0 0.5] [--methods fem-q1 rpim]
[--grids default halved adaptive] [--json PATH]``

The scene's defaults (generalised-alpha rho_inf = 0.5, small strain, linear elastic: one
factorisation per step size and one solve per step, ``solver=auto``) on the grids

* ``default``: dt_first = 1e-3 s growing by 1.1 to dt = 0.1 s (198 steps);
* ``halved``: every step about halved -- dt_first = 5e-4 s growing by sqrt(1.1) to 0.05 s
  (the same construction, so a grid that a peer code can be given too);
* ``substeps``: every step of the default grid split in two (``substeps=2``);
* ``adaptive``: ``adaptive=on`` from dt_first (the local-error control, ``adapt_tol``).

CPU is ``time.process_time`` around the scene's ``solve`` (mesh, spaces, set-up and steps), after
one warm-up solve of a small column per method in the same process (imports, numba caches);
``terzaghi_error`` is the scene's metric. docs/performance.md has the table and the commands.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

GRIDS = {
    "default": {},
    "halved": {"dt_first": 5.0e-4, "dt_growth": 1.1**0.5, "dt": 0.05},
    "substeps": {"substeps": 2},
    "adaptive": {"adaptive": "on"},
}


def column_rows(mesh_sizes, methods, grids) -> list[dict]:
    """One row per method, mesh size and grid: terzaghi_error, steps, CPU [s]."""
    from dolfinx_meshfree.scenes import prepare_run

    rows = []
    for method in methods:
        pr = prepare_run("column-consolidation", method, {})
        settings = None if method.startswith("fem") else pr.settings
        pr.scene.solve(replace(pr.params, mesh_size=3.0, t_end=0.05), method, settings)  # warm
        for h in mesh_sizes:
            for grid in grids:
                sets = {"mesh_size": str(h), **{k: str(v) for k, v in GRIDS[grid].items()}}
                pr = prepare_run("column-consolidation", method, sets)
                cpu = time.process_time()
                result, _ = pr.scene.solve(pr.params, method, settings)
                cpu = time.process_time() - cpu
                m = result["metrics"]
                rows.append({"method": method, "mesh_size": h, "grid": grid,
                             "terzaghi_error": m["terzaghi_error"], "steps": m["steps"],
                             "oscillation": m["oscillation"], "cpu_s": cpu})
                print(json.dumps(rows[-1]), flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the rows and print a Markdown table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mesh-size", type=float, nargs="+", default=[1.0, 0.5])
    ap.add_argument("--methods", nargs="+", default=["fem-q1", "rpim"])
    ap.add_argument("--grids", nargs="+", default=["default", "halved"], choices=list(GRIDS))
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = column_rows(a.mesh_size, a.methods, a.grids)
    print("| method | h [m] | grid | steps | terzaghi_error | CPU [s] |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['method']} | {r['mesh_size']:g} | {r['grid']} | {r['steps']} | "
              f"{r['terzaghi_error']:.5f} | {r['cpu_s']:.2f} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0
