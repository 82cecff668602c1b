"""``dolfinx-meshfree study dam-convergence``: is the dam's nonlinear result converged?

A nonlinear dynamic result counts only when it does not move with the solver settings. This
study runs the El Infiernillo scene (:mod:`dolfinx_meshfree.scenes.infiernillo`) for one
method and mesh level at the given settings (``base``) and again with

* ``half-dt``: every time step halved (the time discretisation error);
* ``tight-tol``: the Newton tolerance divided by 100 (the algebraic error);
* ``repeat``: the same settings once more (identical metrics expected: no dependence on
  round-off or on state left over from a previous run);
* ``weak``: the record scaled to 1 % over at most 5 s (strains ~1e-6: the dam must stay
  elastic, so the crest must not settle; a start on the yield surfaces fails this);

and checks them against the acceptance of the converged-dynamics issue: settlement within
3 % and crest PGA within 10 % when dt halves, both within 0.5 % at tol/100, identical
repeats, a weak-record settlement below 1 mm, Newton at most 3 iterations per step on
average, and no numerical chatter. A variant whose Newton diverges is reported as a failed
check (the study goes on); a diverging base run ends the study. Chatter is measured as the
fraction of the power of the crest acceleration above 10 Hz over the last 6 s of shaking
(:func:`dolfinx_meshfree.seismic.high_frequency_fraction`), allowed up to 5 % or the record's
own fraction over the same window, whichever is larger (input above 10 Hz may pass
through). Writes ``dam_convergence.csv/.json`` (one row per run) and ``dam_convergence.md``
(the checks) into ``--out``; each run's outputs in ``<out>/<run>/``.
Example::

    dolfinx-meshfree study dam-convergence --method fem-q1 --duration 20
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dolfinx_meshfree.errors import InputError, NewtonDivergence
from dolfinx_meshfree.io.output import write_rows
from dolfinx_meshfree.io.targets import check_study_folder, study_outputs

__all__ = ["CHECKS", "chatter", "compare", "main"]

RUNS = ("base", "half-dt", "tight-tol", "repeat", "weak")
#: (check name, run, metric, limit): relative change to ``base`` unless stated
CHECKS = (
    ("settlement vs dt/2", "half-dt", "crest_settlement", 0.03),
    ("crest PGA vs dt/2", "half-dt", "crest_pga", 0.10),
    ("settlement vs tol/100", "tight-tol", "crest_settlement", 0.005),
    ("crest PGA vs tol/100", "tight-tol", "crest_pga", 0.005),
    ("repeat identical", "repeat", "*", 0.0),
)
WEAK_SETTLEMENT = 1e-3  # [m]
MAX_NEWTON_MEAN = 3.0
MAX_CHATTER = 0.05  # fraction of the crest-acceleration power above 10 Hz, last 6 s
METRICS = ("crest_settlement", "dm_horizontal", "crest_pga", "crest_peak_frequency")


def chatter(histories_csv: Path, window: float = 6.0, f_cut: float = 10.0) -> dict[str, float]:
    """High-frequency power fractions of the crest and base accelerations over the last window.

    Args:
        histories_csv: The scene's ``histories_<method>.csv`` (columns ``t, ab_x, ab_y, ...,
            cc_ax, cc_ay``).
        window: Length of the final window [s] (the whole run if shorter).
        f_cut: Cut-off frequency [Hz].
    """
    from dolfinx_meshfree.seismic import high_frequency_fraction

    with open(histories_csv) as f:
        header = [line for line in f if line.startswith("#")][-1]
    names = header.split("columns:")[-1].strip().split(",")
    data = np.loadtxt(histories_csv, delimiter=",", comments="#")
    col = {n: data[:, i] for i, n in enumerate(names)}
    t = col["t"]
    dt = float(np.median(np.diff(t)))
    sel = t >= t[-1] - window
    return {
        f"{w}_hf_{c}": high_frequency_fraction(col[f"{w}_a{c}" if w == "cc" else f"ab_{c}"][sel],
                                               dt, f_cut)
        for w in ("cc", "base") for c in ("x", "y")
    }


def compare(rows: dict[str, dict]) -> list[tuple[str, float, float, bool]]:
    """The acceptance checks: (name, measured, limit, passed) for the runs present."""
    out = []
    base = rows["base"]
    for name, run, metric, limit in CHECKS:
        if run not in rows:
            continue
        if metric == "*":
            same = all(rows[run][m] == base[m] for m in METRICS)
            out.append((name, 0.0 if same else 1.0, limit, same))
            continue
        change = abs(rows[run][metric] - base[metric]) / max(abs(base[metric]), 1e-300)
        out.append((name, change, limit, change <= limit))
    if "weak" in rows:
        s = abs(rows["weak"]["crest_settlement"])
        out.append(("weak record: |settlement| [m]", s, WEAK_SETTLEMENT, s < WEAK_SETTLEMENT))
    for run, r in rows.items():
        if run != "weak":
            out.append((f"Newton mean it/step ({run})", r["newton_mean"], MAX_NEWTON_MEAN,
                        r["newton_mean"] <= MAX_NEWTON_MEAN))
    for run in ("base", "half-dt"):
        if run in rows:  # the record's own share above 10 Hz may pass through: not chatter
            hf = max(rows[run]["cc_hf_x"], rows[run]["cc_hf_y"])
            limit = max(MAX_CHATTER, rows[run]["base_hf_x"], rows[run]["base_hf_y"])
            out.append((f"chatter: crest power > 10 Hz ({run})", hf, limit, hf <= limit))
    return out


def _overrides(run: str, base_params: dict, extra: dict[str, str]) -> dict[str, str]:
    o = dict(extra)
    if run == "half-dt":
        o["dt"] = repr(base_params["dt"] / 2)
    elif run == "tight-tol":
        o["tol"] = repr(base_params["tol"] / 100)
    elif run == "weak":
        o["record_scale"] = repr(base_params["record_scale"] * 0.01)
        o["duration"] = repr(min(5.0, base_params["duration"]))
    return o


def main(argv: list[str]) -> int:
    """Run the study; print one line per run and the checks."""
    from dolfinx_meshfree.params import parse_set_items
    from dolfinx_meshfree.scenes import run_scene

    ap = argparse.ArgumentParser(prog="dolfinx-meshfree study dam-convergence",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--method", default="fem-q1")
    ap.add_argument("--level", default="0")
    ap.add_argument("--duration", default="20", help="shaking simulated [s]")
    ap.add_argument("--runs", default=",".join(RUNS), help=f"subset of {','.join(RUNS)}")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene parameters of the base run (dolfinx-meshfree list)")
    ap.add_argument("--out", type=Path, default=Path("results/dam-convergence"))
    a = ap.parse_args(argv)
    check_study_folder(a.out)  # before any computation
    runs = [r for r in a.runs.split(",") if r]
    unknown = sorted(set(runs) - set(RUNS))
    if unknown or "base" not in runs:
        raise InputError(f"--runs {a.runs!r}: give 'base' and any of {', '.join(RUNS[1:])}")
    extra = {"level": a.level, "duration": a.duration, **parse_set_items(a.set)}
    rows: dict[str, dict] = {}
    base_params: dict = {}
    failed: dict[str, str] = {}
    with study_outputs(a.out) as out:  # all-or-nothing (io/targets.py)
        for run in runs:
            try:
                res = run_scene("infiernillo", a.method, _overrides(run, base_params, extra),
                                out / run)
            except NewtonDivergence as exc:
                if run == "base":
                    raise
                failed[run] = str(exc).split(" (")[0]  # "Newton did not converge at t = ... s"
                print(f"{run:9s} FAILED: {failed[run]}")
                continue
            if run == "base":
                base_params = res["parameters"]
            mt = res["metrics"]
            steps = max(int(mt.get("steps") or 0), 1)
            rows[run] = {
                "run": run, "dt": res["parameters"]["dt"], "tol": res["parameters"]["tol"],
                **{m: mt[m] for m in METRICS},
                "newton_mean": mt["newton_iterations"] / steps,
                "halvings": mt.get("halvings"), "worst_residual": mt.get("worst_residual"),
                **chatter(out / run / f"histories_{a.method}.csv"),
                "cpu_time": mt["cpu_time"],
            }
            r = rows[run]
            print(f"{run:9s} dt {r['dt']:.4g} tol {r['tol']:.3g}: settlement "
                  f"{100 * r['crest_settlement']:.3f} cm, PGA {r['crest_pga']:.4f} g, f_peak "
                  f"{r['crest_peak_frequency']:.2f} Hz, Newton {r['newton_mean']:.2f} it/step, "
                  f"crest power > 10 Hz {max(r['cc_hf_x'], r['cc_hf_y']):.3f} (record "
                  f"{max(r['base_hf_x'], r['base_hf_y']):.3f}), CPU {r['cpu_time']:.1f} s")
        write_rows(out / "dam_convergence", list(rows.values()))
        checks = compare(rows) + [(f"{run} run completes", 1.0, 0.0, False) for run in failed]
        lines = [f"Dam convergence: method {a.method}, level {a.level}, duration {a.duration} s, "
                 f"settings {extra}", "", "| check | measured | limit | |", "|---|---|---|---|"]
        lines += [f"| {n} | {v:.4g} | {lim:.4g} | {'PASS' if ok else 'FAIL'} |"
                  for n, v, lim, ok in checks]
        lines += ["", *(f"* {run}: {msg}" for run, msg in failed.items())]
        text = "\n".join(lines) + "\n"
        (out / "dam_convergence.md").write_text(text)
    print(text + f"wrote {a.out}/dam_convergence.csv, .json, .md")
    return 0
