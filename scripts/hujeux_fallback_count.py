"""Count how many captured deciding fallback updates still fall back with the compiled kernel.

Usage: python scripts/hujeux_fallback_count.py CAPTURE.npz [OUT.npz [NFD]]

CAPTURE.npz from ``scripts/hujeux_fallback_capture.py``. Keeps the deciding updates (drops the
replays of a recorded fallback, D_NS = -1, which make no implicit attempt), replays each
through the compiled implicit kernel (``update_points_dec`` with its record, memory and
replay level as captured; algorithmic tangent) and prints how many still end in the explicit
fallback (NSUB >= 1000), their local Newton iterations and the sub-step counts of the others
(docs/hujeux.md §7.1; the robustness rules are measured by setting
``_hujeux_implicit.ROBUST`` to True, a compile-time constant). With OUT.npz, stores the
per-point stress, state and fallback flag. With NFD, NFD of the updates that converged
(seed 1) are differentiated by central differences in the 9 components of d_eps (h = 1e-6
|d_eps|, at least 1e-13), as captured and with the central update's decisions replayed: the
relative gap to the kernel's tangent D; a jump of the update between neighbouring increments
(two answers) shows as a large gap.
"""

import sys
import time

import numpy as np

from dolfinx_meshfree.materials import _hujeux_implicit as I
from dolfinx_meshfree.materials import _hujeux_kernel as K

d0 = np.load(sys.argv[1])
rep = (d0["level"] > 0) & (d0["dec"][:, I.D_OK] == 1) & (d0["dec"][:, I.D_NS] == -1)
d = {k: d0[k][~rep] for k in d0.files}
n = len(d["sig"])
sig = np.empty_like(d["sig"])
st = np.empty_like(d["st"])
its = np.zeros(n, np.int64)
t0 = time.perf_counter()
D = np.zeros((n, 3, 3, 3, 3))


def one(q, de, dec, mem, lev):
    """The compiled update of captured point q with the increment de (record copies)."""
    return I.update_points_dec(
        d["P"][q], d["sig"][q : q + 1], d["st"][q : q + 1], de[None], 1, dec.copy(), int(lev),
        mem.copy(),
    )  # fmt: skip


for lev in np.unique(d["level"]):
    sel = np.nonzero(d["level"] == lev)[0]
    dec = d["dec"][sel].copy()
    mem = d["mem"][sel].copy()
    for q in sel:  # one call per point: each has its own packed parameters (its zone)
        a = np.searchsorted(sel, q)
        s, x, Dq, _S, it = one(q, d["de"][q], dec[a : a + 1], mem[a : a + 1], lev)
        sig[q], st[q], its[q], D[q] = s[0], x[0], it[0], Dq[0]
fb = st[:, K.NSUB] >= 1000
print(f"deciding updates {n} (captured {len(rep)}, replays of a recorded fallback {rep.sum()})")
print(f"still in the explicit fallback: {fb.sum()} ({100 * fb.mean():.1f} %)")
ns = st[~fb, K.NSUB].astype(int)
print("sub-steps of the others:", dict(zip(*np.unique(ns, return_counts=True), strict=True)))
if (~fb).any():
    print(f"local iterations of the others: median {np.median(its[~fb]):.0f}, max {its[~fb].max()}")
print(f"tension reset (TENS > 0.75): {(st[:, K.TENS] > 0.75).sum()}")
print(f"time {time.perf_counter() - t0:.1f} s")
if len(sys.argv) > 3 and (~fb).any():
    ok = np.nonzero(~fb)[0]
    pick = np.random.default_rng(1).choice(ok, min(int(sys.argv[3]), len(ok)), replace=False)
    for frozen in (False, True):
        gaps = []
        for q in pick:
            de = d["de"][q]
            dec, mem, lev = d["dec"][q : q + 1], d["mem"][q : q + 1], d["level"][q]
            Dq = D[q]
            if frozen:  # the decisions of the central update replayed (level 2, the dam's)
                dec, mem = dec.copy(), mem.copy()
                Dq = I.update_points_dec(
                    d["P"][q], d["sig"][q : q + 1], d["st"][q : q + 1], de[None], 1, dec, int(lev),
                    mem,
                )[2][0]  # fmt: skip
                lev = 2
            h = max(1e-6 * np.abs(de).max(), 1e-13)
            Dfd = np.zeros((3, 3, 3, 3))
            for k in range(3):
                for m in range(3):
                    dp, dm = de.copy(), de.copy()
                    dp[k, m] += h
                    dm[k, m] -= h
                    Dfd[..., k, m] = (
                        one(q, dp, dec, mem, lev)[0][0] - one(q, dm, dec, mem, lev)[0][0]
                    ) / (2 * h)
            gaps.append(np.abs(Dq - Dfd).max() / max(np.abs(Dfd).max(), 1e-300))
        gaps = np.array(gaps)
        print(
            f"tangent vs central FD on {len(pick)} converged updates "
            f"({'decisions of the central update replayed' if frozen else 'as captured'}): "
            f"median {np.median(gaps):.1e}, < 1e-4: {(gaps < 1e-4).sum()}, "
            f"< 1e-2: {(gaps < 1e-2).sum()}, max {gaps.max():.1e}"
        )
        for q, g in zip(pick, gaps, strict=True):
            if g > 1e-2:
                p = -np.trace(d["sig"][q]) / 3
                print(
                    f"  gap {g:.1e}: p'_n {p:.3g} Pa, sub-steps {int(st[q, K.NSUB])}, "
                    f"replay level {d['level'][q]}, |d_eps| {np.abs(d['de'][q]).max():.1e}"
                )
if len(sys.argv) > 2:
    np.savez(sys.argv[2], sig=sig, st=st, fb=fb, its=its)
