"""``dolfinx-meshfree study footing``: the thesis's weight-function sensitivity (Figs 4.22-4.25).

Runs the dynamic footing (small strain by default) with RPIM (Wendland C2, C4), EFGM (Spline2,
sinusoidal, quartic, Gauss2) and RKPM (Spline2, quartic, Gauss2) against fem-q1 and writes
``footing_sensitivity.png`` and ``footing_sensitivity.json`` (metrics per run) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dolfinx_meshfree.errors import InputError

__all__ = ["main"]


def main(argv: list[str]) -> int:
    """Run the sweep."""
    from dolfinx_meshfree.params import parse_set_items
    from dolfinx_meshfree.scenes import footing, load_scene, split_overrides

    ap = argparse.ArgumentParser(prog="dolfinx-meshfree study footing", description=__doc__)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="footing scene parameters (e.g. strain=finite, t_end=1)")
    ap.add_argument("--methods", default="rpim,efgm,rkpm")
    ap.add_argument("--support", type=float, default=2.0, help="radius factor (thesis: >= 2)")
    ap.add_argument("--out", type=Path, default=Path("results/footing"))
    a = ap.parse_args(argv)
    from dolfinx_meshfree.io.targets import check_study_folder, study_outputs

    check_study_folder(a.out)  # before any computation
    params, _ = split_overrides(load_scene("footing"), parse_set_items(a.set))
    methods = [m for m in a.methods.split(",") if m]
    unknown = [m for m in methods if m not in footing.SWEEP]
    if unknown:
        raise InputError(f"--methods {','.join(unknown)}: choose from {', '.join(footing.SWEEP)}")
    with study_outputs(a.out) as out:  # all-or-nothing (io/targets.py)
        rows = footing.sensitivity(a.out, params, {m: footing.SWEEP[m] for m in methods}, a.support)
        (out / "footing_sensitivity.json").write_text(json.dumps(rows, indent=2))
    for name, m in rows.items():
        print(f"{name:22s} uA_y_min = {m['uA_y_min'] * 1e3:8.2f} mm   uB_y_min = "
              f"{m['uB_y_min'] * 1e3:8.2f} mm")
    print(f"wrote {a.out}/footing_sensitivity.png and footing_sensitivity.json")
    return 0
