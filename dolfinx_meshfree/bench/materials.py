"""Constitutive-law throughput: ``python -m dolfinx_meshfree.bench materials [--json PATH]``.

Measures point-updates per CPU-second on one core (best of ``--repeat`` calls, process CPU
time, so other jobs on shared cores distort it less), after a JIT warm-up call:

* Hujeux (HOSTUN set, numba kernel, explicit sub-stepping), continuum and elastic tangent,
  on points pre-loaded (5 increments) into a plastic anisotropic state, then random strain
  increments ``size * B`` (B symmetric normal with a compressive zz trend, ``|B|`` ~ 2.6):
  ``--increment`` (default 1e-5) and ``--large-increment`` (default 1e-4, 0: skip). Printed:
  updates/s, the ratio to the 2e5 target, sub-steps per update (mean, max, share of points
  with more than one), share of points plastic after the update;
* the implicit integration (``integration="implicit"``: backward Euler, algorithmic
  tangent) on the same pre-loaded batch at ``--increment``: updates/s, its ratio to the
  explicit kernel's in the same run, local Newton iterations per update (mean, max,
  histogram), share of points that needed the fallback (sub-steps or the explicit kernel);
  the same on a partly elastic batch (half the points unloaded, 1/10 of the increment);
* the cost of one ``Hujeux.update`` call on a 330-point batch (a dam zone) and on an empty
  batch (the fixed per-call cost: wrapper + numba dispatch);
* Drucker-Prager (vectorised numpy closed-form return) on the same number of points.

Representative increment (measured on the El Infiernillo FEM Q1 Hujeux run, first 4 s,
4.5e6 point-updates): ``|d_eps|`` median 1.3e-5, 90 % 2.6e-5, so ``--increment 1e-5``
(``|d_eps|`` ~ 2.6e-5) is the dam's 90th percentile; 1e-4 is beyond its 99th (3.8e-5, largest
9e-4). The dam's sub-steps per update: median 2, mean 6-7, because 1.5 % of its points, near
p' = 0 (crest, tension cut-off), take 200-4000 sub-steps each and 60 % of the time.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from dolfinx_meshfree.bench._timing import best_cpu_time as _time
from dolfinx_meshfree.materials.drucker_prager import DruckerPrager
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, hujeux_radii, load_hujeux_params

TARGET = 2.0e5  # Hujeux point-updates per second on one core
DAM_BATCH = 330  # points per zone and call in the dam


def _random_increments(rng: np.random.Generator, nq: int, size: float) -> np.ndarray:
    B = rng.normal(size=(nq, 3, 3))
    B = 0.5 * (B + np.swapaxes(B, 1, 2))
    B[:, 2, 2] -= 1.0  # a compressive trend keeps most points loading plastically
    return size * B


def _hujeux_case(law, nq: int, size: float, repeat: int, seed: int = 0) -> dict:
    """Pre-load nq points with 5 increments of ``size``, then time one more, both tangents."""
    rng = np.random.default_rng(seed)
    sig = np.tile(np.diag([-60e3, -60e3, -100e3]), (nq, 1, 1))
    state = law.initial_state(sig)
    for _ in range(5):  # pre-load: plastic, some mechanisms active
        sig, _, state = law.update(sig, state, _random_increments(rng, nq, size))
    d_eps = _random_increments(rng, nq, size)
    law.update(sig[:10], {"hujeux": state["hujeux"][:10]}, d_eps[:10])  # JIT warm-up
    out = {}

    def run_h():
        out["h"] = law.update(sig, state, d_eps)

    t_h = _time(run_h, repeat)
    law_el = replace(law, tangent="elastic")
    law_el.update(sig[:10], {"hujeux": state["hujeux"][:10]}, d_eps[:10])
    t_el = _time(lambda: law_el.update(sig, state, d_eps), repeat)
    st = hujeux_radii(out["h"][2])
    act = (out["h"][2]["hujeux"][:, 27:31] == 1.0).sum(axis=1)  # plastic (not neutral, 0.5)
    nsub = st["nsub"]
    return {
        "increment": size,
        "updates_per_s": nq / t_h,
        "updates_per_s_elastic_tangent": nq / t_el,
        "ratio_to_target": nq / t_h / TARGET,
        "ratio_to_target_elastic_tangent": nq / t_el / TARGET,
        "mean_substeps": float(nsub.mean()),
        "max_substeps": float(nsub.max()),
        "substepped_fraction": float(np.mean(nsub > 1)),
        "substep_updates_per_s": float(nsub.sum()) / t_h,
        "plastic_fraction": float(np.mean(act > 0)),
        "mean_active_mechanisms": float(act.mean()),
        "_batch": (sig, state, d_eps),
    }


ITERATION_BINS = (1, 3, 5, 9, 17, 33)  # histogram of local Newton iterations per update


def _implicit_stats(law_i, sig, st_n, d_eps, repeat: int) -> dict:
    """Rate, local Newton iterations (mean, max, histogram), fallbacks of one batch."""
    from dolfinx_meshfree.materials import _hujeux_implicit as KI

    nq = len(sig)
    t = _time(lambda: law_i.update(sig, {"hujeux": st_n}, d_eps), repeat)
    dec = np.zeros((nq, KI.ND), dtype=np.int64)
    mem = np.zeros((nq, KI.NMEM))
    _, st, _, _, its = KI.update_points_dec(law_i.packed, sig, st_n, d_eps, 1, dec, 0, mem)
    its = np.abs(its)
    nsub = st[:, KI.NSUB]
    edges = [*ITERATION_BINS, max(int(its.max()) + 1, ITERATION_BINS[-1] + 1)]
    hist = np.histogram(its, bins=edges)[0]
    bins = zip(edges[:-1], edges[1:], strict=True)
    labels = [f"{a}-{b - 1}" if b - 1 > a else f"{a}" for a, b in bins]
    labels[-1] = f">={ITERATION_BINS[-1]}"
    return {
        "updates_per_s": nq / t,
        "mean_newton_iterations": float(its.mean()),
        "max_newton_iterations": int(its.max()),
        "newton_iteration_histogram": dict(zip(labels, (hist / nq).tolist(), strict=True)),
        "substepped_fraction": float(np.mean((nsub > 1) & (nsub < 1000))),
        "explicit_fallback_fraction": float(np.mean(nsub >= 1000)),
        "plastic_fraction": float(np.mean((st[:, KI.ACT : KI.ACT + 4] > 0.75).any(axis=1))),
        # one backward-Euler step whose active set is empty: no plastic solve in the update
        "elastic_step_fraction": float(np.mean((nsub == 1) & (dec[:, KI.D_ACT] == 0))),
    }


def _implicit_case(law, sig, state, d_eps, repeat: int, explicit_rate: float) -> dict:
    """The implicit kernel on the explicit case's batch, and on a partly elastic batch.

    Partly elastic (as the dam, where many points unload or stay inside their surfaces in a
    step): every other point is unloaded (the initial state of the pre-load's start stress,
    then an isotropic -60 kPa, activity flags cleared) with 1/10 of its increment (~93 % of
    those stay elastic), the others are the plastic batch. The
    ``plastic_fraction`` counts activity flags (a mechanism plastic before that ends the step
    elastic keeps its flag), ``elastic_step_fraction`` the updates with no plastic solve.
    """
    law_i = replace(law, integration="implicit")
    law_i.update(sig[:10], {"hujeux": state["hujeux"][:10]}, d_eps[:10])  # JIT warm-up
    main = _implicit_stats(law_i, sig, state["hujeux"], d_eps, repeat)
    sig_m, st_m, de_m = sig.copy(), state["hujeux"].copy(), d_eps.copy()
    start = np.tile(np.diag([-60e3, -60e3, -100e3]), (len(sig[::2]), 1, 1))
    inside = law_i.initial_state(start)["hujeux"]
    inside[:, 27:31] = 0.0  # activity flags: elastic since
    sig_m[::2] = -60e3 * np.eye(3)  # unloaded to isotropic: inside every surface
    st_m[::2] = inside
    de_m[::2] *= 0.1
    mixed = _implicit_stats(law_i, sig_m, st_m, de_m, repeat)
    rate = main.pop("updates_per_s")
    return {
        "increment_updates_per_s": rate,
        "ratio_to_explicit": rate / explicit_rate,
        "ratio_to_target": rate / TARGET,
        **main,
        "partly_elastic": mixed,
    }


def _call_cost(law, sig, state, d_eps, nq: int) -> tuple[float, float]:
    """CPU seconds of one ``update`` call on nq points and on an empty batch (best of many)."""
    s, st, d = sig[:nq].copy(), {"hujeux": state["hujeux"][:nq].copy()}, d_eps[:nq].copy()
    e, ste, de = sig[:0].copy(), {"hujeux": state["hujeux"][:0].copy()}, d_eps[:0].copy()
    law.update(e, ste, de)

    def calls(args, n):
        def fn():
            for _ in range(n):
                law.update(*args)

        return fn

    n_full = 20
    n_empty = 2000
    t_full = _time(calls((s, st, d), n_full), 5) / n_full
    t_empty = _time(calls((e, ste, de), n_empty), 5) / n_empty
    return t_full, t_empty


def main(argv: list[str]) -> int:
    """Run the benchmark; print a summary and optionally write JSON."""
    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench materials")
    ap.add_argument("--points", type=int, default=20000, help="points per call")
    ap.add_argument("--increment", type=float, default=1e-5, help="strain increment size")
    ap.add_argument(
        "--large-increment", type=float, default=1e-4, help="second, larger size (0: skip)"
    )
    ap.add_argument("--repeat", type=int, default=3, help="timed calls (best kept)")
    ap.add_argument("--json", type=Path, default=None, help="write the numbers to PATH")
    args = ap.parse_args(argv)
    nq = args.points

    law = load_hujeux_params(hujeux_data_path("hostun"))
    sizes = [args.increment] + ([args.large_increment] if args.large_increment > 0 else [])
    cases = [_hujeux_case(law, nq, size, args.repeat) for size in sizes]
    sig, state, d_eps = cases[0].pop("_batch")
    for c in cases[1:]:
        c.pop("_batch")
    implicit = _implicit_case(law, sig, state, d_eps, args.repeat, cases[0]["updates_per_s"])
    n_call = min(DAM_BATCH, nq)
    t_call, t_empty = _call_cost(law, sig, state, d_eps, n_call)

    rng = np.random.default_rng(1)
    dp = DruckerPrager(E=30e6, nu=0.3, phi=33.0, c=5e3)
    sig_dp = np.tile(-100e3 * np.eye(3), (nq, 1, 1))
    st_dp = dp.initial_state(sig_dp)
    d_dp = _random_increments(rng, nq, 1e-3)
    dp.update(sig_dp, st_dp, d_dp)
    t_dp = _time(lambda: dp.update(sig_dp, st_dp, d_dp), args.repeat)

    main_case = cases[0]
    result = {
        "points": nq,
        "increment": args.increment,
        "target_updates_per_s": TARGET,
        "hujeux_updates_per_s": main_case["updates_per_s"],
        "hujeux_updates_per_s_elastic_tangent": main_case["updates_per_s_elastic_tangent"],
        "hujeux_ratio_to_target": main_case["ratio_to_target"],
        "hujeux_ratio_to_target_elastic_tangent": main_case["ratio_to_target_elastic_tangent"],
        "hujeux_mean_substeps": main_case["mean_substeps"],
        "hujeux_substep_updates_per_s": main_case["substep_updates_per_s"],
        "hujeux_mean_active_mechanisms": main_case["mean_active_mechanisms"],
        "hujeux_cases": cases,
        "hujeux_implicit": implicit,
        "hujeux_call_points": n_call,
        "hujeux_call_us": t_call * 1e6,
        "hujeux_call_fixed_us": t_empty * 1e6,
        "drucker_prager_updates_per_s": nq / t_dp,
        "drucker_prager_plastic_fraction": float(
            np.mean(dp.yield_function(dp.update(sig_dp, st_dp, d_dp)[0]) > -1e-6)
        ),
    }
    print(f"Hujeux (hostun), {nq} points, one core (process CPU time, best of {args.repeat})")
    print(
        f"{'increment':>9s} {'tangent':>9s} {'updates/s':>10s} {'/ 2e5':>6s} "
        f"{'sub-steps/update':>18s} {'>1 sub-step':>11s} {'plastic':>8s} {'active':>7s}"
    )
    for c in cases:
        for tangent, key in (("continuum", ""), ("elastic", "_elastic_tangent")):
            rate, ratio = c["updates_per_s" + key], c["ratio_to_target" + key]
            subs = f"{c['mean_substeps']:.2f} (max {c['max_substeps']:.0f})"
            print(
                f"{c['increment']:9.0e} {tangent:>9s} {rate:10.3g} {ratio:6.2f} {subs:>18s} "
                f"{c['substepped_fraction']:11.0%} {c['plastic_fraction']:8.0%} "
                f"{c['mean_active_mechanisms']:7.2f}"
            )
    print(
        f"implicit {args.increment:.0e}: {implicit['increment_updates_per_s']:.3g} updates/s "
        f"(/ 2e5 {implicit['ratio_to_target']:.2f}, / explicit "
        f"{implicit['ratio_to_explicit']:.2f}), Newton iterations/update "
        f"{implicit['mean_newton_iterations']:.1f} (max {implicit['max_newton_iterations']}), "
        f"sub-stepped {implicit['substepped_fraction']:.1%}, explicit fallback "
        f"{implicit['explicit_fallback_fraction']:.1%}, plastic {implicit['plastic_fraction']:.0%}"
    )
    mixed = implicit["partly_elastic"]
    print(
        f"implicit, partly elastic batch: {mixed['updates_per_s']:.3g} updates/s "
        f"(/ 2e5 {mixed['updates_per_s'] / TARGET:.2f}), Newton iterations/update "
        f"{mixed['mean_newton_iterations']:.1f} (max {mixed['max_newton_iterations']}), "
        f"elastic steps {mixed['elastic_step_fraction']:.0%} (plain batch "
        f"{implicit['elastic_step_fraction']:.0%})"
    )
    for label, batch in (("plastic", implicit), ("partly elastic", mixed)):
        hist = "  ".join(f"{k}: {v:.1%}" for k, v in batch["newton_iteration_histogram"].items())
        print(f"  local Newton iterations per update ({label}): {hist}")
    print(
        f"one Hujeux.update call: {n_call} points {t_call * 1e6:.0f} us "
        f"({t_call / n_call * 1e6:.2f} us/point), empty batch (fixed cost) {t_empty * 1e6:.1f} us"
    )
    print(
        f"Drucker-Prager: {nq / t_dp:.3g} updates/s "
        f"(plastic fraction {result['drucker_prager_plastic_fraction']:.2f})"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2))
    return 0
