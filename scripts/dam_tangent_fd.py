"""At the first failed Newton attempts of a run: the global tangent against central differences.

Usage: python scripts/dam_tangent_fd.py NFAIL run infiernillo --method fem-q1 --set ...

Wraps ``newton.line_search`` (records the iterate x and Newton direction dx of each
iteration) and the dynamic driver's ``newton_step`` (no change to the computation). At each
of the first NFAIL attempts that end at the iteration limit it prints, at the last iterate:
|K dx + R| / |R| (dx solves the restricted system), for h = 1e-1 ... 1e-6 the relative gap
between K dx and the central difference (R(x + h dx) - R(x - h dx)) / 2h, and whether the
residual at x is the same before and after one evaluation at x + 0.1 dx (a law whose
per-step records a trial overwrites changes its residual map; docs/hujeux.md §7.1 (f)).
"""

import sys

import numpy as np

from dolfinx_meshfree import cli
from dolfinx_meshfree.solvers import dynamic, newton
from dolfinx_meshfree.solvers.residual import evaluate

LAST: dict = {}
NFAIL = int(sys.argv[1])
SEEN = [0]
_line_search = newton.line_search
_newton_step = newton.newton_step


def recording_line_search(s, state, x, dx, free, is_u, r, ref, dt, t, predictor):
    """The driver's line search, recording its start."""
    LAST.update(s=s, state=state, x=x.copy(), dx=dx.copy(), free=free, dt=dt, t=t,
                predictor=predictor)
    return _line_search(s, state, x, dx, free, is_u, r, ref, dt, t, predictor)


def checking_newton_step(s, state, dt, scales):
    """The driver's Newton step; the check at its failures at the iteration limit."""
    try:
        return _newton_step(s, state, dt, scales)
    except newton.NoConvergence as err:
        if err.reason == "max_iterations":
            check()
            SEEN[0] += 1
            if SEEN[0] >= NFAIL:
                raise SystemExit(0) from None
        raise


def check() -> None:
    """Print the tangent's gaps to central differences at the last recorded iterate."""
    s, state, x, free = LAST["s"], LAST["state"], LAST["x"], LAST["free"]
    dt, t, pred = LAST["dt"], LAST["t"], LAST["predictor"]
    nu, d = s.nu_dofs, s.opu.gdim
    full = np.zeros_like(x)
    full[free] = LAST["dx"]

    def res(xx, tangent=False):
        return evaluate(s, state, xx[:nu].reshape(-1, d), xx[nu:], dt, t, pred, tangent=tangent)

    ev = res(x, True)
    r0 = ev.R[free].copy()
    kdx = (ev.K @ full)[free].copy()
    nr = np.linalg.norm(r0)
    print(f"t = {t:.5f} s, dt = {dt:.3g} s: |R| = {nr:.3e}, |K dx + R| / |R| = "
          f"{np.linalg.norm(kdx + r0) / nr:.1e}")
    before = res(x).R[free].copy()
    res(x + 0.1 * full)
    after = res(x).R[free].copy()
    print(f"  R(x) after one evaluation at x + 0.1 dx: |change| / |R| = "
          f"{np.linalg.norm(after - before) / nr:.3e}")
    for h in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
        rp = res(x + h * full).R[free].copy()
        rm = res(x - h * full).R[free].copy()
        gap = np.linalg.norm((rp - rm) / (2 * h) - kdx) / np.linalg.norm(kdx)
        print(f"  h = {h:.0e}: |central difference - K dx| / |K dx| = {gap:.3e}")
    sys.stdout.flush()


newton.line_search = recording_line_search
dynamic.newton_step = checking_newton_step
sys.exit(cli.main(sys.argv[2:]))
