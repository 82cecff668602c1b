"""Point kernel of the Hujeux law: explicit sub-stepping (psd/GEFDYN style) with drift check.

Written once, scalar style, for numba. Imported normally the functions are ``numba.njit``
compiled (``cache=True``); :func:`dolfinx_meshfree.materials.hujeux.reference_kernel` loads
this same file a second time under a name ending in ``_py``, where the decorator is the
identity, to give the slow pure-Python/numpy reference used by the tests. Equations: see
``hujeux.py`` and ``shared/reference/hujeux-law.md`` (code_aster signs: compression
negative, phi, psi, beta > 0, p, p_c, p_ref < 0).

Array arguments: ``P`` packed parameters (indices below), ``sig`` (3, 3) Pa, ``st`` (NS,)
state, ``deps`` (3, 3) tensor strain increment. Output arrays are written in place (the
wrapper hands in fresh arrays; nothing the caller owns is changed).

Performance (measured with perf and ``bench/materials.py``): every function but the
allocating entry point :func:`update_points` is compiled without numba's reference counting
(``_nrt=False``, as numba's own allocation-free helpers are). With it, every call of a helper
taking arrays paid an ``NRT_incref`` + ``NRT_decref`` (atomic) per array argument: 58 % of
the kernel's time. Nothing is freed early: all scratch arrays belong to ``update_points``.
The small helpers are inlined (``jit_inline``). The scratch also memoises what a sub-step
would recompute at an unchanged stress/state: K, G (keyed on p), p_c (keyed on eps_v^p) and
the mechanisms that the last drift check evaluated at the end state of a sub-step (reused
by the next sub-step and the tangent). Each reuse gives the numbers the recomputation would:
results are bit-identical to the unmemoised kernel.
"""

import math

import numpy as np

if __name__.endswith("_py"):

    def jit(f):
        """Identity decorator: pure-Python reference copy."""
        return f

    jit_alloc = jit_inline = jit

else:
    import numba
    from numba.core.options import DefaultOptions as _Options

    # numba >= 0.49 maps ``_nrt`` to the "nrt" flag; without it, compile normally
    _NO_NRT = {"_nrt": False} if hasattr(_Options, "_nrt") else {}

    def jit(f):
        """Compile with numba, cached on disk, no reference counting (allocates nothing)."""
        return numba.njit(cache=True, error_model="numpy", **_NO_NRT)(f)

    def jit_inline(f):
        """As :func:`jit`, inlined into its callers by numba (small helpers; measured 6-8 %)."""
        return numba.njit(cache=True, error_model="numpy", inline="always", **_NO_NRT)(f)

    def jit_alloc(f):
        """Compile with numba, cached on disk (may allocate arrays)."""
        return numba.njit(cache=True, error_model="numpy")(f)


# packed parameter indices
K_, G_, N_, BETA, D_, B_, SPHI, SPSI, PCO, PREF = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9
AMON, ACYC, CMON, CCYC, RDELA = 10, 11, 12, 13, 14
RIELA, RDCYC, RICYC, RHYS, RMOB = 15, 16, 17, 18, 19
XM, DILA, PTRAC, XKIMIN, SUBTOL, MAXSUB, DRIFTTOL = 20, 21, 22, 23, 24, 25, 26
SUBFLOOR = 27  # floor of the sub-step control's pressure scale, fraction of |p_ref|
REVLAG = 28  # implicit integration only: 1 lagged reversals (decided at commit), 0 within the step
MONOLAG = 29  # implicit only: 1 lagged returns to monotonic (at the update's end), 0 within it
NP = 30

# state indices
RM = 0  # 0..2 monotonic deviatoric radii r_k
R4 = 3  # monotonic isotropic radius
RC = 4  # 4..6 cyclic deviatoric radii
R4C = 7  # cyclic isotropic radius
EVP = 8  # volumetric plastic strain (compaction < 0)
MODE = 9  # 9..11 deviatoric mode (0 monotonic, 1 cyclic)
MODE4 = 12  # isotropic mode
XIR = 13  # 13..18 reversal point xi_R (2 per plane, reduced coordinates)
NR = 19  # 19..24 unit normal n_R at the reversal point
X4R = 25  # isotropic reversal point |p_R| / (d |p_c|)
S4 = 26  # isotropic cyclic direction (-1 unloading, +1 reloading)
ACT = 27  # 27..30 activity flags: 1 plastic in the last sub-step, NEUTRAL, 0 elastic
NEUTRAL = 0.5  # isotropic: plastic before, neither plastic nor reversed since (not in tangent)
PENDING = -1.0  # lagged reversals (implicit): plastic before, unloaded in this update (< -0.5)
HASP = 31  # 31..33 previous cyclic surface stored (double memory)
XIP = 34  # 34..39 previous xi_R
NPV = 40  # 40..45 previous n_R
RCP = 46  # 46..48 previous cyclic radius
NSUB = 49  # sub-steps used in the last update (diagnostic)
DRIFT = 50  # max relative yield drift after correction (diagnostic)
TENS = 51  # 1: stress reset by the tension cut-off; 0.5: a plane was capped (traction_cap)
NS = 52

# memo scratch WC (NC,): K, G keyed on p; p_c keyed on eps_v^p; VAL + k = 1 while the
# mechanism slot k of the work arrays holds mechanism k at the current (sig, st)
C_P, C_K, C_G, C_E, C_PC, VAL = 0, 1, 2, 3, 4, 5
NC = 9


@jit
def alpha_domain(P, r):
    """alpha(r) of the hysteretic / mobilised domains (hujeux-law.md §3)."""
    if r <= P[RHYS]:
        return 0.0
    if r >= P[RMOB]:
        return 1.0
    x = (r - P[RHYS]) / (P[RMOB] - P[RHYS])
    return x if P[XM] == 1.0 else x ** P[XM]


@jit
def elastic_moduli(P, sig):
    """K, G at the mean stress of sig: K_i (p / p_ref)^n (floored at 1e-7 |p_ref|)."""
    p = (sig[0, 0] + sig[1, 1] + sig[2, 2]) / 3.0
    ratio = max(p / P[PREF], 1e-7)
    c = 1.0 if P[N_] == 0.0 else ratio ** P[N_]
    return P[K_] * c, P[G_] * c


@jit_inline
def moduli(P, sig, WC):
    """:func:`elastic_moduli`, memoised in WC on p (the same p gives the same K, G)."""
    p = (sig[0, 0] + sig[1, 1] + sig[2, 2]) / 3.0
    if p == WC[C_P]:
        return WC[C_K], WC[C_G]
    ratio = max(p / P[PREF], 1e-7)
    c = 1.0 if P[N_] == 0.0 else ratio ** P[N_]
    WC[C_P] = p
    WC[C_K] = P[K_] * c
    WC[C_G] = P[G_] * c
    return WC[C_K], WC[C_G]


@jit_inline
def critical(P, evp, WC):
    """p_c = p_c0 exp(-beta eps_v^p) (< 0), memoised in WC on eps_v^p."""
    if evp == WC[C_E]:
        return WC[C_PC]
    WC[C_E] = evp
    WC[C_PC] = P[PCO] * math.exp(-P[BETA] * evp)
    return WC[C_PC]


@jit_inline
def invalidate(WC):
    """The stress or the state changed: no mechanism slot is current any more."""
    for k in range(4):
        WC[VAL + k] = 0.0


@jit
def c_apply(K, G, X, out):
    """Out = C : X for isotropic C(K, G); X symmetric (3, 3)."""
    tr = X[0, 0] + X[1, 1] + X[2, 2]
    for a in range(3):
        for b in range(3):
            out[a, b] = 2.0 * G * X[a, b]
        out[a, a] += (K - 2.0 * G / 3.0) * tr


@jit
def c_apply3(K, G, X, xs, out, os):
    """out[os] = C : X[xs] for stacked (n, 3, 3) arrays (no array views)."""
    tr = X[xs, 0, 0] + X[xs, 1, 1] + X[xs, 2, 2]
    for a in range(3):
        for b in range(3):
            out[os, a, b] = 2.0 * G * X[xs, a, b]
        out[os, a, a] += (K - 2.0 * G / 3.0) * tr


@jit
def ddot3(A, ia, B, ib):
    """A[ia] : B[ib] for stacked (n, 3, 3) arrays."""
    s = 0.0
    for a in range(3):
        for b in range(3):
            s += A[ia, a, b] * B[ib, a, b]
    return s


@jit
def ddot32(A, ia, B):
    """A[ia] : B for a stacked A (n, 3, 3) and B (3, 3)."""
    s = 0.0
    for a in range(3):
        for b in range(3):
            s += A[ia, a, b] * B[a, b]
    return s


@jit
def trace3(A, ia):
    """Tr A[ia] for a stacked (n, 3, 3) array."""
    return A[ia, 0, 0] + A[ia, 1, 1] + A[ia, 2, 2]


@jit
def ddot(A, B):
    """A : B for (3, 3) arrays."""
    s = 0.0
    for a in range(3):
        for b in range(3):
            s += A[a, b] * B[a, b]
    return s


@jit
def plane(P, sig, k, pc):
    """In-plane quantities of mechanism k: (i, j, p_k, s1, s2, F_k, S_k); S_k = sin(phi)|p_k|F_k."""
    i = (k + 1) % 3
    j = (k + 2) % 3
    pk = 0.5 * (sig[i, i] + sig[j, j]) - P[PTRAC]
    s1 = 0.5 * (sig[i, i] - sig[j, j])
    s2 = sig[i, j]
    if pk >= -1e-9 * abs(P[PREF]):
        return i, j, pk, s1, s2, 0.0, 0.0
    F = 1.0 - P[B_] * math.log(pk / pc)
    return i, j, pk, s1, s2, F, -P[SPHI] * pk * F


@jit
def mechanism(P, sig, st, k, pc, mono, n, psi, slot):
    """Yield value, gradients and flow of mechanism k at (sig, st) (hujeux-law.md §2-§5).

    Args:
        P: packed parameters.
        sig: stress (3, 3).
        st: state (NS,).
        k: 0, 1, 2 deviatoric planes (yz, zx, xy), 3 isotropic.
        pc: critical pressure p_c0 exp(-beta eps_v^p) (< 0).
        mono: evaluate the monotonic surface even if the mechanism is in cyclic mode.
        n: out (m, 3, 3) stack; n[slot] receives df/dsigma.
        psi: out (m, 3, 3) stack; psi[slot] receives the plastic flow direction.
        slot: index written in n and psi.

    Returns:
        (f [Pa], df/deps_v^p [Pa], H = -df/dr * dr/dlambda [Pa], dr/dlambda, scale [Pa], ok)
        where ok is False when the plane is in tension (mechanism skipped).
    """
    for a in range(3):
        for b in range(3):
            n[slot, a, b] = 0.0
            psi[slot, a, b] = 0.0
    beta = P[BETA]
    if k == 3:
        p = (sig[0, 0] + sig[1, 1] + sig[2, 2]) / 3.0 - P[PTRAC]
        if p >= -1e-9 * abs(P[PREF]):
            return 0.0, 0.0, 0.0, 0.0, 1.0, False
        dpc = P[D_] * abs(pc)
        if st[MODE4] < 0.5 or mono:
            r = st[R4]
            om = max((1.0 - r) ** 2, P[XKIMIN])
            drdl = om / (P[CMON] * pc / P[PREF])
            for a in range(3):
                n[slot, a, a] = -1.0 / 3.0
                psi[slot, a, a] = -1.0 / 3.0
            return -p - dpc * r, beta * dpc * r, dpc * drdl, drdl, dpc, True
        s4 = st[S4]
        r = st[R4C]
        om = max((1.0 - r) ** 2, P[XKIMIN])
        drdl = om / (P[CCYC] * pc / P[PREF])
        for a in range(3):
            n[slot, a, a] = -s4 / 3.0
            psi[slot, a, a] = -s4 / 3.0
        f = s4 * (-p - dpc * st[X4R]) - dpc * r
        return f, beta * dpc * (s4 * st[X4R] + r), dpc * drdl, drdl, dpc, True

    i, j, pk, s1, s2, F, S = plane(P, sig, k, pc)
    if S <= 0.0 or F <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 1.0, False
    sphi = P[SPHI]
    bb = P[B_]
    if st[MODE + k] < 0.5 or mono:
        r = st[RM + k]
        q = math.sqrt(s1 * s1 + s2 * s2)
        u1 = s1 / q if q > 0.0 else 0.0
        u2 = s2 / q if q > 0.0 else 0.0
        f = q - S * r
        dfdp = sphi * r * (F - bb)  # df/dp_k (p_k signed): -r dS/dp_k, dS/dp_k = -sphi (F - b)
        dfde = sphi * abs(pk) * r * bb * beta
        al = alpha_domain(P, r)
        a_r = P[ACYC] + (P[AMON] - P[ACYC]) * al
        drdl = (1.0 - r) ** 2 / a_r
        H = S * drdl
        lam = -P[DILA] * al * (P[SPSI] - q / abs(pk))
        m1, m2 = u1, u2
    else:
        r = st[RC + k]
        xr1 = st[XIR + 2 * k]
        xr2 = st[XIR + 2 * k + 1]
        nr1 = st[NR + 2 * k]
        nr2 = st[NR + 2 * k + 1]
        c1 = xr1 - r * nr1
        c2 = xr2 - r * nr2
        v1 = s1 - S * c1
        v2 = s2 - S * c2
        qc = math.sqrt(v1 * v1 + v2 * v2)
        m1 = v1 / qc if qc > 0.0 else nr1
        m2 = v2 / qc if qc > 0.0 else nr2
        f = qc - S * r
        w = m1 * c1 + m2 * c2 + r
        dfdp = sphi * (F - bb) * w  # (df/dS) dS/dp_k with df/dS = -w, dS/dp_k = -sphi (F - b)
        dfde = w * sphi * abs(pk) * bb * beta
        al = alpha_domain(P, r)
        a_r = P[ACYC] + (P[AMON] - P[ACYC]) * al
        denom = max(1.0 - (m1 * nr1 + m2 * nr2), 1e-3)
        drdl = (1.0 - r) ** 2 / (a_r * denom)
        H = S * (1.0 - r) ** 2 / a_r
        proj = s1 * m1 + s2 * m2
        lam = -P[DILA] * al * (P[SPSI] - proj / abs(pk))
    # gradient: df = m . ds + dfdp dp_k ; ds1 = (dsii - dsjj)/2, ds2 = dsij, dp_k = (dsii+dsjj)/2
    n[slot, i, i] = 0.5 * m1 + 0.5 * dfdp
    n[slot, j, j] = -0.5 * m1 + 0.5 * dfdp
    n[slot, i, j] = 0.5 * m2
    n[slot, j, i] = 0.5 * m2
    psi[slot, i, i] = 0.5 * m1 + 0.5 * lam
    psi[slot, j, j] = -0.5 * m1 + 0.5 * lam
    psi[slot, i, j] = 0.5 * m2
    psi[slot, j, i] = 0.5 * m2
    return f, dfde, H, drdl, S, True


@jit_inline
def mono_value(P, sig, st, k, pc):
    """(f, scale, ok) of mechanism k's monotonic surface, as ``mechanism(mono=True)`` gives.

    Without the gradient and flow: the cyclic -> monotonic test needs the gradient only when
    the stress is on the surface.
    """
    if k == 3:
        p = (sig[0, 0] + sig[1, 1] + sig[2, 2]) / 3.0 - P[PTRAC]
        if p >= -1e-9 * abs(P[PREF]):
            return 0.0, 1.0, False
        dpc = P[D_] * abs(pc)
        return -p - dpc * st[R4], dpc, True
    i, j, pk, s1, s2, F, S = plane(P, sig, k, pc)
    if S <= 0.0 or F <= 0.0:
        return 0.0, 1.0, False
    q = math.sqrt(s1 * s1 + s2 * s2)
    return q - S * st[RM + k], S, True


@jit_inline
def lu_factor(M, m, piv):
    """LU factors (partial pivoting) of the leading m x m block of M, in place.

    The multipliers stay in the column where they were computed (rows are swapped from the
    pivot column on), so :func:`lu_solve` replays the elimination of the right-hand side in
    the original order: factor + solve is :func:`solve_small` operation for operation.
    Returns False on a zero pivot.
    """
    for c in range(m):
        p = c
        for r in range(c + 1, m):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if abs(M[p, c]) < 1e-300:
            return False
        piv[c] = p
        if p != c:
            for q in range(c, m):
                t = M[c, q]
                M[c, q] = M[p, q]
                M[p, q] = t
        for r in range(c + 1, m):
            fac = M[r, c] / M[c, c]
            for q in range(c + 1, m):
                M[r, q] -= fac * M[c, q]
            M[r, c] = fac
    return True


@jit_inline
def lu_solve(M, piv, m, y, x):
    """Solve with the factors of :func:`lu_factor`; y (the right-hand side) is overwritten."""
    for c in range(m):
        p = piv[c]
        if p != c:
            t = y[c]
            y[c] = y[p]
            y[p] = t
        for r in range(c + 1, m):
            y[r] -= M[r, c] * y[c]
    for c in range(m - 1, -1, -1):
        s = y[c]
        for q in range(c + 1, m):
            s -= M[c, q] * x[q]
        x[c] = s / M[c, c]


@jit_inline
def solve_small(A, b, m, x, piv):
    """Solve the leading m x m block A x = b (partial pivoting); A and b are overwritten."""
    if m == 1:  # the factor/solve pair for one unknown, without the calls
        if abs(A[0, 0]) < 1e-300:
            return False
        x[0] = b[0] / A[0, 0]
        return True
    if not lu_factor(A, m, piv):
        return False
    lu_solve(A, piv, m, b, x)
    return True


@jit
def _trace(X):
    return X[0, 0] + X[1, 1] + X[2, 2]


@jit
def _evaluate(P, sig, st, k, pc, K, G, Nm, PSI, CPSI, f, dfde, H, drdl, scale, ok, WC):
    """Mechanism k at (sig, st) into slot k of the per-mechanism arrays (marked current)."""
    fk, dk, hk, rk, sk, okk = mechanism(P, sig, st, k, pc, False, Nm, PSI, k)
    f[k] = fk
    dfde[k] = dk
    H[k] = hk
    drdl[k] = rk
    scale[k] = sk
    ok[k] = okk
    c_apply3(K, G, PSI, k, CPSI, k)
    WC[VAL + k] = 1.0


@jit
def _system(P, sig, st, pc, K, G, Nm, PSI, CPSI, f, dfde, H, drdl, scale, ok, WC):
    """All four mechanisms at (sig, st): evaluates the slots that are not current."""
    for k in range(4):
        if WC[VAL + k] < 0.5:
            _evaluate(P, sig, st, k, pc, K, G, Nm, PSI, CPSI, f, dfde, H, drdl, scale, ok, WC)


@jit_inline
def _matrix(idx, m, Nm, PSI, CPSI, dfde, H, A):
    """Consistency matrix A_ab = n_a : C : Psi_b - df_a/deps_v^p tr(Psi_b) + delta_ab H_a."""
    for a in range(m):
        ka = idx[a]
        for b in range(m):
            kb = idx[b]
            A[a, b] = ddot3(Nm, ka, CPSI, kb) - dfde[ka] * trace3(PSI, kb)
        A[a, a] += H[ka]


@jit_inline
def _harden(P, st, k, dl, drdl):
    """Increment the radius of mechanism k's current surface by dl * dr/dlambda (cap 1)."""
    if k == 3:
        slot = R4 if st[MODE4] < 0.5 else R4C
    else:
        slot = RM + k if st[MODE + k] < 0.5 else RC + k
    st[slot] = min(st[slot] + dl * drdl, 1.0)


@jit_inline
def iso_reversed(P, st, sig0, pc0, sig1, pc1):
    """Whether the isotropic mobilisation |p| / (d |p_c|) moved against the current branch.

    Branch: loading (monotonic, or cyclic with S4 = +1: |p| / (d |p_c|) increasing) or
    unloading (cyclic, S4 = -1). From sig0, p_c0 (sub-step start) to sig1, p_c1 (end); a
    relative change below 1e-12 is neutral (not a reversal).
    """
    rho0 = abs(_trace(sig0) / 3.0 - P[PTRAC]) / (P[D_] * abs(pc0))
    rho1 = abs(_trace(sig1) / 3.0 - P[PTRAC]) / (P[D_] * abs(pc1))
    branch = -1.0 if (st[MODE4] > 0.5 and st[S4] < 0.0) else 1.0
    return branch * (rho1 - rho0) < -1e-12 * rho0


@jit_inline
def restore_memory(st):
    """Double memory of the cyclic deviatoric surfaces (docs/hujeux.md §5.1, item 6).

    A cyclic surface that has grown back to the previous one (r^c >= the stored radius)
    restores the previous reversal point and normal; a cyclic mechanism whose radius reaches
    its monotonic radius returns to the monotonic surface. Shared by both integrations.
    """
    for k in range(3):
        if st[MODE + k] > 0.5:
            if st[HASP + k] > 0.5 and st[RC + k] >= st[RCP + k]:
                st[XIR + 2 * k] = st[XIP + 2 * k]
                st[XIR + 2 * k + 1] = st[XIP + 2 * k + 1]
                st[NR + 2 * k] = st[NPV + 2 * k]
                st[NR + 2 * k + 1] = st[NPV + 2 * k + 1]
                st[HASP + k] = 0.0
            if st[RC + k] >= st[RM + k]:
                st[MODE + k] = 0.0


@jit
def reverse(P, st, k, sig0, pc0):
    """Load reversal of mechanism k at the stress sig0: start a cyclic surface (§5)."""
    if k == 3:
        p = _trace(sig0) / 3.0 - P[PTRAC]
        x = abs(p) / (P[D_] * abs(pc0))
        if st[MODE4] < 0.5:
            st[S4] = -1.0
        else:
            st[S4] = -st[S4]
        st[X4R] = x
        st[R4C] = P[RICYC]
        st[MODE4] = 1.0
        return
    i, j, pk, s1, s2, F, S = plane(P, sig0, k, pc0)
    if S <= 0.0:
        return
    x1 = s1 / S
    x2 = s2 / S
    if st[MODE + k] < 0.5:
        nx = math.sqrt(x1 * x1 + x2 * x2)
        if nx <= 0.0:
            return
        n1 = x1 / nx
        n2 = x2 / nx
        st[RM + k] = max(st[RM + k], min(nx, 1.0))
        st[HASP + k] = 0.0
    else:
        r = st[RC + k]
        c1 = st[XIR + 2 * k] - r * st[NR + 2 * k]
        c2 = st[XIR + 2 * k + 1] - r * st[NR + 2 * k + 1]
        v1 = x1 - c1
        v2 = x2 - c2
        nv = math.sqrt(v1 * v1 + v2 * v2)
        if nv <= 0.0:
            return
        n1 = v1 / nv
        n2 = v2 / nv
        st[XIP + 2 * k] = st[XIR + 2 * k]
        st[XIP + 2 * k + 1] = st[XIR + 2 * k + 1]
        st[NPV + 2 * k] = st[NR + 2 * k]
        st[NPV + 2 * k + 1] = st[NR + 2 * k + 1]
        st[RCP + k] = r
        st[HASP + k] = 1.0
    st[XIR + 2 * k] = x1
    st[XIR + 2 * k + 1] = x2
    st[NR + 2 * k] = n1
    st[NR + 2 * k + 1] = n2
    st[RC + k] = P[RDCYC]
    st[MODE + k] = 1.0


@jit_inline
def tension(P, sig, st):
    """Tension cut-off: reset to a tiny isotropic compression (code_aster hujela)."""
    p = _trace(sig) / 3.0 - P[PTRAC]
    if p < -1e-7 * abs(P[PREF]):
        return False
    for a in range(3):
        for b in range(3):
            sig[a, b] = 0.0
        sig[a, a] = P[PTRAC] + 1.01e-7 * P[PREF]
    for k in range(4):
        st[ACT + k] = 0.0
    st[TENS] = 1.0
    return True


@jit
def traction_cap(P, sig, K, G, T, A, g, x, act, idx, piv):
    """Keep every plane in compression: p_k - ptrac <= -1e-6 |p_ref|.

    As code_aster's traction mechanisms: perfectly plastic, flow (e_i e_i + e_j e_j)/2, not
    counted in eps_v^p.

    T (6, 3, 3) scratch: T[0:3] flows, T[3:6] C : flows; act, idx, piv scratch. Returns True
    if it acted.
    """
    ptol = P[PTRAC] - 1e-6 * abs(P[PREF])
    any_v = False
    for k in range(3):
        i = (k + 1) % 3
        j = (k + 2) % 3
        act[k] = 0.5 * (sig[i, i] + sig[j, j]) - ptol > 0.0
        any_v = any_v or act[k]
    if not any_v:
        return False
    for k in range(3):
        i = (k + 1) % 3
        j = (k + 2) % 3
        for a in range(3):
            for b in range(3):
                T[k, a, b] = 0.0
        T[k, i, i] = 0.5
        T[k, j, j] = 0.5
        c_apply3(K, G, T, k, T, 3 + k)
    for _it in range(4):
        m = 0
        for k in range(3):
            if act[k]:
                idx[m] = k
                i = (k + 1) % 3
                j = (k + 2) % 3
                g[m] = 0.5 * (sig[i, i] + sig[j, j]) - ptol
                m += 1
        if m == 0:
            return True
        for a in range(m):
            for b in range(m):
                A[a, b] = ddot3(T, idx[a], T, 3 + idx[b])
        if not solve_small(A, g, m, x, piv):
            return True
        neg = False
        for a in range(m):
            if x[a] < 0.0:
                act[idx[a]] = False
                neg = True
        if neg:
            continue
        for a in range(m):
            for b in range(3):
                for c in range(3):
                    sig[b, c] -= x[a] * T[3 + idx[a], b, c]
        return True
    return True


@jit
def substep(P, sig, st, de, WT, WV, WB, WI, A, WC):
    """One explicit sub-step: elastic predictor, active-set consistency solve, drift check.

    WT (16, 3, 3), WV (12, 4), WB (2, 4) bool, WI (2, 4) int, A (4, 4), WC (NC,): scratch
    arrays. The mechanism slots marked current in WC (the last drift check of the previous
    sub-step, at this very stress and state) are not evaluated again.
    """
    Nm, PSI, CPSI, Nm2, PSI2 = WT[0:4], WT[4:8], WT[8:12], WT[12:13], WT[13:14]
    dse, dsig, sig0 = WT[14], WT[15], WT[13]  # PSI2 slot is free again after use below
    f, dfde, H, drdl, scale, rhs, x, dl, ftr = (
        WV[0],
        WV[1],
        WV[2],
        WV[3],
        WV[4],
        WV[5],
        WV[6],
        WV[7],
        WV[8],
    )
    ok, cand = WB[0], WB[1]
    idx, piv = WI[0], WI[1]
    pc = critical(P, st[EVP], WC)
    K, G = moduli(P, sig, WC)
    c_apply(K, G, de, dse)
    # a cyclic mechanism whose stress has reached its monotonic surface and loads it: back to
    # monotonic (the elastic trial alone must not decide: the cyclic surface is softer)
    for k in range(4):
        cyc = st[MODE4] > 0.5 if k == 3 else st[MODE + k] > 0.5
        if cyc:
            fm, sm, okm = mono_value(P, sig, st, k, pc)
            if okm and fm > -1e-6 * sm:
                mechanism(P, sig, st, k, pc, True, Nm2, PSI2, 0)
                if ddot32(Nm2, 0, dse) > 0.0:
                    if k == 3:
                        st[MODE4] = 0.0
                    else:
                        st[MODE + k] = 0.0
                        st[HASP + k] = 0.0
                    WC[VAL + k] = 0.0
    _system(P, sig, st, pc, K, G, Nm, PSI, CPSI, f, dfde, H, drdl, scale, ok, WC)
    for a in range(3):
        for b in range(3):
            sig0[a, b] = sig[a, b]
    for k in range(4):
        ftr[k] = f[k] + ddot32(Nm, k, dse)
        cand[k] = ok[k] and ftr[k] > 1e-10 * scale[k]
    for _it in range(12):
        m = 0
        for k in range(4):
            if cand[k]:
                idx[m] = k
                rhs[m] = ftr[k]
                m += 1
        for k in range(4):
            dl[k] = 0.0
        if m > 0:
            _matrix(idx, m, Nm, PSI, CPSI, dfde, H, A)
            if not solve_small(A, rhs, m, x, piv):
                break
            for a in range(m):
                dl[idx[a]] = x[a]
        changed = False
        for a in range(m):
            if x[a] < 0.0:
                cand[idx[a]] = False
                changed = True
        if changed:
            continue
        devp = 0.0
        for a in range(3):
            for b in range(3):
                dsig[a, b] = dse[a, b]
        for k in range(4):
            if dl[k] > 0.0:
                devp += dl[k] * trace3(PSI, k)
                for a in range(3):
                    for b in range(3):
                        dsig[a, b] -= dl[k] * CPSI[k, a, b]
        for k in range(4):
            if ok[k] and not cand[k]:
                if f[k] + ddot32(Nm, k, dsig) + dfde[k] * devp > 1e-10 * scale[k]:
                    cand[k] = True
                    changed = True
        if not changed:
            break
    # update
    devp = 0.0
    for k in range(4):
        if cand[k] and dl[k] > 0.0:
            devp += dl[k] * trace3(PSI, k)
    for a in range(3):
        for b in range(3):
            s = dse[a, b]
            for k in range(4):
                if cand[k] and dl[k] > 0.0:
                    s -= dl[k] * CPSI[k, a, b]
            sig[a, b] += s
    invalidate(WC)
    evp0 = st[EVP]
    st[EVP] += devp
    for k in range(4):
        if cand[k] and dl[k] > 0.0:
            _harden(P, st, k, dl[k], drdl[k])
    # reversals: mechanisms plastic before (or neutral since), elastic now (stress at the
    # sub-step start). The isotropic mechanism reverses only if its mobilisation moved
    # against its branch; a neutral sub-step (undrained and elastic: p' and p_c unchanged)
    # marks it ACT = NEUTRAL instead (neither plastic nor reversed), as code_aster keeps a
    # mechanism whose loading index is >= 0 active (hujpot).
    pc0 = critical(P, evp0, WC)
    pc1 = critical(P, st[EVP], WC)
    for k in range(4):
        now = cand[k] and dl[k] > 0.0
        if st[ACT + k] > 0.25 and not now:
            if k == 3 and not iso_reversed(P, st, sig0, pc0, sig, pc1):
                st[ACT + 3] = NEUTRAL
                continue
            reverse(P, st, k, sig0, pc0)
        st[ACT + k] = 1.0 if now else 0.0
    # cyclic deviatoric surfaces: double memory and return to the monotonic surface
    restore_memory(st)
    # cyclic isotropic segment: back to the monotonic mechanism once the stress has crossed
    # the monotonic surface (code_aster hujact: the monotonic criterion is checked at the end
    # stress). The start-of-sub-step test above needs an elastic trial that loads it, which
    # an undrained path (tr d_eps = 0) never gives: there |p'| rises by dilatancy alone.
    # Tolerance 1e-7 on |p|/(d|p_c|) - r_4, code_aster's tole1.
    if st[MODE4] > 0.5:
        fm, sm, okm = mono_value(P, sig, st, 3, critical(P, st[EVP], WC))
        if okm and fm > 1e-7 * sm:
            st[MODE4] = 0.0
    # drift check and consistent correction (Potts & Gens) on the active set
    drift = 0.0
    nact = 0
    for k in range(4):
        if st[ACT + k] > 0.5:
            nact += 1
    K, G = moduli(P, sig, WC)
    if traction_cap(P, sig, K, G, WT[10:16], A, WV[9], WV[10], WB[1], idx, piv):
        st[TENS] = max(st[TENS], 0.5)
    for _it in range(4):
        if tension(P, sig, st):
            invalidate(WC)
            return
        if nact == 0:
            break
        pc = critical(P, st[EVP], WC)
        K, G = moduli(P, sig, WC)
        for k in range(4):
            ok[k] = False
            if st[ACT + k] > 0.5:
                _evaluate(P, sig, st, k, pc, K, G, Nm, PSI, CPSI, f, dfde, H, drdl, scale, ok, WC)
        m = 0
        drift = 0.0
        for k in range(4):  # only outward drift is corrected (radii never decrease)
            if st[ACT + k] > 0.5 and ok[k] and f[k] > 0.0:
                idx[m] = k
                rhs[m] = f[k]
                m += 1
                drift = max(drift, f[k] / scale[k])
        if drift <= P[DRIFTTOL] or m == 0 or _it == 3:
            break  # the ACT slots hold the final state (current: reused by the next sub-step)
        _matrix(idx, m, Nm, PSI, CPSI, dfde, H, A)
        if not solve_small(A, rhs, m, x, piv):
            break
        invalidate(WC)
        for a in range(m):
            k = idx[a]
            if x[a] <= 0.0:
                continue
            st[EVP] += x[a] * trace3(PSI, k)
            for b in range(3):
                for c in range(3):
                    sig[b, c] -= x[a] * CPSI[k, b, c]
            _harden(P, st, k, x[a], drdl[k])
    st[DRIFT] = max(st[DRIFT], drift)


@jit
def tangent(P, sig, st, mode, D, WT, WV, WB, WI, A, WC):
    """Elastic (mode 0) or continuum elastoplastic (mode 1) tangent at the final state.

    The ACT mechanisms that the last drift check left current in WC are not evaluated again.
    """
    Nm, PSI, CPSI, CN = WT[0:4], WT[4:8], WT[8:12], WT[12:16]
    K, G = moduli(P, sig, WC)
    # C = lam I x I + 2 G I_sym, entry by entry as lam d_ij d_km + G (d_ik d_jm + d_im d_jk)
    lam = K - 2.0 * G / 3.0
    for i in range(3):
        for j in range(3):
            for k in range(3):
                for m in range(3):
                    D[i, j, k, m] = 0.0
        D[i, i, i, i] = lam + G * 2.0
    for i in range(3):
        for j in range(3):
            if i != j:
                D[i, i, j, j] = lam
                D[i, j, i, j] = G
                D[i, j, j, i] = G
    if mode == 0:
        return
    nact = 0
    for k in range(4):
        if st[ACT + k] > 0.5:
            nact += 1
    if nact == 0:
        return
    f, dfde, H, drdl, scale, e, col = WV[0], WV[1], WV[2], WV[3], WV[4], WV[5], WV[6]
    Ainv = WV[8:12]
    ok = WB[0]
    idx, piv = WI[0], WI[1]
    pc = critical(P, st[EVP], WC)
    m = 0
    for k in range(4):
        if st[ACT + k] > 0.5:
            if WC[VAL + k] < 0.5:
                _evaluate(P, sig, st, k, pc, K, G, Nm, PSI, CPSI, f, dfde, H, drdl, scale, ok, WC)
            if ok[k]:
                idx[m] = k
                m += 1
    if m == 0:
        return
    for a in range(m):
        c_apply3(K, G, Nm, idx[a], CN, a)
    _matrix(idx, m, Nm, PSI, CPSI, dfde, H, A)
    if not lu_factor(A, m, piv):
        return
    for b in range(m):
        for a in range(4):
            e[a] = 1.0 if a == b else 0.0
        lu_solve(A, piv, m, e, col)
        for a in range(m):
            Ainv[a, b] = col[a]
    # D -= sum_ab (C : Psi_a) Ainv_ab (C : n_b): both factors are exactly symmetric, so only
    # i <= j, k <= q are computed (same operations, same order) and mirrored
    for a in range(m):
        for b in range(m):
            w = Ainv[a, b]
            ka = idx[a]
            for i in range(3):
                for j in range(i, 3):
                    cp = CPSI[ka, i, j] * w
                    for k in range(3):
                        for q in range(k, 3):
                            D[i, j, k, q] -= cp * CN[b, k, q]
    for i in range(3):
        for j in range(i, 3):
            for k in range(3):
                for q in range(k, 3):
                    v = D[i, j, k, q]
                    D[i, j, q, k] = v
                    D[j, i, k, q] = v
                    D[j, i, q, k] = v


@jit
def update_point(P, sig_n, st_n, deps, sig, st, D, tangent_mode, WT, WV, WB, WI, A, de, sb, stb,
                 WC, ds):  # fmt: skip
    """Hujeux update at one point: sub-step count, sub-steps, tangent (outputs in place).

    deps is symmetrised here (into the scratch ds): sym(deps) = (deps + deps^T) / 2.
    """
    for a in range(3):
        for b in range(3):
            sig[a, b] = sig_n[a, b]
            ds[a, b] = 0.5 * (deps[a, b] + deps[b, a])
    for a in range(NS):
        st[a] = st_n[a]
    invalidate(WC)
    st[TENS] = 0.0
    st[DRIFT] = 0.0
    pc = critical(P, st[EVP], WC)
    K, G = moduli(P, sig, WC)
    dse = WT[14]
    c_apply(K, G, ds, dse)
    p = _trace(sig) / 3.0 - P[PTRAC]
    dp = abs(_trace(dse)) / 3.0
    ratio = dp / max(abs(p), 1e-3 * abs(P[PREF]))
    ratio = max(ratio, dp / (P[D_] * abs(pc)))
    for k in range(3):
        i, j, pk, s1, s2, F, S = plane(P, sig, k, pc)
        if S > 0.0:
            d1 = 0.5 * (dse[i, i] - dse[j, j])
            d2 = dse[i, j]
            ratio = max(ratio, math.sqrt(d1 * d1 + d2 * d2) / S)
    nsub = int(min(max(1.0, math.ceil(ratio / P[SUBTOL])), P[MAXSUB]))
    # sub-steps of the elastic-predictor size h0, refined (never enlarged) when the actual
    # change of p or of any in-plane deviator exceeds 4 substep_tol * max(|p|, 1e-5 |p_ref|):
    # near p = 0 the plastic dilatancy, invisible to the predictor, is stiff.
    h0 = 1.0 / nsub
    h = h0
    done = 0.0
    count = 0
    hmin = 1.0 / (8.0 * P[MAXSUB])
    while done < 1.0 - 1e-12 and count < 8 * P[MAXSUB]:
        h = min(h, 1.0 - done)
        for a in range(3):
            for b in range(3):
                de[a, b] = ds[a, b] * h
                sb[a, b] = sig[a, b]
        for a in range(NS):
            stb[a] = st[a]
        substep(P, sig, st, de, WT, WV, WB, WI, A, WC)
        count += 1
        p_old = _trace(sb) / 3.0
        meas = abs(_trace(sig) / 3.0 - p_old)
        for k in range(3):
            i = (k + 1) % 3
            j = (k + 2) % 3
            d1 = 0.5 * ((sig[i, i] - sig[j, j]) - (sb[i, i] - sb[j, j]))
            d2 = sig[i, j] - sb[i, j]
            meas = max(meas, math.sqrt(d1 * d1 + d2 * d2))
        meas /= max(abs(p_old - P[PTRAC]), P[SUBFLOOR] * abs(P[PREF]))
        if meas > 4.0 * P[SUBTOL] and h > hmin:
            for a in range(3):
                for b in range(3):
                    sig[a, b] = sb[a, b]
            for a in range(NS):
                st[a] = stb[a]
            invalidate(WC)
            h = max(0.25 * h, hmin)
            continue
        done += h
        if meas < P[SUBTOL]:
            h = min(2.0 * h, h0)
    if done < 1.0 - 1e-12:
        # the sub-step budget ran out (rejected refinements near p' = 0 count too): the rest
        # of the increment is not applied (one explicit sub-step of it there blows the stress
        # up: measured 1e10 Pa at the dam's crest); flag the point (NSUB < 0) for the caller
        st[NSUB] = -count
    else:
        st[NSUB] = count
    tangent(P, sig, st, tangent_mode, D, WT, WV, WB, WI, A, WC)


@jit_alloc
def update_points(P, sig_n, st_n, deps, tangent_mode):
    """Loop of :func:`update_point` over points: (nq,3,3), (nq,NS), (nq,3,3) -> new arrays.

    deps need not be symmetric: its symmetric part is used.
    """
    nq = sig_n.shape[0]
    sig = np.empty_like(sig_n)
    st = np.empty_like(st_n)
    D = np.empty((nq, 3, 3, 3, 3))
    WT = np.zeros((16, 3, 3))
    WV = np.zeros((12, 4))
    WB = np.zeros((2, 4), dtype=np.bool_)
    WI = np.zeros((2, 4), dtype=np.int64)
    A = np.zeros((4, 4))
    de = np.empty((3, 3))
    sb = np.empty((3, 3))
    stb = np.empty(NS)
    WC = np.full(NC, np.nan)
    ds = np.empty((3, 3))
    _points(P, sig_n, st_n, deps, tangent_mode, sig, st, D, WT, WV, WB, WI, A, de, sb, stb, WC, ds)
    return sig, st, D


@jit
def _points(P, sig_n, st_n, deps, tangent_mode, sig, st, D, WT, WV, WB, WI, A, de, sb, stb, WC,
            ds):  # fmt: skip
    """The point loop of :func:`update_points`.

    Compiled without reference counting, so its per-point views of the batch arrays cost
    nothing.
    """
    for q in range(sig_n.shape[0]):
        update_point(P, sig_n[q], st_n[q], deps[q], sig[q], st[q], D[q], tangent_mode,
                     WT, WV, WB, WI, A, de, sb, stb, WC, ds)  # fmt: skip
