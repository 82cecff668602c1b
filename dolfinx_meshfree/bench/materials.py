"""Constitutive-law throughput: ``python -m dolfinx_meshfree.bench materials [--json PATH]``.

Measures point-updates per CPU-second on one core (best of ``--repeat`` calls, process CPU
time, so other jobs on shared cores distort it less), after a JIT warm-up call:

* Hujeux (HOSTUN set, numba kernel, explicit sub-stepping; continuum tangent, and again with
  the elastic tangent) on points
  pre-loaded into a plastic anisotropic state, with random strain increments of size
  ``--increment`` (the mean number of sub-steps per update is reported);
* Drucker-Prager (vectorised numpy closed-form return) on the same number of points.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from dolfinx_meshfree.materials.drucker_prager import DruckerPrager
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, hujeux_radii, load_hujeux_params


def _random_increments(rng: np.random.Generator, nq: int, size: float) -> np.ndarray:
    B = rng.normal(size=(nq, 3, 3))
    B = 0.5 * (B + np.swapaxes(B, 1, 2))
    B[:, 2, 2] -= 1.0  # a compressive trend keeps most points loading plastically
    return size * B


def _time(fn, repeat: int) -> float:
    """Best CPU time (process_time: robust to other jobs sharing the cores) of ``repeat`` calls."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main(argv: list[str]) -> int:
    """Run the benchmark; print a summary and optionally write JSON."""
    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench materials")
    ap.add_argument("--points", type=int, default=20000, help="points per call")
    ap.add_argument("--increment", type=float, default=1e-4, help="strain increment size")
    ap.add_argument("--repeat", type=int, default=3, help="timed calls (best kept)")
    ap.add_argument("--json", type=Path, default=None, help="write the numbers to PATH")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    nq = args.points

    law = load_hujeux_params(hujeux_data_path("hostun"))
    sig = np.tile(np.diag([-60e3, -60e3, -100e3]), (nq, 1, 1))
    state = law.initial_state(sig)
    for _ in range(5):  # pre-load: plastic, some mechanisms active
        sig, _, state = law.update(sig, state, _random_increments(rng, nq, args.increment))
    d_eps = _random_increments(rng, nq, args.increment)
    law.update(sig[:10], {"hujeux": state["hujeux"][:10]}, d_eps[:10])  # JIT warm-up
    out = {}

    def run_h():
        out["h"] = law.update(sig, state, d_eps)

    t_h = _time(run_h, args.repeat)
    law_el = replace(law, tangent="elastic")
    t_el = _time(lambda: law_el.update(sig, state, d_eps), args.repeat)
    st = hujeux_radii(out["h"][2])
    act = out["h"][2]["hujeux"][:, 27:31].sum(axis=1)

    dp = DruckerPrager(E=30e6, nu=0.3, phi=33.0, c=5e3)
    sig_dp = np.tile(-100e3 * np.eye(3), (nq, 1, 1))
    st_dp = dp.initial_state(sig_dp)
    d_dp = _random_increments(rng, nq, 1e-3)
    dp.update(sig_dp, st_dp, d_dp)
    t_dp = _time(lambda: dp.update(sig_dp, st_dp, d_dp), args.repeat)

    result = {
        "points": nq,
        "increment": args.increment,
        "hujeux_updates_per_s": nq / t_h,
        "hujeux_updates_per_s_elastic_tangent": nq / t_el,
        "hujeux_mean_substeps": float(st["nsub"].mean()),
        "hujeux_substep_updates_per_s": float(st["nsub"].sum()) / t_h,
        "hujeux_mean_active_mechanisms": float(act.mean()),
        "drucker_prager_updates_per_s": nq / t_dp,
        "drucker_prager_plastic_fraction": float(
            np.mean(dp.yield_function(dp.update(sig_dp, st_dp, d_dp)[0]) > -1e-6)
        ),
    }
    for key, value in result.items():
        print(f"{key:34s} {value:.4g}")
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2))
    return 0
