"""``study convergence <scene> --methods ...``: errors against h and DOFs, fitted rates.

Writes ``convergence.csv`` (method, mesh_size, dofs, the six error indicators, status),
``convergence-rates.csv`` (rates of e_u and e_energy against h; against DOFs the slope is
-rate/2 in 2D), ``convergence-timings.csv`` and the charts ``convergence-h.png`` and
``convergence-dofs.png``; prints the rates.
"""

from __future__ import annotations

from collections.abc import Sequence

from dolfinx_meshfree.io.targets import study_outputs
from dolfinx_meshfree.studies._common import (
    ERRORS,
    fit_rate,
    parse,
    plot_lines,
    run_case,
    write_csv,
)

__all__ = ["main", "sweep"]


def _extra(p) -> None:  # noqa: ANN001
    p.add_argument("--sizes", default="1.0,0.5,0.25,0.125", help="mesh_size sequence")
    p.add_argument("--error", default="e_energy", choices=ERRORS, help="error of the DOF chart")


def sweep(scene: str, methods: Sequence[str], sizes: Sequence[float], overrides: dict[str, str]):
    """Rows (deterministic), timing rows, and rates per method."""
    rows, times, rates = [], [], []
    for m in methods:
        hs, ns, eu, ee = [], [], [], []
        for h in sizes:
            r = run_case(scene, m, {**overrides, "mesh_size": h})
            e = r["errors"] or {}
            rows.append(
                {
                    "method": m,
                    "mesh_size": float(h),
                    "dofs": r["dofs"],
                    **{k: e.get(k) for k in ERRORS},
                    "status": r["status"],
                }
            )
            times.append(
                {
                    "method": m,
                    "mesh_size": float(h),
                    **{
                        f"t_{k}": r["timings"].get(k)
                        for k in ("shape_functions", "assembly", "solve", "total")
                    },
                }
            )
            if r["status"] == "ok":
                hs.append(h)
                ns.append(r["dofs"])
                eu.append(e["e_u"])
                ee.append(e["e_energy"])
        rates.append(
            {
                "method": m,
                "rate_e_u": fit_rate(hs, eu),
                "rate_e_energy": fit_rate(hs, ee),
                "dofs_slope_e_u": fit_rate(ns, eu),
                "dofs_slope_e_energy": fit_rate(ns, ee),
            }
        )
    return rows, times, rates


def main(argv: list[str]) -> int:
    """Run the study (see the module docstring)."""
    args = parse("convergence", argv, "fem-p1,efgm,rkpm,rpim", _extra)
    sizes = [float(s) for s in args.sizes.split(",")]
    rows, times, rates = sweep(args.scene, args.methods, sizes, args.overrides)
    with study_outputs(args.out) as out:  # all-or-nothing (io/targets.py)
        write_csv(out / "convergence.csv", rows)
        write_csv(out / "convergence-rates.csv", rates)
        write_csv(out / "convergence-timings.csv", times)
        for key, xlab, fname in (
            ("mesh_size", "h = mesh_size [m]", "convergence-h.png"),
            ("dofs", "DOFs", "convergence-dofs.png"),
        ):
            series = {}
            for m in args.methods:
                mr = [r for r in rows if r["method"] == m]
                x = [r[key] if r[key] is not None else r["mesh_size"] for r in mr]
                series[m] = (x, [r[args.error] for r in mr], [r["status"] != "ok" for r in mr])
            settings = ", ".join(f"{k}={v}" for k, v in args.overrides.items())
            plot_lines(
                out / fname,
                series,
                xlab,
                f"{args.error} [%]",
                f"{args.scene}: convergence ({settings})",
            )
    for r in rates:
        print(
            f"{r['method']:>8}: rate e_u = {r['rate_e_u']:.2f}, rate e_energy = "
            f"{r['rate_e_energy']:.2f} (against h); slopes against DOFs "
            f"{r['dofs_slope_e_u']:.2f}, {r['dofs_slope_e_energy']:.2f}"
        )
    return 0
