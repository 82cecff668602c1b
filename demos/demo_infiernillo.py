# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

# # Main demo: the El Infiernillo dam under the 14 March 1979 earthquake
#
# This demo illustrates how to:
# - run the flagship scene (thesis §4.4) through the Python API, the same call as
#   `dolfinx-meshfree run infiernillo --set ...`,
# - build the initial state by a staged drained gravity construction (10 lifts) and start the
#   Hujeux internal variables from it,
# - shake the dam at its rigid base with the (synthetic stand-in of the) INCM record, finite
#   strain, hypoelastic Jaumann, drained, Newmark average acceleration,
# - read the outputs: crest settlement and DM horizontal displacement histories, crest and base
#   accelerations, 5 %-damped response spectra with the crest peak frequency (Table 4.3 form),
#   the final displacement field with arrows (the failure mechanism), XDMF for ParaView and
#   the CPU-time table (Table 4.2 form).
#
# The section is the 145 m maximum section with four zones (core, filter, transition,
# rockfill), 379 nodes / 331 quadrilaterals by default; Table 4.1's moduli are read in units
# of 100 MPa, the reading chosen by the modal study (`dolfinx-meshfree study dam-modes`: first
# frequency 2.09 Hz, against 2.1-3.5 Hz computed in the thesis and 1.3 Hz recorded).
#
# The default is the thesis's run with FEM Q1: the full 20 s record, 1000 steps, Hujeux,
# drained, finite strain, Jaumann (about two to three minutes on two cores, the first run also
# compiles the numba kernels); the four methods side by side are
#
#     python demos/demo_infiernillo.py results --methods fem-q1,rkpm,efgm,rpim
#
# (see docs/infiernillo.md for the measured times; `--duration 3` for a quick look).

# +
import argparse
import json
from pathlib import Path

from dolfinx_meshfree.scenes import run_scene

ap = argparse.ArgumentParser(description="El Infiernillo dam demo")
ap.add_argument("out", nargs="?", default="results", type=Path)
ap.add_argument("--duration", default="20", help="seconds of shaking (thesis: 20)")
ap.add_argument("--methods", default="fem-q1", help="comma list: fem-q1,rkpm,efgm,rpim")
ap.add_argument("--law", default="hujeux", choices=["hujeux", "elastic"])
args = ap.parse_args()
out = args.out / "infiernillo"
out.mkdir(parents=True, exist_ok=True)
# said first and flushed: a log file or pipe (not a terminal) shows it before the long run
print(f"El Infiernillo demo: results and charts go to {out.resolve()}", flush=True)
# -

# ## Run: construction, then the seismic response
#
# `methods` runs each method on the same mesh and writes the comparison tables; the JSON
# object is the one `--json` writes.

# +
overrides = {"duration": args.duration, "methods": args.methods, "law": args.law}
result = run_scene("infiernillo", args.methods.split(",")[0], overrides, out)
(out / "infiernillo.json").write_text(json.dumps(result, indent=2))
m = result["metrics"]
print(f"crest settlement {100 * m['crest_settlement']:.2f} cm (positive down), "
      f"DM horizontal {100 * m['dm_horizontal']:.2f} cm (positive downstream)")
print(f"crest peak frequency {m['crest_peak_frequency']:.2f} Hz (thesis FEM 3.5, recorded 1.3), "
      f"crest PGA {m['crest_pga']:.3f} g (base {m['base_pga']:.3f} g)")
print(f"CPU time {m['cpu_time']:.1f} s, {m['steps']} steps (thesis Table 4.2: 25,670-32,718 s "
      "for 1000 steps)")
# -

# ## Where the charts are

print((out / "cpu_times.md").read_text())
print((out / "table43.md").read_text())
print(f"charts in {out}: spectra.png, histories_<method>.png, displacement_<method>.png "
      "(arrows: the failure mechanism), displacement_<method>.xdmf (ParaView), "
      "histories_<method>.csv, spectra_<method>.csv, cpu_times.md, table43.md, infiernillo.json")
