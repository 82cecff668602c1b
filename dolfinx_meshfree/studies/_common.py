"""Shared helpers of the elastostatic studies: argument parsing, runs, CSV, rates, charts.

Data files hold only deterministic quantities (errors, DOFs, counts, status) so that a rerun
with the same arguments reproduces them bit for bit; wall times go to separate ``*-timings``
files.
"""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dolfinx_meshfree.errors import InputError, MeshfreeError
from dolfinx_meshfree.io import output

__all__ = ["fit_rate", "parse", "plot_lines", "run_case", "write_csv"]

log = logging.getLogger(__name__)

ERRORS = ("e_u", "e_ux", "e_uy", "e_dux", "e_duy", "e_energy")


def parse(prog: str, argv: Sequence[str], methods: str, extra: Any = None) -> argparse.Namespace:
    """Common options: scene, --methods, --set, --out (+ ``extra(parser)``)."""
    from dolfinx_meshfree.params import parse_set_items

    p = argparse.ArgumentParser(prog=f"dolfinx-meshfree study {prog}")
    p.add_argument("scene")
    p.add_argument("--methods", default=methods, help="comma-separated method names")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", default=f"out_{prog}", help="output directory (CSV + PNG)")
    if extra is not None:
        extra(p)
    try:
        args = p.parse_args(list(argv))
    except SystemExit as exc:
        if exc.code == 0:
            raise
        raise InputError(f"study {prog}: bad arguments (see --help)") from None
    args.overrides = parse_set_items(args.set)
    args.methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    _validate(args)
    args.out = Path(args.out)
    from dolfinx_meshfree.io.targets import existing_ancestor

    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} is an existing file; give a folder path")
    existing_ancestor(args.out, "--out")
    # the folder is created by the first file written (write_csv, plot_lines): a study
    # rejected before that leaves nothing behind
    return args


def _validate(args: argparse.Namespace) -> None:
    """Scene, methods and --set keys checked before the study creates anything."""
    from dolfinx_meshfree.scenes import load_scene
    from dolfinx_meshfree.spaces import all_methods

    load_scene(args.scene)
    unknown = [m for m in args.methods if m not in all_methods()]
    if unknown:
        raise InputError(f"unknown method(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(all_methods())}")


def run_case(scene: str, method: str, overrides: dict[str, str]) -> dict[str, Any]:
    """One run; failures (singular moments, singular systems) become a row with ``status``."""
    from dolfinx_meshfree.scenes import run_scene

    try:
        r = run_scene(scene, method, {k: str(v) for k, v in overrides.items()}, None)
    except (MeshfreeError, RuntimeError) as exc:
        log.info("%s %s %s failed: %s", scene, method, overrides, exc)
        return {
            "status": f"failed: {type(exc).__name__}",
            "dofs": None,
            "errors": {},
            "timings": {},
            "metrics": {},
        }
    errs = r["errors"] or {}
    bad = [k for k, v in errs.items() if v is None or not math.isfinite(v) or v > 1e4]
    return {"status": "diverged" if bad else "ok", **r}


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """Rows as CSV (columns = keys of the first row, floats with repr precision, None empty)."""
    keys = list(rows[0]) if rows else []
    output.write_csv(path, ([row.get(k) for k in keys] for row in rows), header=keys)


def fit_rate(x: Sequence[float], e: Sequence[float]) -> float:
    """Least-squares slope of log e against log x (nan with fewer than 2 finite points)."""
    x, e = np.asarray(x, float), np.asarray(e, float)
    ok = np.isfinite(x) & np.isfinite(e) & (e > 0) & (x > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(x[ok]), np.log(e[ok]), 1)[0])


def plot_lines(
    path: Path,
    series: dict[str, tuple[list, list, list[bool]]],
    xlabel: str,
    ylabel: str,
    title: str,
    logx: bool = True,
    logy: bool = True,
) -> None:
    """One line per series (x, y, failed flags); failures drawn as red crosses at the top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ys = [
        v
        for _, y, f in series.values()
        for v, bad in zip(y, f, strict=True)
        if not bad and v is not None and v > 0
    ]
    top = max(ys) * 3 if ys else 1.0
    for name, (x, y, failed) in series.items():
        xo = [a for a, b, f in zip(x, y, failed, strict=True) if not f and b is not None and b > 0]
        yo = [b for a, b, f in zip(x, y, failed, strict=True) if not f and b is not None and b > 0]
        (line,) = ax.plot(xo, yo, "o-", label=name, ms=4)
        xf = [a for a, f in zip(x, failed, strict=True) if f]
        if xf:
            ax.plot(xf, [top] * len(xf), "x", color=line.get_color(), ms=9, mew=2)
    if any(f for _, _, fl in series.values() for f in fl):
        ax.plot([], [], "kx", label="failed (singular / diverged)")
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
