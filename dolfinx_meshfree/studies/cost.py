"""``study cost <scene> --methods ...``: accuracy against wall time, one line per method.

Runs every method over a refinement sequence (``--sizes``) and writes ``cost.csv`` (method,
mesh_size, dofs, errors, status: reproducible bit for bit), ``cost-timings.csv`` (stage wall
times of the same runs: not reproducible) and ``cost.png`` (``--error`` against total wall
time; failed runs are crosses at the top of the chart). Each configuration is run
``--repeat`` times and the fastest total is kept (the first run also pays numba JIT).
"""

from __future__ import annotations

from dolfinx_meshfree.io.targets import study_outputs
from dolfinx_meshfree.studies._common import ERRORS, parse, plot_lines, run_case, write_csv

__all__ = ["main"]

DEFAULT_METHODS = "fem-p1,fem-p2,efgm,rkpm,rki,mlsrk,rpim,pim,mlsrbf"


def _extra(p) -> None:  # noqa: ANN001
    p.add_argument("--sizes", default="1.0,0.5,0.25,0.125", help="mesh_size sequence")
    p.add_argument("--error", default="e_energy", choices=ERRORS)
    p.add_argument("--repeat", type=int, default=2, help="runs per configuration (min time)")


def main(argv: list[str]) -> int:
    """Run the study (see the module docstring)."""
    args = parse("cost", argv, DEFAULT_METHODS, _extra)
    sizes = [float(s) for s in args.sizes.split(",")]
    rows, times = [], []
    for m in args.methods:
        for h in sizes:
            runs = [
                run_case(args.scene, m, {**args.overrides, "mesh_size": h})
                for _ in range(max(1, args.repeat))
            ]
            r = runs[0]
            e = r["errors"] or {}
            rows.append(
                {
                    "method": m,
                    "mesh_size": h,
                    "dofs": r["dofs"],
                    **{k: e.get(k) for k in ERRORS},
                    "status": r["status"],
                }
            )
            best = min(runs, key=lambda x: x["timings"].get("total") or float("inf"))
            times.append(
                {
                    "method": m,
                    "mesh_size": h,
                    **{
                        f"t_{k}": best["timings"].get(k)
                        for k in ("mesh", "shape_functions", "assembly", "solve", "total")
                    },
                }
            )
    with study_outputs(args.out) as out:  # all-or-nothing (io/targets.py)
        write_csv(out / "cost.csv", rows)
        write_csv(out / "cost-timings.csv", times)
        series = {}
        for m in args.methods:
            mr = [(r, t) for r, t in zip(rows, times, strict=True) if r["method"] == m]
            t = [tt["t_total"] if tt["t_total"] is not None else float("nan") for _, tt in mr]
            if any(x != x for x in t):  # failed runs have no time: place them at the median
                ok = [x for x in t if x == x] or [1.0]
                t = [x if x == x else sorted(ok)[len(ok) // 2] for x in t]
            series[m] = (t, [r[args.error] for r, _ in mr], [r["status"] != "ok" for r, _ in mr])
        plot_lines(
            out / "cost.png",
            series,
            "wall time per run [s]",
            f"{args.error} [%]",
            f"{args.scene}: accuracy against cost (sizes {args.sizes})",
        )
    for r in rows:
        print(
            f"{r['method']:>8} h={r['mesh_size']:<6} dofs={r['dofs']} {args.error}="
            f"{r[args.error]} {r['status']}"
        )
    return 0
