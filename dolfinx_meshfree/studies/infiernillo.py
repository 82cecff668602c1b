"""``dolfinx-meshfree study infiernillo``: the dam scene for several methods and mesh levels.

Runs :mod:`dolfinx_meshfree.scenes.infiernillo` for every (level, method) pair and writes
into ``--out``: ``infiernillo_study.csv`` / ``.json`` (crest settlement, DM horizontal
displacement, crest peak frequency, crest PGA, CPU and wall times, peak memory per run) and
``infiernillo_study.md`` (a two-level convergence table and the Table 4.3 comparison), plus
each run's own outputs in ``level<k>/``. Example (thesis setting, four methods)::

    dolfinx-meshfree study infiernillo --methods fem-q1,rkpm,efgm,rpim --levels 0 --duration 20
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.io.output import write_rows

__all__ = ["main"]

FIELDS = ("crest_settlement", "dm_horizontal", "crest_peak_frequency", "crest_pga",
          "crest_psa_peak", "cpu_time", "wall_time", "peak_memory_mb", "steps")


def main(argv: list[str]) -> int:
    """Run the study; print one line per run and the tables."""
    from dolfinx_meshfree.scenes import run_scene
    from dolfinx_meshfree.scenes.infiernillo import THESIS_T43

    ap = argparse.ArgumentParser(prog="dolfinx-meshfree study infiernillo", description=__doc__)
    ap.add_argument("--methods", default="fem-q1,rpim")
    ap.add_argument("--levels", default="0,1")
    ap.add_argument("--duration", default="20")
    ap.add_argument("--law", default="hujeux")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="extra scene parameters")
    ap.add_argument("--out", type=Path, default=Path("results/infiernillo-study"))
    a = ap.parse_args(argv)
    from dolfinx_meshfree.io.targets import check_study_folder, study_outputs

    check_study_folder(a.out)  # before any computation
    try:
        levels = [int(v) for v in a.levels.split(",")]
    except ValueError as exc:
        raise InputError(f"--levels {a.levels!r}: give integers, e.g. 0,1") from exc
    from dolfinx_meshfree.params import parse_set_items

    extra = parse_set_items(a.set)
    methods = [m for m in a.methods.split(",") if m]
    rows = []
    with study_outputs(a.out) as out:  # all-or-nothing (io/targets.py)
        for level in levels:
            for m in methods:
                res = run_scene("infiernillo", m, {"level": str(level), "duration": a.duration,
                                                   "law": a.law, **extra},
                                out / f"level{level}" / m)
                mt = res["metrics"]
                row = {"level": level, "method": m, "dofs": res["dofs"],
                       **{k: mt.get(k) for k in FIELDS}}
                rows.append(row)
                print(f"level {level} {m:7s} dofs {res['dofs']:5d}: settlement "
                      f"{100 * mt['crest_settlement']:.2f} cm, "
                      f"DM {100 * mt['dm_horizontal']:.2f} cm, "
                      f"f_peak {mt['crest_peak_frequency']:.2f} Hz, PGA {mt['crest_pga']:.3f} g, "
                      f"CPU {mt['cpu_time']:.1f} s, wall {mt['wall_time']:.1f} s")
        write_rows(out / "infiernillo_study", rows)
        lines = ["| level | method | dofs | crest settlement [cm] | DM horizontal [cm] | "
                 "crest peak f [Hz] | crest PGA [g] | CPU [s] | thesis peak f [Hz] |",
                 "|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            th = THESIS_T43.get("fem" if r["method"].startswith("fem") else r["method"], ("-",))[0]
            lines.append(f"| {r['level']} | {r['method']} | {r['dofs']} | "
                         f"{100 * r['crest_settlement']:.2f} | {100 * r['dm_horizontal']:.2f} | "
                         f"{r['crest_peak_frequency']:.2f} | {r['crest_pga']:.3f} | "
                         f"{r['cpu_time']:.1f} | {th} |")
        text = (f"El Infiernillo study: duration {a.duration} s, law {a.law}, extra {extra}\n\n"
                + "\n".join(lines) + "\n")
        (out / "infiernillo_study.md").write_text(text)
    print(text)
    print(f"wrote {a.out}/infiernillo_study.csv, .json, .md")
    return 0
