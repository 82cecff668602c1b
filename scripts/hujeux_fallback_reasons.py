"""Why captured explicit-fallback updates of the implicit Hujeux law fell back (docs/hujeux.md §7.1).

Usage: python scripts/hujeux_fallback_reasons.py CAPTURE.npz [N]

Keeps the deciding updates (drops the replays of a recorded fallback, D_NS = -1, which make no
implicit attempt), samples N of them (seed 1; all without N), replays each through the
pure-Python twin with an instrumented copy of the local Newton (``newton``: same steps, plus
the reason of a failure) and prints the histogram of the reason of the first and the last
failed implicit attempt, with the active set (slots 0-2 planes, 3 isotropic, 4-6 traction).
"Tension after a full step": no line-search trial decreased |R|^2 and the full step put an
active mechanism's plane in tension (p_k >= 0); "all 8 trials in tension" counts >= 8 trials
rejected by tension over that solve.
"""

import collections
import sys

import numpy as np

from dolfinx_meshfree.materials import hujeux as H

M = H.reference_implicit_kernel()
d0 = np.load(sys.argv[1])
rep = (d0["level"] > 0) & (d0["dec"][:, M.D_OK] == 1) & (d0["dec"][:, M.D_NS] == -1)
print(
    "captured fallback updates", len(rep), "of which replays of a recorded fallback", int(rep.sum())
)
d = {k: d0[k][~rep] for k in d0.files}
if len(sys.argv) > 2:
    pick = np.sort(np.random.default_rng(1).choice(len(d["sig"]), int(sys.argv[2]), replace=False))
    d = {k: v[pick] for k, v in d.items()}
nmax = len(d["sig"])
LOG = []  # newton records of the current implicit_step


def newton(*args):
    try:
        return newton_(*args)
    except OverflowError:
        LOG[-1]["reason"] = "overflow (exp of eps_v^p: a non-finite iterate)"
        LOG[-1]["p"] = None
        return -1


def newton_(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, dY, piv, MV, DPS, SC, Q, V, Ys):
    rec = {
        "m": m,
        "mt": mt,
        "act": tuple(int(idx[a]) for a in range(m)) + tuple(int(tidx[t]) for t in range(mt)),
        "stalls": 0,
        "reason": None,
        "it": 0,
    }
    LOG.append(rec)

    def fail(reason):
        rec["reason"] = reason
        s = Y[:6]
        rec["p"] = -(s[0] + s[1] + s[2]) / 3.0
        rec["pk"] = [0.5 * (s[(k + 1) % 3] + s[(k + 2) % 3]) - P[M.PTRAC] for k in range(3)]
        # which check of eval_mech failed for the active mechanisms at this iterate
        why = set()
        tol_p = -1e-9 * abs(P[M.PREF])
        ev = Y[6]
        try:
            pcr = P[M.PCO] * np.exp(-P[M.BETA] * ev)
        except OverflowError:
            pcr = -np.inf
        for a in range(m):
            k = int(idx[a])
            if k == 3:
                if (s[0] + s[1] + s[2]) / 3.0 - P[M.PTRAC] >= tol_p:
                    why.add("p >= 0")
                continue
            pk = rec["pk"][k]
            if pk >= tol_p:
                why.add("p_k >= 0")
            elif not (1.0 - P[M.B_] * np.log(pk / pcr) > 0.0):
                why.add("F <= 0 (|p_k| > |p_c| e^(1/b))")
        rec["why"] = ", ".join(sorted(why)) if why else "evaluable"
        if reason.startswith("tension"):
            rec["reason"] = reason = "%s [%s]" % (reason, rec["why"])
        J2 = np.zeros_like(J)
        R2 = np.zeros_like(R)
        if M.assemble(P, st, sn6, evpn, de6, Y.copy(), m, idx, mt, tidx, R2, J2, MV, DPS, SC, Q, V):
            n = 7 + 2 * m + mt
            rec["cond"] = float(np.linalg.cond(J2[:n, :n]))
            rec["res"] = float(np.max(np.abs(R2[:n])))
        return -1

    n = 7 + 2 * m + mt
    ps = abs(P[M.PREF])
    if not M.assemble(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, MV, DPS, SC, Q, V):
        return fail("tension at start")
    last_acc = True
    for it in range(M.MAXIT):
        rec["it"] = it
        err = max(abs(R[a]) for a in range(n))
        if not np.isfinite(err):
            return fail("nonfinite")
        e2 = M._merit(R, n)
        Jc = J.copy()
        if not M.factor_local(J, n, m, mt, piv):
            J[:] = Jc
            return fail("singular")
        if err <= M.RTOL:
            return it + 1
        for a in range(n):
            Ys[a] = Y[a]
            R[a] = -R[a]
        M.solve_local(J, piv, n, m, R, dY)
        step = 1.0
        accepted = False
        for _ls in range(8):
            for a in range(6):
                Y[a] = Ys[a] + step * dY[a] * ps
            for a in range(6, n):
                Y[a] = Ys[a] + step * dY[a]
            for a in range(m):
                Y[7 + a] = min(Y[7 + a], 1.0 - 1e-12)
            okr = M.residual(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, MV, DPS, SC, Q, V)
            if not okr:
                rec["lst"] = rec.get("lst", 0) + 1
            if okr:
                if M._merit(R, n) < e2:
                    accepted = True
                    M.jacobian(P, st, Y, m, idx, mt, tidx, J, MV, DPS, SC, V)
                    break
            step *= 0.5
        if not accepted:
            rec["stalls"] += 1
            for a in range(6):
                Y[a] = Ys[a] + dY[a] * ps
            for a in range(6, n):
                Y[a] = Ys[a] + dY[a]
            for a in range(m):
                Y[7 + a] = min(Y[7 + a], 1.0 - 1e-12)
            if not M.assemble(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, MV, DPS, SC, Q, V):
                return fail(
                    "tension after a full step (%s)"
                    % (
                        "line search: all 8 trials in tension"
                        if rec.get("lst", 0) >= 8
                        else "line search: no decrease"
                    )
                )
    return fail("maxit, %s" % ("backtracking stalls" if rec["stalls"] > 3 else "no stalls"))


M.newton = newton
orig_step = M.implicit_step
FAILS = []


def implicit_step(*a):
    LOG.clear()
    its, ok = orig_step(*a)
    if not ok:
        last = LOG[-1] if LOG else None
        if last is not None and last["reason"] is not None:
            r = dict(last)
        else:
            r = {
                "reason": "active-set cycling / no settled set",
                "act": last["act"] if last else (),
                "m": last["m"] if last else 0,
                "mt": 0,
            }
            r["sets"] = [l["act"] for l in LOG]
        r["s1"] = a[-2]
        r["frac"] = a[6]
        FAILS.append(r)
    return its, ok


M.implicit_step = implicit_step

hist = collections.Counter()
hist_first = collections.Counter()
act_h = collections.Counter()
rows = []
nrep = 0
for q in range(min(nmax, len(d["sig"]))):
    FAILS.clear()
    P = d["P"][q]
    sig, st, D, DS, its = M.update_points_dec(
        P,
        d["sig"][q : q + 1].copy(),
        d["st"][q : q + 1].copy(),
        d["de"][q : q + 1].copy(),
        1,
        d["dec"][q : q + 1].copy(),
        int(d["level"][q]),
        d["mem"][q : q + 1].copy(),
    )
    fb = st[0, M.NSUB] >= 1000
    nrep += fb
    if not fb:
        continue
    if not FAILS:
        de6 = np.zeros(6)
        s6 = np.zeros(6)
        ds6 = np.zeros(6)
        dd = d["de"][q]
        for a in range(6):
            de6[a] = 0.5 * (dd[M.V_I[a], M.V_J[a]] + dd[M.V_J[a], M.V_I[a]])
            s6[a] = d["sig"][q][M.V_I[a], M.V_J[a]]
        ns0 = M.accuracy_substeps(P, s6, d["st"][q], de6, ds6)
        dn = d["dec"][q][M.D_NSS]
        FAILS.append(
            {
                "reason": "no implicit attempt: accuracy sub-steps %s > 128"
                % ("(step's D_NSS)" if dn > 0 else ""),
                "act": (),
                "p": None,
            }
        )
        FAILS[-1]["ns0"] = (ns0, dn)
    last = FAILS[-1]
    hist[last["reason"]] += 1
    hist_first[FAILS[0]["reason"]] += 1
    act_h[(last["reason"], last["act"])] += 1
    p0 = -np.trace(d["sig"][q]) / 3
    rows.append(
        (
            q,
            last["reason"],
            last["act"],
            p0,
            last.get("p"),
            last.get("cond"),
            len(FAILS),
            collections.Counter(f["reason"] for f in FAILS),
        )
    )
print(
    "replayed",
    min(nmax, len(d["sig"])),
    "captured fallback updates; fallback reproduced in",
    int(nrep),
)
print("LAST failed attempt reason:")
[print("  %4d  %s" % (v, k)) for k, v in hist.most_common()]
print("FIRST failed attempt reason:")
[print("  %4d  %s" % (v, k)) for k, v in hist_first.most_common()]
print("last reason x active set (0-2 planes, 3 iso, 4-6 traction):")
[print("  %4d  %s" % (v, k)) for k, v in act_h.most_common(15)]
grp = collections.Counter()
for r in rows:
    act = r[2]
    grp[
        ("%d planes" % sum(1 for k in act if k < 3))
        + (" + isotropic" if 3 in act else "")
        + (" + traction" if any(k >= 4 for k in act) else "")
    ] += 1
print("last attempt's active set, grouped:")
[print("  %4d  %s" % (v, k)) for k, v in grp.most_common()]
conds = [r[5] for r in rows if r[5] is not None]
if conds:
    print(
        "cond(J) at the failure where it could be assembled: %d values, median %.1e, max %.1e"
        % (len(conds), np.median(conds), max(conds))
    )
print(
    "mean stress of the failing iterate kPa: min %.1f, median %.2f"
    % (
        min(r[4] for r in rows if r[4] is not None) / 1e3,
        np.median([r[4] for r in rows if r[4] is not None]) / 1e3,
    )
)
print(
    "p'_n kPa: median %.1f min %.1f max %.1f"
    % (
        np.median([r[3] for r in rows]) / 1e3,
        min(r[3] for r in rows) / 1e3,
        max(r[3] for r in rows) / 1e3,
    )
    if rows
    else ""
)
for r in rows[:25]:
    print(
        r[0],
        r[1],
        r[2],
        "p_n %.1f kPa" % (r[3] / 1e3),
        "p_fail %s" % (None if r[4] is None else "%.1f kPa" % (r[4] / 1e3)),
        "cond %s" % (None if r[5] is None else "%.1e" % r[5]),
        "nfails",
        r[6],
        dict(r[7]),
    )
