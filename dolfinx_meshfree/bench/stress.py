"""Finite-strain stress update, numpy vs numba: ``python -m dolfinx_meshfree.bench stress``.

``python -m dolfinx_meshfree.bench stress [--points 1324 10000] [--repeat 5] [--json PATH]``

Times :func:`~dolfinx_meshfree.physics.stress_update.update_stress` with ``backend="numpy"``
(reference) and ``backend="numba"`` (:mod:`~dolfinx_meshfree.physics._stress_jit`) in the
same run, for the rates ``jaumann`` and ``hughes-winget`` and the laws Hooke and Hujeux
(HOSTUN set, continuum tangent), at ``--points`` quadrature points (1324: the El Infiernillo
dam FEM Q1 run). The law alone (``law.update`` on the same inputs) is timed too, so that the
kinematics + chain-rule cost (the part the kernels replace) is reported without it.

Best CPU time (``time.process_time``, robust to other jobs on shared cores) of ``--repeat``
calls, after a warm-up call (numba JIT or cache load). "w/o law": the same calls with a law
that returns the precomputed result at no cost. Inputs: a converged gradient
|Grad u_n| ~ 1e-2, a Newton-iterate increment ~ 1e-4 and a compressive start stress
(-100 kPa mean), as in a dynamic step.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dolfinx_meshfree.bench._timing import best_cpu_time as _time
from dolfinx_meshfree.io.output import write_json_atomic
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, load_hujeux_params
from dolfinx_meshfree.physics import _stress_jit
from dolfinx_meshfree.physics.kinematics import deformation_gradient
from dolfinx_meshfree.physics.stress_update import update_stress

RATES = ("jaumann", "hughes-winget")

#: Stage 1 of each compiled rate: the law inputs (to time the law alone on the same inputs).
_INPUTS = {"jaumann": _stress_jit.jaumann_inputs, "hughes-winget": _stress_jit.hughes_winget_inputs}


class _Frozen:
    """A law that returns a precomputed ``update`` result at no cost (same ``C`` as the law).

    Timing ``update_stress`` with it gives the cost without the law directly, instead of as a
    difference of two noisy timings.
    """

    def __init__(self, law, result) -> None:  # noqa: ANN001
        self.result = result
        if getattr(law, "C", None) is not None:
            self.C = law.C

    def update(self, sigma_n, state_n, d_eps):  # noqa: ANN001, ANN201
        return self.result


def _inputs(nq: int, seed: int = 0):
    """(grad_u_n, grad_u, sigma_n), plane strain (nq, 2, 2) gradients like the dam."""
    rng = np.random.default_rng(seed)
    grad_u_n = 1e-2 * rng.standard_normal((nq, 2, 2))
    grad_u = grad_u_n + 1e-4 * rng.standard_normal((nq, 2, 2))
    s = 1e4 * rng.standard_normal((nq, 3, 3))
    s = 0.5 * (s + s.transpose(0, 2, 1)) - 1e5 * np.eye(3)
    s[:, 2, :2] = s[:, :2, 2] = 0.0
    return grad_u_n, grad_u, s


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a table and optionally write JSON."""
    ap = argparse.ArgumentParser(prog="python -m dolfinx_meshfree.bench stress")
    ap.add_argument("--points", type=int, nargs="+", default=[1324, 10000], help="points per call")
    ap.add_argument("--repeat", type=int, default=7, help="timed calls (best kept)")
    ap.add_argument("--json", type=Path, default=None, help="write the numbers to PATH")
    args = ap.parse_args(argv)
    hujeux = load_hujeux_params(hujeux_data_path("hostun"))
    runs = []
    header = (
        f"{'points':>6s} {'law':6s} {'rate':13s} {'numpy':>8s} {'numba':>8s} {'ratio':>6s} "
        f"{'law':>8s} {'np-law':>8s} {'nb-law':>8s} {'ratio w/o law':>13s}"
    )
    print(header + "   (best CPU ms)\n" + "-" * len(header))
    for nq in args.points:
        grad_u_n, grad_u, s = _inputs(nq)
        F_n, F = deformation_gradient(grad_u_n), deformation_gradient(grad_u)
        for law_name, law, state in (
            ("hooke", Hooke(250e6, 0.3), {}),
            ("hujeux", hujeux, hujeux.initial_state(s)),
        ):
            for rate in RATES:
                sig_rot, d_eps, _ = _INPUTS[rate](F_n, F, s)
                frozen = _Frozen(law, law.update(sig_rot, state, d_eps))
                times = {}
                for key, lw in (("", law), ("_without_law", frozen)):
                    for backend in ("numpy", "numba"):

                        def call(a=(grad_u_n, grad_u, s, state, lw, rate), b=backend):
                            return update_stress(*a, backend=b)

                        call()  # warm-up: JIT / cache load, first-touch allocations
                        times[f"{backend}{key}_s"] = _time(call, args.repeat)
                times["law_s"] = _time(
                    lambda law=law, state=state, a=sig_rot, b=d_eps: law.update(a, state, b),
                    args.repeat,
                )
                run = {"points": nq, "law": law_name, "rate": rate, **times}
                run["ratio"] = run["numpy_s"] / run["numba_s"]
                run["ratio_without_law"] = run["numpy_without_law_s"] / run["numba_without_law_s"]
                runs.append(run)
                print(
                    f"{nq:6d} {law_name:6s} {rate:13s} {1e3 * run['numpy_s']:8.2f} "
                    f"{1e3 * run['numba_s']:8.2f} {run['ratio']:6.1f} {1e3 * run['law_s']:8.2f} "
                    f"{1e3 * run['numpy_without_law_s']:8.2f} "
                    f"{1e3 * run['numba_without_law_s']:8.2f} {run['ratio_without_law']:13.1f}"
                )
    if args.json is not None:
        write_json_atomic(args.json, {"repeat": args.repeat, "runs": runs})
    return 0
