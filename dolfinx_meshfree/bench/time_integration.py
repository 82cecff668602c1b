"""Time integrators: the SDOF table and the consolidation study of docs/time-integration.md.

``python -m dolfinx_meshfree.bench time_integration sdof``: spectral radius at infinite
frequency, period elongation and algorithmic damping ratio of Newmark (average acceleration),
generalised-alpha and HHT-alpha against rho_inf (:func:`~dolfinx_meshfree.solvers.newmark.
amplification_matrix`), at dt / T = 0.01, 0.05, 0.1.

``python -m dolfinx_meshfree.bench time_integration consolidation [--mesh-size 1.0 0.5]
[--json PATH]``: ``column-consolidation`` (fem-q1, small strain) with backward Euler, theta =
2/3, Crank-Nicolson, generalised-alpha (rho_inf = 0, 0.5, 0.8) and HHT (0.5), on three step
grids (:func:`consolidation_rows`): ``terzaghi_error``, the oscillation indicator after the
step load and the CPU time of each run.

``python -m dolfinx_meshfree.bench time_integration order --mesh-size 1.0``: the observed
time order of the same schemes (:func:`time_order_rows`).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

SDOF = [("newmark", 1.0)] + [("generalized-alpha", r) for r in (1.0, 0.9, 0.8, 0.6, 0.5, 0.0)] + [
    ("hht", r) for r in (0.9, 0.8, 0.5)
]
CONSOLIDATION = [
    ("newmark", {"theta": 1.0}),
    ("newmark", {"theta": 2.0 / 3.0}),
    ("newmark", {"theta": 0.5}),
    ("generalized-alpha", {"rho_inf": 0.0}),
    ("generalized-alpha", {"rho_inf": 0.5}),
    ("generalized-alpha", {"rho_inf": 0.8}),
    ("hht", {"rho_inf": 0.5}),
]
GRIDS = {"default": {}, "halved": {"substeps": 2}, "uniform": {"dt_first": 0.1}}


def sdof_rows() -> list[dict]:
    """One row per scheme: rho_inf measured, (period elongation, damping ratio) per dt / T."""
    from dolfinx_meshfree.solvers.newmark import amplification_matrix, make_scheme

    rows = []
    for name, rho in SDOF:
        s = make_scheme(name, rho)
        row = {"integrator": name, "rho_inf": rho,
               "rho_measured": float(np.abs(np.linalg.eigvals(amplification_matrix(1e9, s))).max())}
        for ratio in (0.01, 0.05, 0.1):
            lam = np.linalg.eigvals(amplification_matrix(2 * np.pi * ratio, s))
            lam = lam[np.argmax(np.abs(np.imag(lam)))]
            wh = abs(np.angle(lam))
            row[f"period_elongation@{ratio:g}"] = float(2 * np.pi * ratio / wh - 1)
            row[f"damping_ratio@{ratio:g}"] = float(-np.log(abs(lam)) / wh)
        rows.append(row)
    return rows


def consolidation_rows(mesh_sizes, grids=tuple(GRIDS)) -> list[dict]:
    """terzaghi_error, oscillation, steps and CPU per scheme, mesh size and step grid.

    Grids: ``default`` (dt_first = 1e-3 growing by 1.1 to dt = 0.1), ``halved`` (every step of
    it split in two), ``uniform`` (dt = 0.1 from the first step: the stiff modes of the step
    load see dt at once, where Crank-Nicolson rings).
    """
    from dolfinx_meshfree.scenes import run_scene

    rows = []
    for h in mesh_sizes:
        for grid in grids:
            if grid == "uniform" and h != mesh_sizes[0]:
                continue  # the ringing test: once, on the coarsest mesh
            for name, sets in CONSOLIDATION:
                cpu = time.process_time()
                args = {"mesh_size": str(h), "integrator": name,
                        **{key: str(v) for key, v in {**GRIDS[grid], **sets}.items()}}
                m = run_scene("column-consolidation", "fem-q1", args, None)["metrics"]
                rows.append({"mesh_size": h, "grid": grid, "integrator": name, **sets,
                             "terzaghi_error": m["terzaghi_error"],
                             "oscillation": m["oscillation"], "steps": m["steps"],
                             "newton_iterations": m["newton_iterations"],
                             "cpu_s": time.process_time() - cpu})
                print(json.dumps(rows[-1]), flush=True)
    return rows


def time_order_rows(mesh_size: float = 1.0, refinements=(1, 2, 4)) -> list[dict]:
    """Observed time order of each consolidation scheme on one mesh (the space error cancels).

    d_k = max over the coarse grid's times and the three probes of |p_k - p_2k| / p0, p_k the
    run with every step split in k (``substeps``), from t >= error_from t_50; the order is
    log2(d_k / d_2k).
    """
    from dataclasses import replace

    from dolfinx_meshfree.scenes import column_consolidation as cons

    rows = []
    for name, sets in CONSOLIDATION:
        hist = {}
        for k in refinements:
            p = replace(cons.Parameters(), mesh_size=mesh_size, integrator=name, substeps=k,
                        **sets)
            _, h = cons.solve(p, "fem-q1", None)
            keep = (h["t"] >= p.error_from * h["t50"]) & (h["t"] > 0)
            coarse = np.isin(np.round(h["t"], 12), np.round(hist.get("t", h["t"]), 12))
            hist.setdefault("t", h["t"])
            hist[k] = (h["t"][coarse & keep], h["p"][coarse & keep] / h["p0"])
        d = [float(np.abs(hist[a][1] - hist[b][1]).max())
             for a, b in zip(refinements[:-1], refinements[1:], strict=True)]
        row = {"integrator": name, **sets, "mesh_size": mesh_size,
               **{f"d_{a}": v for a, v in zip(refinements[:-1], d, strict=True)},
               "order": float(np.log2(d[-2] / d[-1])) if len(d) > 1 else None}
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the SDOF table or run the consolidation study."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=["sdof", "consolidation", "order"])
    ap.add_argument("--mesh-size", type=float, nargs="+", default=[1.0, 0.5])
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    if a.what == "sdof":
        rows = sdof_rows()
        print("| integrator | rho_inf | measured | PE, DR @ dt/T = 0.01 | 0.05 | 0.1 |")
        print("|---|---|---|---|---|---|")
        for r in rows:
            cells = [f"{100 * r[f'period_elongation@{x:g}']:.3f} %, "
                     f"{100 * r[f'damping_ratio@{x:g}']:.3f} %" for x in (0.01, 0.05, 0.1)]
            print(f"| {r['integrator']} | {r['rho_inf']:g} | {r['rho_measured']:.4f} | "
                  + " | ".join(cells) + " |")
    elif a.what == "order":
        rows = time_order_rows(a.mesh_size[0])
    else:
        rows = consolidation_rows(a.mesh_size)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0
