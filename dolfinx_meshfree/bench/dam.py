"""Benchmark: the El Infiernillo dam's seismic run per method and law, optionally two trees.

``python -m dolfinx_meshfree.bench dam [--methods fem-q1,rpim] [--laws elastic,hujeux]
[--duration 2] [--repeat 1] [--baseline DIR] [--set KEY=VALUE ...] [--json PATH]``

Each case is ``dolfinx-meshfree run infiernillo --method M --set law=L --set duration=D``
in a child process (the whole run: import, construction, shaking; numba's on-disk cache is
warmed by one untimed run of every case first). Reported per case: the child's CPU time
(user + system, from ``os.wait4``: robust to other jobs sharing the cores), its peak resident
memory, the run's own in-process ``cpu_time`` and Newton iterations.

``--baseline DIR``: every case also runs with ``PYTHONPATH=DIR`` (another source tree, e.g.
``git archive <commit> | tar -x -C DIR``), the two trees alternating case by case and repeat
by repeat, so the ratios new / baseline are measured back to back; the float metrics of the
two runs' JSON (crest settlement, PGA, ...) are compared and the largest relative difference
is reported (docs/performance.md, El Infiernillo).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

#: the run's JSON metrics that describe its result (compared between two trees)
RESULT_METRICS = (
    "crest_settlement", "dm_horizontal", "crest_horizontal", "crest_pga", "crest_amplification",
    "crest_psa_peak", "crest_peak_frequency", "newton_iterations", "halvings",
)


def run_case(tree: Path, method: str, law: str, duration: float, extra: list[str],
             out: Path) -> dict:
    """One ``run infiernillo`` in a child process: its CPU, peak memory and JSON metrics."""
    cmd = [sys.executable, "-m", "dolfinx_meshfree", "run", "infiernillo", "--method", method,
           "--set", f"law={law}", "--set", f"duration={duration:g}", "--json", str(out), "-q"]
    for kv in extra:
        cmd += ["--set", kv]
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    with tempfile.TemporaryFile() as err:  # a file, not a pipe: a full pipe would block
        proc = subprocess.Popen(cmd, env=env, cwd=str(tree), stdout=subprocess.DEVNULL,
                                stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)  # the rusage of this child alone
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            err.seek(0)
            tail = err.read().decode(errors="replace")[-2000:]
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{tail}")
    metrics = json.loads(out.read_text())["metrics"]
    return {
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "peak_mb": usage.ru_maxrss / 1024.0,  # kB on Linux
        "run_cpu_s": float(metrics["cpu_time"]),
        "newton_iterations": int(metrics["newton_iterations"]),
        "metrics": {k: metrics[k] for k in RESULT_METRICS if k in metrics},
    }


def max_relative_difference(a: dict, b: dict) -> float:
    """Largest |a - b| / max(|a|, |b|) over the metrics both have (0 when equal)."""
    out = 0.0
    for k in set(a) & set(b):
        x, y = float(a[k]), float(b[k])
        scale = max(abs(x), abs(y))
        if scale > 0:
            out = max(out, abs(x - y) / scale)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench dam")
    ap.add_argument("--methods", default="fem-q1,rpim")
    ap.add_argument("--laws", default="elastic,hujeux")
    ap.add_argument("--duration", type=float, default=2.0, help="seconds of record (scene: 20)")
    ap.add_argument("--repeat", type=int, default=1, help="timed runs per case (best kept)")
    ap.add_argument("--baseline", default=None, help="another source tree, run alternately")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="further scene keys of every run")
    ap.add_argument("--no-warm", action="store_true", help="skip the untimed warm-up runs")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    here = Path(__file__).resolve().parents[2]
    trees = {"new": here}
    if args.baseline:
        trees = {"baseline": Path(args.baseline).resolve(), "new": here}
    cases = [(m, law) for law in args.laws.split(",") for m in args.methods.split(",")]
    rows: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.json"
        if not args.no_warm:  # numba's on-disk cache of each tree: the first run compiles
            for tree in trees.values():
                for m, law in cases:
                    run_case(tree, m, law, min(args.duration, 0.1), args.set, out)
        for m, law in cases:
            key = f"{m}/{law}"
            rows[key] = {}
            for _ in range(args.repeat):
                for name, tree in trees.items():  # alternating: back to back
                    r = run_case(tree, m, law, args.duration, args.set, out)
                    best = rows[key].get(name)
                    if best is None or r["cpu_s"] < best["cpu_s"]:
                        rows[key][name] = r
            row = rows[key]
            if "baseline" in row:
                row["cpu_ratio"] = row["new"]["cpu_s"] / row["baseline"]["cpu_s"]
                row["run_cpu_ratio"] = row["new"]["run_cpu_s"] / row["baseline"]["run_cpu_s"]
                row["metrics_max_rel_diff"] = max_relative_difference(
                    row["new"]["metrics"], row["baseline"]["metrics"])
    print(f"El Infiernillo, level 0, {args.duration:g} s of record, best of {args.repeat}"
          + (f", baseline {trees['baseline']}" if args.baseline else ""))
    head = f"{'case':18s} {'CPU[s]':>8s} {'run[s]':>8s} {'peak[MB]':>9s} {'Newton':>7s}"
    if args.baseline:
        head += (f" {'base CPU':>9s} {'base run':>9s} {'ratio':>6s} {'run ratio':>9s}"
                 f" {'max rel diff':>12s}")
    print(head)
    for key, row in rows.items():
        n = row["new"]
        line = (f"{key:18s} {n['cpu_s']:8.2f} {n['run_cpu_s']:8.2f} {n['peak_mb']:9.0f} "
                f"{n['newton_iterations']:7d}")
        if "baseline" in row:
            b = row["baseline"]
            line += (f" {b['cpu_s']:9.2f} {b['run_cpu_s']:9.2f} {row['cpu_ratio']:6.3f}"
                     f" {row['run_cpu_ratio']:9.3f} {row['metrics_max_rel_diff']:12.2e}")
        print(line)
    if args.json:
        Path(args.json).write_text(json.dumps(
            {"duration": args.duration, "repeat": args.repeat, "trees": {
                k: str(v) for k, v in trees.items()}, "cases": rows}, indent=2))
    return 0 if all(np.isfinite(r["new"]["cpu_s"]) for r in rows.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
