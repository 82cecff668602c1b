"""Point kernel of the Hujeux law: implicit (backward Euler) integration, algorithmic tangent.

The code_aster scheme (code_aster ``nmhuj``/``hujmid``/``hujjid``; equations in the module
docstring of ``hujeux.py``): one backward-Euler step per strain increment on the unknowns

    Y = (sigma (6), eps_v^p, r_a (active mechanisms), dlambda_a (active), dlambda_t (traction))

with the residuals

    R_sigma = sigma - sigma_n - C(p) : (d_eps - sum_a dlambda_a Psi_a - sum_t dlambda_t T_t)
    R_e     = eps_v^p - eps_v^p_n - sum_a dlambda_a tr Psi_a
    R_r,a   = c ((r_a - r_a,n) / h_a - dlambda_a)  (h = dr/dlambda of §3, §5; c = 2G/|p_ref|)
    R_f,a   = f_a(sigma, eps_v^p, r_a)             (yield surfaces of §2, §5)
    R_t     = p_k - ptol                           (traction mechanisms, code_aster k = 9-11)

solved by a local Newton with the analytic Jacobian. The radius rows are divided by h (in
units of dlambda): with h ~ (1 - r)^2 / a ~ 1e4 on a fresh surface, the form r - r_n -
dlambda h made the Newton steps overshoot r = 1 and stall in backtracking (measured on the
bench batch: 32 -> 13 iterations per update, 15 % -> 0.8 % sub-stepped, 6 % -> 0 % explicit
fallback); the scale c puts their tolerance on dlambda at the stress rows' (1e-11 |p_ref| /
2G); a radius with h <= 1e-6 keeps the undivided form. C(p) is evaluated at the unknown end
stress: the pressure-dependent elasticity K_i (p/p_ref)^n is integrated implicitly (code_aster
solves p+ implicitly, §1), and the tangent differentiates it. The active set is found by the
usual loop: elastic trial -> candidates f > 0; dlambda < 0 -> drop; inactive f > 0 -> add;
re-solve. The algorithmic tangent is d sigma / d d_eps = (J^-1)_{sigma sigma} : C(p): the
implicit-function theorem on the converged system (dR/d d_eps = -C(p) on the stress rows).

Predictor: the explicit kernel's sub-stepped update of the same step (``_hujeux_kernel.py``,
elastic tangent) gives the Newton start (its stress, eps_v^p, radii; multipliers by least
squares on the flows), the first active set (its mechanisms plastic in the last sub-step and
those violated at its end state) and the reversals it made (reversed here at sigma_n). The
converged backward-Euler solution and its checks (dlambda >= 0, f <= FTOL of the inactive
ones, reversal of an unloaded mechanism) stay the decision: the predictor only chooses the
start. The isotropic mechanism reverses only if |p| / (d |p_c|) moved against its branch
(else it is neutral, ACT = NEUTRAL), as in the explicit kernel (code_aster ``hujpot``).

Returns to monotonic are decided at the start of the step (elastic trial direction
C(p_n) : d_eps) or after a solve (end stress outside the monotonic surface); reversals
(cyclic memory, §5) by the predictor or in the active-set loop (a mechanism plastic in the
last step that ends this step elastic reverses at sigma_n). These decisions depend on d_eps,
so a global Newton whose iterates straddle them sees jumps of the residual (measured on the
El Infiernillo dam: from 1.0 s on, 10-40 % of the repeated updates of a step changed the
decision of up to 665 points, reversals first, then sub-step counts and returns to
monotonic; the Newton stalled at a residual floor ~1e-5 at t = 1.189 s). Decision records
(:func:`update_points_dec`): a deciding update records each point's decisions (sub-step
count, explicit fallback, the sub-step of each reversal and return to monotonic, the active
set of each of the first NACT sub-steps, the reversal memory pinned at the first sub-step's
start stress); a replaying update (``frz``) freezes them all (:func:`replay_step`: the
recorded active set solved directly, the recorded memory), so within a global step the
update is a smooth function of d_eps and D, DS are its exact derivatives, and flags in the
record (B_*) where the frozen decisions do not hold at the end state. A replay whose local
Newton fails is retried (explicit predictor start, then 2, 4, 8 sub-steps per recorded one,
same decisions) before that one update is decided anew (flagged B_FAIL, the record kept).
The driver chooses when to freeze and re-decides the flagged points (``Hujeux.begin_step``,
``freeze_step``, ``check_step``; docs/hujeux.md §7.1).

Lagged reversals (P[REVLAG] = 1, ``Hujeux(reversal="lagged")``): no reversal is decided
within an update. A mechanism plastic before that ends a (sub-)step elastic only leaves the
active set (elastic unloading, ACT = PENDING); the predictor's reversals are not applied. At
the end of the update, after its stress and tangent, every PENDING mechanism is reversed at
the end stress (:func:`lagged_reversals`), so the cyclic memory is a function of the
committed state only and, within a global step, the update is a function of d_eps with only
active-set changes (continuous; no reversal jumps). The cost: the reversal point is one
step's elastic unloading late (first order in the step; measured in
``tests/materials/test_hujeux_implicit.py``).

Lagged returns to monotonic (P[MONOLAG] = 1, ``Hujeux(returns="lagged")``): within an update a
cyclic mechanism stays cyclic (no return from the trial direction at the start, none after a
solve, no double-memory restore per sub-step); at the end of the update :func:`lagged_returns`
applies the double memory and returns a cyclic mechanism whose end stress lies outside its
monotonic surface, raising the monotonic radius to that stress. With lagged reversals and
``substeps="step"`` (the accuracy sub-step count of a global step taken by its first update,
record slot D_NSS) no discrete decision of an update depends on the iterate's d_eps but the
active set (continuous) and the local fallbacks below.

Accuracy sub-steps (code_aster ``hujdp``): the increment is split into n equal backward-Euler
sub-steps, n = ceil(ratio / SUBTOL_IMPLICIT), ratio the largest trial change of |p| / |p|,
|p| / (d |p_c|) and each plane's q / (sin phi |p_k| F_k) (:func:`accuracy_substeps`);
SUBTOL_IMPLICIT = 0.25 puts T1 at 400 steps at 2.05 % in q (one step per increment: 4.8 %),
while the dam's increments (1e-5) take one step. The tangent is chained through the
sub-steps (d Z_{k+1} / d Z_k by the implicit-function theorem on each sub-step's system,
Z = sigma, eps_v^p, radii): exact, except that the reversal memory opened at a sub-step's
start stress is held fixed (a step that opens a cyclic surface after its first sub-step has
an approximate tangent; measured 1e-2-1 relative on random 2e-4 increments, 1e-9 without).
The same chain, started from the identity, gives d sigma / d sigma_start
(:func:`update_points_start`), which the finite-strain stress update needs.
A cyclic mechanism whose converged end stress lies outside its monotonic surface is switched
to monotonic and the step re-solved. Memory slots, modes and conventions are those of the
explicit kernel (``_hujeux_kernel.py``), whose reversal and tension helpers are reused, so
both integrations share one state layout.

Near p' = 0 and at the corner of three planes (``ROBUST``, off by default; docs/hujeux.md
§7.1: half the dam's captured fallbacks removed, the dam's halvings not): the traction mechanism
of every plane the explicit predictor ends beyond its cap joins the first active set; every
local Newton step is cut so that no active plane (nor p, with the isotropic mechanism) loses
more than FTB of its compression (:func:`_to_boundary`: the criteria are defined only in
compression); a sub-step whose solve from the predictor fails is solved again from the
elastic trial (restored start, same decisions to take) before the sub-step count doubles.

Fallback: when the local Newton fails (no convergence, singular Jacobian, a plane goes into
tension, active-set cycling), the number of sub-steps is doubled (each a full implicit step
with its own explicit predictor); ``NSUB`` reports the number of sub-steps. If 128 sub-steps
still fail, the explicit kernel's update is used for that point (``NSUB`` then holds the
explicit sub-step count + 1000; measured: 0.00 % of the bench batch at 1e-5, 4 % of a
batch at p' = 3-5 kPa with 1e-4 increments). ``DRIFT`` holds the largest |f|/scale left at
the converged state.

Performance (bench batch, 1e-5 increments, all points plastic; measured with perf and
``bench/materials.py``): the time is the local Newton's (10.9 iterations per update, 1.8
solves: active-set changes; the explicit predictor ~9 %). The mechanism rows are condensed
out of each factorisation (:func:`factor_local`: a 7 x 7 Schur LU instead of the 15 x 15 one)
and the line search evaluates only the residual (:func:`residual`), the Jacobian where a
step is accepted: 1.35-1.45x the earlier kernel's rate in one process, same iterates,
decisions and results to round-off (``tests/materials/test_hujeux_implicit_frozen.py``).
The iteration count sets the rest: a 1e-3 start converges in 4 iterations to RTOL, and the
start and active-set path decide which root and set the loop finds (a step limit on the
radii changed 1-5 % of the points' decisions), so fewer iterations change results.

Same jit / pure-Python twin pattern as ``_hujeux_kernel.py``: loaded under a name ending in
``_py`` it runs as plain Python (with the explicit kernel's pure-Python twin).
"""

import math
import sys

import numpy as np

if __name__.endswith("_py"):
    _E = sys.modules["dolfinx_meshfree.materials._hujeux_kernel_py"]
else:
    from dolfinx_meshfree.materials import _hujeux_kernel as _E

# the explicit kernel's decorators: numba-compiled there, the identity in its twin
jit, jit_inline, jit_alloc = _E.jit, _E.jit_inline, _E.jit_alloc


# parameter and state indices: those of the explicit kernel (one packed layout for both)
K_, G_, N_, BETA, D_, B_, SPHI, SPSI = _E.K_, _E.G_, _E.N_, _E.BETA, _E.D_, _E.B_, _E.SPHI, _E.SPSI
PCO, PREF, AMON, ACYC, CMON, CCYC = _E.PCO, _E.PREF, _E.AMON, _E.ACYC, _E.CMON, _E.CCYC
RDCYC, RHYS, RMOB, XM, DILA = _E.RDCYC, _E.RHYS, _E.RMOB, _E.XM, _E.DILA
PTRAC, XKIMIN, REVLAG, MONOLAG = _E.PTRAC, _E.XKIMIN, _E.REVLAG, _E.MONOLAG
MAXSUB = _E.MAXSUB
RM, R4, RC, R4C, EVP, MODE, MODE4 = _E.RM, _E.R4, _E.RC, _E.R4C, _E.EVP, _E.MODE, _E.MODE4
XIR, NR, X4R, S4, ACT, HASP, XIP, NPV, RCP = (
    _E.XIR, _E.NR, _E.X4R, _E.S4, _E.ACT, _E.HASP, _E.XIP, _E.NPV, _E.RCP)  # fmt: skip
NSUB, DRIFT, TENS, NS, NC = _E.NSUB, _E.DRIFT, _E.TENS, _E.NS, _E.NC

alpha_domain = _E.alpha_domain
mechanism = _E.mechanism
mono_value = _E.mono_value
iso_reversed = _E.iso_reversed
NEUTRAL = _E.NEUTRAL
PENDING = _E.PENDING
reverse = _E.reverse
restore_memory = _E.restore_memory
tension = _E.tension
lu_factor = _E.lu_factor
lu_solve = _E.lu_solve
explicit_point = _E.update_point

# 6-vector order (tensor components): xx, yy, zz, yz, zx, xy, so plane k's shear is 3 + k
V_I = (0, 1, 2, 1, 2, 0)
V_J = (0, 1, 2, 2, 0, 1)

NM = 7  # mechanism slots: 0-2 deviatoric, 3 isotropic, 4-6 traction of planes 0-2
NY = 18  # 6 + 1 + 4 radii + 4 dlambda + 3 traction dlambda
MAXIT = 30  # local Newton iterations
RTOL = 1e-11  # local Newton tolerance (scaled residuals)
FTOL = 1e-9  # relative yield value that activates a mechanism
MAXSPLIT = 64  # sub-steps of the fallback before the explicit kernel takes over
# robustness of the local solve near p' = 0 and at the corner of three planes (ROBUST; docs/
# hujeux.md §7.1, measured on the El Infiernillo dam's captured fallbacks: 2524 -> 1247 still
# in the explicit fallback, but the dam did not halve less, so off by default): the traction
# mechanism of every plane the explicit predictor ends beyond its cap joins the first active
# set; each Newton step is cut so that no active plane (nor p, with the isotropic mechanism)
# loses more than FTB of its compression (:func:`_to_boundary`); a sub-step whose solve from
# the predictor fails is solved again from the elastic trial (:func:`_decide`) before the
# sub-step count doubles
ROBUST = False
FTB = 0.5
SUBTOL_IMPLICIT = 0.25  # accuracy sub-steps: mobilisation change per backward-Euler step
# per-point decision record of one global step (:func:`update_points_dec`): valid flag, the
# sub-step count (-1: explicit fallback), per mechanism the sub-step (1-based, 0: none) that
# reversed it and that returned it to monotonic, the consistency flags of the last update
# (B_* bits, 0: the replayed decisions hold at its end state) and the active set of each of
# the first NACT sub-steps (bit k: mechanism slot k plastic)
D_OK, D_NS, D_REV, D_MONO, D_BAD, D_ACT = 0, 1, 2, 6, 10, 11
NACT = 4
# the accuracy sub-step count of the global step (:func:`update_point`): > 0 the count taken
# by the step's first update (replayed by every later one, deciding or not), 0 not taken yet
# (the next update takes and stores it), -1 taken anew by every update; a deciding update
# does not clear it
D_NSS = D_ACT + NACT
ND = D_NSS + 1
# the reversal memory pinned at the start stress of the first sub-step (a record's float
# part, ``mem``): per plane k the monotonic radius and (xi_R, n_R) at MEM_K * k, the
# isotropic |p_R| / (d |p_c|) at MEM_ISO; replayed as recorded, so the memory does not follow
# the iterate's rotated start stress (its derivative is not in S)
MEM_K, MEM_ISO, NMEM = 5, 15, 16
# consistency flags of a replayed update (its decisions would differ at its end state):
# an active multiplier < 0, an inactive mechanism violated, an unloaded mechanism that would
# reverse, a cyclic mechanism outside its monotonic surface, a return to monotonic at the
# start that the increment's direction would (not) make, more accuracy sub-steps needed,
# the replay failed (the update was decided anew, not recorded)
B_DLAM, B_VIOL, B_REV, B_CYC, B_MONO, B_NS, B_FAIL = 1, 2, 4, 8, 16, 32, 64
NZ = 15  # chained tangent rows: sigma (6), eps_v^p, 8 radius slots (RM..R4C)
# chained tangent columns: 0-5 d / d d_eps (total), 6-11 d / d sigma_start (6-vectors)

# per-mechanism scalars SC[k, .]
S_F, S_FE, S_FR, S_H, S_HE, S_HR, S_SC, S_OK, S_W = 0, 1, 2, 3, 4, 5, 6, 7, 8
HMIN = 1e-6  # below this hardening modulus the radius row is not divided by it
# per-mechanism 6-vectors MV[k, ., :]
V_FS, V_PS, V_PE, V_PR, V_HS = 0, 1, 2, 3, 4


@jit
def alpha_slope(P, r):
    """Slope d alpha / d r of :func:`alpha_domain` (0 outside the mobilised domain)."""
    if r <= P[RHYS] or r >= P[RMOB]:
        return 0.0
    w = P[RMOB] - P[RHYS]
    x = (r - P[RHYS]) / w
    return 1.0 / w if P[XM] == 1.0 else P[XM] * x ** (P[XM] - 1.0) / w


@jit
def c6(K, G, X, out, o):
    """out[o] = C(K, G) : X for a 6-vector X of tensor components (shear: 2 G X)."""
    lam = K - 2.0 * G / 3.0
    tr = X[0] + X[1] + X[2]
    for a in range(3):
        out[o + a] = 2.0 * G * X[a] + lam * tr
    for a in range(3, 6):
        out[o + a] = 2.0 * G * X[a]


@jit
def moduli6(P, s6):
    """(K, G, dln c / dp) at p = tr(sigma) / 3, c = (p / p_ref)^n floored at 1e-7 (§1)."""
    p = (s6[0] + s6[1] + s6[2]) / 3.0
    ratio = p / P[PREF]
    if ratio > 1e-7:
        c = 1.0 if P[N_] == 0.0 else ratio ** P[N_]
        return P[K_] * c, P[G_] * c, P[N_] / p
    c = 1.0 if P[N_] == 0.0 else 1e-7 ** P[N_]
    return P[K_] * c, P[G_] * c, 0.0


@jit
def _clear(MV, DPS, SC, k):
    for a in range(5):
        for b in range(6):
            MV[k, a, b] = 0.0
    for a in range(6):
        for b in range(6):
            DPS[k, a, b] = 0.0
    for a in range(9):
        SC[k, a] = 0.0


@jit
def _plane_out(MV, DPS, k, i, j, fy0, fy1, fy2, m1, m2, lam, dm1, dm2, dl, hy0, hy1, hy2):
    """Map plane derivatives (d/dp_k, d/ds1, d/ds2) of f, Psi, h to 6-vector derivatives.

    p_k = (s_i + s_j)/2, s1 = (s_i - s_j)/2, s2 = s_ij: d/ds_i = (d/dp + d/ds1)/2,
    d/ds_j = (d/dp - d/ds1)/2, d/ds_ij = d/ds2. Flow: Psi_i = (m1 + Lam)/2, Psi_j = (-m1 +
    Lam)/2, Psi_ij = m2/2 (tensor strain). dm1, dm2, dl hold (d/dp, d/ds1, d/ds2) at [0:3].
    """
    sh = 3 + k
    MV[k, V_FS, i] = 0.5 * (fy0 + fy1)
    MV[k, V_FS, j] = 0.5 * (fy0 - fy1)
    MV[k, V_FS, sh] = fy2
    MV[k, V_HS, i] = 0.5 * (hy0 + hy1)
    MV[k, V_HS, j] = 0.5 * (hy0 - hy1)
    MV[k, V_HS, sh] = hy2
    MV[k, V_PS, i] = 0.5 * (m1 + lam)
    MV[k, V_PS, j] = 0.5 * (-m1 + lam)
    MV[k, V_PS, sh] = 0.5 * m2
    # rows: Psi_i, Psi_j, Psi_sh; columns: sigma_i, sigma_j, sigma_sh
    gi0 = 0.5 * (dm1[0] + dl[0])
    gi1 = 0.5 * (dm1[1] + dl[1])
    gi2 = 0.5 * (dm1[2] + dl[2])
    gj0 = 0.5 * (-dm1[0] + dl[0])
    gj1 = 0.5 * (-dm1[1] + dl[1])
    gj2 = 0.5 * (-dm1[2] + dl[2])
    gs0 = 0.5 * dm2[0]
    gs1 = 0.5 * dm2[1]
    gs2 = 0.5 * dm2[2]
    DPS[k, i, i] = 0.5 * (gi0 + gi1)
    DPS[k, i, j] = 0.5 * (gi0 - gi1)
    DPS[k, i, sh] = gi2
    DPS[k, j, i] = 0.5 * (gj0 + gj1)
    DPS[k, j, j] = 0.5 * (gj0 - gj1)
    DPS[k, j, sh] = gj2
    DPS[k, sh, i] = 0.5 * (gs0 + gs1)
    DPS[k, sh, j] = 0.5 * (gs0 - gs1)
    DPS[k, sh, sh] = gs2
    # eps_v^p and r derivatives of Psi sit at [3] and [4] of dm1, dm2, dl
    MV[k, V_PE, i] = 0.5 * (dm1[3] + dl[3])
    MV[k, V_PE, j] = 0.5 * (-dm1[3] + dl[3])
    MV[k, V_PE, sh] = 0.5 * dm2[3]
    MV[k, V_PR, i] = 0.5 * (dm1[4] + dl[4])
    MV[k, V_PR, j] = 0.5 * (-dm1[4] + dl[4])
    MV[k, V_PR, sh] = 0.5 * dm2[4]


@jit
def eval_mech(P, st, k, s6, evp, r, MV, DPS, SC, Q):
    """Yield value, flow and hardening of mechanism slot k with all first derivatives.

    k = 0, 1, 2: deviatoric plane (monotonic or cyclic by st's mode; §2, §3, §4.1, §5.1),
    3: isotropic (§2, §4.2, §4.3, §5.2), 4-6: traction of plane k - 4 (code_aster k = 9-11,
    perfectly plastic f = p_k - ptol, flow (e_i e_i + e_j e_j)/2, not in eps_v^p).
    r is the radius of the current surface (an unknown of the local system). Q (3, 5) scratch.
    Writes SC[k] (f, df/de, df/dr, h, dh/de, dh/dr, scale, ok), MV[k] (df/dsigma, Psi,
    dPsi/de, dPsi/dr, dh/dsigma), DPS[k] = dPsi/dsigma. Returns ok (False: plane in tension).
    """
    _clear(MV, DPS, SC, k)
    beta = P[BETA]
    tol_p = -1e-9 * abs(P[PREF])
    if k >= 4:
        kk = k - 4
        i = (kk + 1) % 3
        j = (kk + 2) % 3
        ptol = P[PTRAC] - 1e-6 * abs(P[PREF])
        SC[k, S_F] = 0.5 * (s6[i] + s6[j]) - ptol
        SC[k, S_SC] = abs(P[PREF])
        SC[k, S_OK] = 1.0
        MV[k, V_FS, i] = 0.5
        MV[k, V_FS, j] = 0.5
        MV[k, V_PS, i] = 0.5
        MV[k, V_PS, j] = 0.5
        return True
    pcr = P[PCO] * math.exp(-beta * evp)  # p_c < 0
    if k == 3:
        p = (s6[0] + s6[1] + s6[2]) / 3.0 - P[PTRAC]
        if p >= tol_p:
            return False
        dpc = -P[D_] * pcr  # d |p_c| > 0, d(d|p_c|)/de = -beta d|p_c|
        om = (1.0 - r) ** 2
        dom = -2.0 * (1.0 - r)
        if om < P[XKIMIN]:
            om = P[XKIMIN]
            dom = 0.0
        if st[MODE4] < 0.5:
            sg = -1.0
            f = -p - dpc * r
            fe = beta * dpc * r
            cc = P[CMON]
        else:
            s4 = st[S4]
            sg = -s4
            f = s4 * (-p - dpc * st[X4R]) - dpc * r
            fe = beta * dpc * (s4 * st[X4R] + r)
            cc = P[CCYC]
        den = cc * pcr / P[PREF]  # > 0, proportional to exp(-beta e)
        h = om / den
        SC[k, S_F] = f
        SC[k, S_FE] = fe
        SC[k, S_FR] = -dpc
        SC[k, S_H] = h
        SC[k, S_HE] = beta * h
        SC[k, S_HR] = dom / den
        SC[k, S_SC] = dpc
        SC[k, S_OK] = 1.0
        for a in range(3):
            MV[k, V_FS, a] = sg / 3.0
            MV[k, V_PS, a] = sg / 3.0
        return True
    i = (k + 1) % 3
    j = (k + 2) % 3
    pk = 0.5 * (s6[i] + s6[j]) - P[PTRAC]
    s1 = 0.5 * (s6[i] - s6[j])
    s2 = s6[3 + k]
    if pk >= tol_p:
        return False
    bb = P[B_]
    sphi = P[SPHI]
    F = 1.0 - bb * math.log(pk / pcr)
    if F <= 0.0:
        return False
    S = -sphi * pk * F
    Sp = -sphi * (F - bb)  # dS/dp_k
    Se = sphi * bb * beta * pk  # dS/deps_v^p (dF/de = -b beta)
    al = alpha_domain(P, r)
    alp = alpha_slope(P, r)
    da = P[AMON] - P[ACYC]
    a_r = P[ACYC] + da * al
    g = (1.0 - r) ** 2 / a_r
    gr = -2.0 * (1.0 - r) / a_r - (1.0 - r) ** 2 * da * alp / (a_r * a_r)
    dila = P[DILA]
    spsi = P[SPSI]
    dm1 = Q[0]
    dm2 = Q[1]
    dl = Q[2]
    for a in range(5):
        dm1[a] = 0.0
        dm2[a] = 0.0
        dl[a] = 0.0
    if st[MODE + k] < 0.5:
        q = math.sqrt(s1 * s1 + s2 * s2)
        if q <= 0.0:
            return False
        u1 = s1 / q
        u2 = s2 / q
        f = q - S * r
        SC[k, S_F] = f
        SC[k, S_FE] = -r * Se
        SC[k, S_FR] = -S
        SC[k, S_H] = g
        SC[k, S_HR] = gr
        SC[k, S_SC] = S
        SC[k, S_OK] = 1.0
        lam = -dila * al * (spsi + q / pk)
        dl[0] = dila * al * q / (pk * pk)
        dl[1] = -dila * al * u1 / pk
        dl[2] = -dila * al * u2 / pk
        dl[4] = -dila * alp * (spsi + q / pk)
        dm1[1] = (1.0 - u1 * u1) / q
        dm1[2] = -u1 * u2 / q
        dm2[1] = -u1 * u2 / q
        dm2[2] = (1.0 - u2 * u2) / q
        _plane_out(MV, DPS, k, i, j, -r * Sp, u1, u2, u1, u2, lam, dm1, dm2, dl, 0.0, 0.0, 0.0)
        return True
    xr1 = st[XIR + 2 * k]
    xr2 = st[XIR + 2 * k + 1]
    nr1 = st[NR + 2 * k]
    nr2 = st[NR + 2 * k + 1]
    c1 = xr1 - r * nr1
    c2 = xr2 - r * nr2
    v1 = s1 - S * c1
    v2 = s2 - S * c2
    qc = math.sqrt(v1 * v1 + v2 * v2)
    if qc <= 0.0:
        return False
    m1 = v1 / qc
    m2 = v2 / qc
    f = qc - S * r
    w = m1 * c1 + m2 * c2 + r
    SC[k, S_F] = f
    SC[k, S_FE] = -Se * w
    SC[k, S_FR] = S * (m1 * nr1 + m2 * nr2) - S
    SC[k, S_SC] = S
    SC[k, S_OK] = 1.0
    fy0 = -Sp * w
    # d v / d x for x = p_k, eps_v^p, r (d v / d s = I)
    vp1, vp2 = -Sp * c1, -Sp * c2
    ve1, ve2 = -Se * c1, -Se * c2
    vr1, vr2 = S * nr1, S * nr2
    P11 = (1.0 - m1 * m1) / qc
    P12 = -m1 * m2 / qc
    P22 = (1.0 - m2 * m2) / qc
    # d m: rows m1, m2; index 0 p_k, 1 s1, 2 s2, 3 e, 4 r
    dm1[0] = P11 * vp1 + P12 * vp2
    dm2[0] = P12 * vp1 + P22 * vp2
    dm1[1] = P11
    dm2[1] = P12
    dm1[2] = P12
    dm2[2] = P22
    dm1[3] = P11 * ve1 + P12 * ve2
    dm2[3] = P12 * ve1 + P22 * ve2
    dm1[4] = P11 * vr1 + P12 * vr2
    dm2[4] = P12 * vr1 + P22 * vr2
    proj = s1 * m1 + s2 * m2
    lam = -dila * al * (spsi + proj / pk)
    # d proj = m . ds + s . dm
    for a in range(5):
        dpr = s1 * dm1[a] + s2 * dm2[a]
        if a == 1:
            dpr += m1
        elif a == 2:
            dpr += m2
        dl[a] = -dila * al * dpr / pk
    dl[0] += dila * al * proj / (pk * pk)
    dl[4] += -dila * alp * (spsi + proj / pk)
    # hardening h = g(r) / den, den = max(1 - m . n_R, 1e-3)
    den = 1.0 - (m1 * nr1 + m2 * nr2)
    floored = den < 1e-3
    if floored:
        den = 1e-3
    h = g / den
    SC[k, S_H] = h
    hq0 = 0.0
    hq1 = 0.0
    hq2 = 0.0
    he = 0.0
    hr = gr / den
    if not floored:
        fac = g / (den * den)  # dh = -g/den^2 dden, dden = -(n_R . dm)
        hq0 = fac * (nr1 * dm1[0] + nr2 * dm2[0])
        hq1 = fac * (nr1 * dm1[1] + nr2 * dm2[1])
        hq2 = fac * (nr1 * dm1[2] + nr2 * dm2[2])
        he = fac * (nr1 * dm1[3] + nr2 * dm2[3])
        hr += fac * (nr1 * dm1[4] + nr2 * dm2[4])
    SC[k, S_HE] = he
    SC[k, S_HR] = hr
    _plane_out(MV, DPS, k, i, j, fy0, m1, m2, m1, m2, lam, dm1, dm2, dl, hq0, hq1, hq2)
    return True


@jit
def _iso_reversed_at(P, st, sn_t, pcn, Y, W):
    """:func:`iso_reversed` of the explicit kernel from sigma_n to the stress Y[0:6] at Y[6].

    The isotropic mechanism reverses only if |p| / (d |p_c|) moved against its branch; a
    neutral step (undrained and elastic: p' and p_c unchanged) keeps it (ACT = NEUTRAL), as
    code_aster keeps a mechanism whose loading index is >= 0 (``hujpot``). W (3, 3) scratch.
    """
    for a in range(6):
        W[V_I[a], V_J[a]] = Y[a]
        W[V_J[a], V_I[a]] = Y[a]
    pc1 = P[PCO] * math.exp(-P[BETA] * Y[6])
    return iso_reversed(P, st, sn_t, pcn, W, pc1)


@jit
def current_radius_slot(st, k):
    """State slot of the radius of mechanism k's current surface (monotonic or cyclic)."""
    if k == 3:
        return R4 if st[MODE4] < 0.5 else R4C
    return RM + k if st[MODE + k] < 0.5 else RC + k


@jit
def assemble(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, MV, DPS, SC, Q, V):
    """Residual R and Jacobian J (n x n, n = 7 + 2 m + mt) of the local system at Y.

    Rows and stress unknowns are in Pa scaled by 1/|p_ref|. V (4, 6) scratch.
    Returns False if an active mechanism cannot be evaluated (its plane is in tension).
    :func:`residual` then :func:`jacobian` (the line search evaluates only the first).
    """
    if not residual(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, MV, DPS, SC, Q, V):
        return False
    jacobian(P, st, Y, m, idx, mt, tidx, J, MV, DPS, SC, V)
    return True


@jit
def residual(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, MV, DPS, SC, Q, V):
    """Residual R of the local system at Y (the rows of :func:`assemble`).

    Leaves what :func:`jacobian` needs at Y: the mechanisms in MV, DPS, SC (and SC[., S_W]),
    the stress in V[0], C(p) : (d_eps - plastic strain) in V[2]. Returns False as
    :func:`assemble`.
    """
    sc = 1.0 / abs(P[PREF])
    s6 = V[0]
    for a in range(6):
        s6[a] = Y[a]
    evp = Y[6]
    for a in range(m):
        if not eval_mech(P, st, idx[a], s6, evp, Y[7 + a], MV, DPS, SC, Q):
            return False
    for t in range(mt):
        eval_mech(P, st, tidx[t], s6, evp, 0.0, MV, DPS, SC, Q)
    K, G, dlnc = moduli6(P, s6)
    E = V[1]
    for a in range(6):
        E[a] = de6[a]
    for a in range(m):
        dlam = Y[7 + m + a]
        for b in range(6):
            E[b] -= dlam * MV[idx[a], V_PS, b]
    for t in range(mt):
        dlam = Y[7 + 2 * m + t]
        for b in range(6):
            E[b] -= dlam * MV[tidx[t], V_PS, b]
    CE = V[2]
    c6(K, G, E, CE, 0)
    # stress rows
    for a in range(6):
        R[a] = (s6[a] - sn6[a] - CE[a]) * sc
    # eps_v^p row
    R[6] = Y[6] - evpn
    for a in range(m):
        ka = idx[a]
        dlam = Y[7 + m + a]
        trp = MV[ka, V_PS, 0] + MV[ka, V_PS, 1] + MV[ka, V_PS, 2]
        R[6] -= dlam * trp
    # radius and yield rows
    for a in range(m):
        ka = idx[a]
        dlam = Y[7 + m + a]
        rr = 7 + a
        h = SC[ka, S_H]
        dr = Y[7 + a] - st[current_radius_slot(st, ka)]
        if h > HMIN:
            # (r - r_n) / h - dlambda: in units of dlambda, and nearly linear in r where
            # r - r_n - dlambda h is not (h ~ (1-r)^2 / a is 1e4 on a fresh cyclic surface,
            # and the Newton steps of that form overshoot r = 1)
            # row scale 2 G_ref / |p_ref|: a multiplier error of the stress rows' tolerance
            cs = 2.0 * P[G_] * sc
            w = cs / h
            R[rr] = dr * w - cs * dlam
        else:
            w = 1.0
            R[rr] = dr - dlam * h
        SC[ka, S_W] = w  # d R_r / d r_n = -w (the chained tangent)
        R[7 + m + a] = SC[ka, S_F] * sc
    for t in range(mt):
        R[7 + 2 * m + t] = SC[tidx[t], S_F] * sc
    return True


@jit
def jacobian(P, st, Y, m, idx, mt, tidx, J, MV, DPS, SC, V):
    """Jacobian J of the local system at Y from what :func:`residual` left at Y."""
    n = 7 + 2 * m + mt
    sc = 1.0 / abs(P[PREF])
    K, G, dlnc = moduli6(P, V[0])
    CE = V[2]
    for r in range(n):
        for c in range(n):
            J[r, c] = 0.0
    # stress rows
    for a in range(6):
        J[a, a] = 1.0
        for c in range(3):
            J[a, c] -= dlnc * CE[a] / 3.0
    tmp = V[3]
    for a in range(m):
        ka = idx[a]
        dlam = Y[7 + m + a]
        c6(K, G, MV[ka, V_PS], tmp, 0)
        for b in range(6):
            J[b, 7 + m + a] = tmp[b] * sc
        for c in range(6):
            c6(K, G, DPS[ka, :, c], tmp, 0)
            for b in range(6):
                J[b, c] += dlam * tmp[b]
        c6(K, G, MV[ka, V_PE], tmp, 0)
        for b in range(6):
            J[b, 6] += dlam * tmp[b] * sc
        c6(K, G, MV[ka, V_PR], tmp, 0)
        for b in range(6):
            J[b, 7 + a] += dlam * tmp[b] * sc
    for t in range(mt):
        c6(K, G, MV[tidx[t], V_PS], tmp, 0)
        for b in range(6):
            J[b, 7 + 2 * m + t] = tmp[b] * sc
    # eps_v^p row
    J[6, 6] = 1.0
    for a in range(m):
        ka = idx[a]
        dlam = Y[7 + m + a]
        trp = MV[ka, V_PS, 0] + MV[ka, V_PS, 1] + MV[ka, V_PS, 2]
        J[6, 7 + m + a] = -trp
        for c in range(6):
            J[6, c] -= dlam * (DPS[ka, 0, c] + DPS[ka, 1, c] + DPS[ka, 2, c]) / sc
        J[6, 6] -= dlam * (MV[ka, V_PE, 0] + MV[ka, V_PE, 1] + MV[ka, V_PE, 2])
        J[6, 7 + a] -= dlam * (MV[ka, V_PR, 0] + MV[ka, V_PR, 1] + MV[ka, V_PR, 2])
    # radius and yield rows
    for a in range(m):
        ka = idx[a]
        dlam = Y[7 + m + a]
        rr = 7 + a
        h = SC[ka, S_H]
        if h > HMIN:
            cs = 2.0 * P[G_] * sc
            w = SC[ka, S_W]
            dr = Y[7 + a] - st[current_radius_slot(st, ka)]
            g = dr * w / h
            for c in range(6):
                J[rr, c] = -g * MV[ka, V_HS, c] / sc
            J[rr, 6] = -g * SC[ka, S_HE]
            J[rr, 7 + a] = w - g * SC[ka, S_HR]
            J[rr, 7 + m + a] = -cs
        else:
            for c in range(6):
                J[rr, c] = -dlam * MV[ka, V_HS, c] / sc
            J[rr, 6] = -dlam * SC[ka, S_HE]
            J[rr, 7 + a] = 1.0 - dlam * SC[ka, S_HR]
            J[rr, 7 + m + a] = -h
        rf = 7 + m + a
        for c in range(6):
            J[rf, c] = MV[ka, V_FS, c]
        J[rf, 6] = SC[ka, S_FE] * sc
        J[rf, 7 + a] = SC[ka, S_FR] * sc
    for t in range(mt):
        rt = 7 + 2 * m + t
        for c in range(6):
            J[rt, c] = MV[tidx[t], V_FS, c]


PIV_MODE = NY - 1  # piv[PIV_MODE] = -1: J holds the condensed factors (factor_local)
CONDENSE_TOL = 1e-6  # smallest |pivot| / |row| of the condensed elimination, else full LU


@jit
def factor_local(J, n, m, mt, piv):
    """Factorise the local Jacobian of :func:`assemble` (in place); False on a zero pivot.

    Without traction mechanisms (mt = 0) the radius and yield rows of mechanism a involve
    only x = (sigma, eps_v^p) and their own (r_a, dlambda_a):
    D_a x + p_a r_a + q_a dlambda_a and E_a x + s_a r_a. Eliminating (r_a, dlambda_a) on
    those two pivots leaves the 7 x 7 Schur complement S = A - sum_a (u_a E_a + v_a D_a),
    u_a = (B_a - C_a p_a / q_a) / s_a, v_a = C_a / q_a (A, B_a, C_a: the x rows' blocks),
    LU-factorised with partial pivoting: ~1/3 of the flops of the full LU (n = 15 with
    four mechanisms). u_a, v_a overwrite B_a, C_a; S's factors overwrite A; the mechanism
    rows stay (:func:`solve_local` needs them). When a pivot is small against its row
    (CONDENSE_TOL), or with traction mechanisms, the full LU with partial pivoting instead.
    Both solve the same system: the roots and tangents agree to round-off.
    """
    if mt == 0 and m > 0:
        ok = True
        for a in range(m):
            ra = 7 + a
            la = 7 + m + a
            rmax = abs(J[ra, ra])
            lmax = 0.0
            for c in range(7):
                rmax = max(rmax, abs(J[ra, c]))
                lmax = max(lmax, abs(J[la, c]))
            if not (abs(J[ra, la]) > CONDENSE_TOL * rmax and abs(J[la, ra]) > CONDENSE_TOL * lmax):
                ok = False
                break
        if ok:
            for a in range(m):
                ra = 7 + a
                la = 7 + m + a
                p = J[ra, ra]
                q = J[ra, la]
                s = J[la, ra]
                for b in range(7):
                    v = J[b, la] / q
                    u = (J[b, ra] - v * p) / s
                    J[b, ra] = u
                    J[b, la] = v
                    for c in range(7):
                        J[b, c] -= u * J[la, c] + v * J[ra, c]
            if not lu_factor(J, 7, piv):
                return False
            piv[PIV_MODE] = -1
            return True
    piv[PIV_MODE] = 0  # full LU (when n = NY, lu_factor's own pivot index, >= 0)
    return lu_factor(J, n, piv)


@jit
def solve_local(J, piv, n, m, b, x):
    """Solve with the factors of :func:`factor_local`; b (the right-hand side) is overwritten."""
    if piv[PIV_MODE] >= 0:
        lu_solve(J, piv, n, b, x)
        return
    # x rows: S x = b_x - sum_a (u_a b_la + v_a b_ra); then each mechanism's (r_a, dlambda_a)
    for a in range(m):
        ra = 7 + a
        la = 7 + m + a
        bl = b[la]
        br = b[ra]
        for c in range(7):
            b[c] -= J[c, ra] * bl + J[c, la] * br
    lu_solve(J, piv, 7, b, x)
    for a in range(m):
        ra = 7 + a
        la = 7 + m + a
        el = b[la]
        dr = b[ra]
        for c in range(7):
            el -= J[la, c] * x[c]
            dr -= J[ra, c] * x[c]
        r = el / J[la, ra]
        x[ra] = r
        x[la] = (dr - J[ra, ra] * r) / J[ra, la]


@jit
def _merit(R, n):
    e2 = 0.0
    for a in range(n):
        e2 += R[a] * R[a]
    return e2


@jit
def _to_boundary(P, Ys, dY, m, idx, ps):
    """Largest step t <= 1 along dY that keeps 1 - FTB of each active plane's compression.

    A fraction-to-boundary rule (p_k < 0, and p < 0 with the isotropic mechanism, is where
    the criteria of docs/hujeux.md §2 are defined): the local Newton's step from Ys near
    p' = 0 would otherwise leave that domain, where :func:`eval_mech` fails. The traction
    mechanisms (linear rows) need no cut.
    """
    t = 1.0
    for a in range(m):
        k = idx[a]
        if k == 3:
            p0 = (Ys[0] + Ys[1] + Ys[2]) / 3.0 - P[PTRAC]
            dp = (dY[0] + dY[1] + dY[2]) * ps / 3.0
        else:
            i = (k + 1) % 3
            j = (k + 2) % 3
            p0 = 0.5 * (Ys[i] + Ys[j]) - P[PTRAC]
            dp = 0.5 * (dY[i] + dY[j]) * ps
        if p0 < 0.0 and dp > -FTB * p0:
            t = min(t, -FTB * p0 / dp)
    return t


@jit
def newton(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, dY, piv, MV, DPS, SC, Q, V, Ys):
    """Local Newton on the system of :func:`assemble`; J is left factorised at the solution.

    J holds the factors of :func:`factor_local` (solve with :func:`solve_local`).

    Unknowns in Y: stresses in Pa (the Jacobian's stress columns are per Pa scaled by
    |p_ref|: J[:, 0:6] is d R / d (sigma / |p_ref|)). Backtracking on |R|^2 (halvings; the
    full step when none decreases it). Ys (NY,) scratch. Returns the iteration count (> 0)
    or -1 on failure.
    """
    n = 7 + 2 * m + mt
    ps = abs(P[PREF])
    if not assemble(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, MV, DPS, SC, Q, V):
        return -1
    for it in range(MAXIT):
        err = 0.0
        for a in range(n):
            err = max(err, abs(R[a]))
        if not math.isfinite(err):
            return -1
        e2 = _merit(R, n)
        if not factor_local(J, n, m, mt, piv):
            return -1
        if err <= RTOL:
            return it + 1
        for a in range(n):
            Ys[a] = Y[a]
            R[a] = -R[a]
        solve_local(J, piv, n, m, R, dY)
        step = 1.0
        if ROBUST:
            step = _to_boundary(P, Ys, dY, m, idx, ps)
        accepted = False
        for _ls in range(8):
            for a in range(6):
                Y[a] = Ys[a] + step * dY[a] * ps
            for a in range(6, n):
                Y[a] = Ys[a] + step * dY[a]
            for a in range(m):  # radii stay below 1 (the hardening vanishes there)
                Y[7 + a] = min(Y[7 + a], 1.0 - 1e-12)
            if residual(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, MV, DPS, SC, Q, V):
                if _merit(R, n) < e2:
                    accepted = True
                    # the Jacobian only at the accepted point (from the same evaluation)
                    jacobian(P, st, Y, m, idx, mt, tidx, J, MV, DPS, SC, V)
                    break
            step *= 0.5
        if not accepted:  # no decrease along the Newton direction: take the full step
            step = 1.0
            if ROBUST:
                step = _to_boundary(P, Ys, dY, m, idx, ps)
            for a in range(6):
                Y[a] = Ys[a] + step * dY[a] * ps
            for a in range(6, n):
                Y[a] = Ys[a] + step * dY[a]
            for a in range(m):
                Y[7 + a] = min(Y[7 + a], 1.0 - 1e-12)
            if not assemble(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, MV, DPS, SC, Q, V):
                return -1
    return -1


@jit
def _reversed_by(st, ste, k):
    """Whether the explicit predictor's state ste reversed mechanism k of st (a new memory)."""
    if k == 3:
        if ste[MODE4] > 0.5 and st[MODE4] < 0.5:
            return True
        return ste[X4R] != st[X4R] or ste[S4] != st[S4]
    if ste[MODE + k] > 0.5 and st[MODE + k] < 0.5:
        return True
    for a in range(2):
        if ste[XIR + 2 * k + a] != st[XIR + 2 * k + a] or ste[NR + 2 * k + a] != st[NR + 2 * k + a]:
            return True
    return False


@jit
def predict_multipliers(P, st, sn6, de6, Y, m, idx, MV, DPS, SC, Q, V, A, piv):
    """Y[7+m : 7+2m] = dlambda of the predictor (sigma, eps_v^p, radii in Y) by least squares.

    The plastic strain of the predictor, d_eps - C(p)^-1 : (sigma - sigma_n), projected on
    the flows Psi_a at the predictor (normal equations, shear components weighted 2: the
    tensor inner product), clipped at 0. A (NY, NY) scratch (its leading m x m block).
    """
    K, G, _d = moduli6(P, Y)
    E = V[1]
    tr = (Y[0] - sn6[0]) + (Y[1] - sn6[1]) + (Y[2] - sn6[2])
    for a in range(3):
        E[a] = de6[a] - ((Y[a] - sn6[a]) - tr / 3.0) / (2.0 * G) - tr / (9.0 * K)
    for a in range(3, 6):
        E[a] = de6[a] - (Y[a] - sn6[a]) / (2.0 * G)
    for a in range(m):
        Y[7 + m + a] = 0.0
        if not eval_mech(P, st, idx[a], Y, Y[6], Y[7 + a], MV, DPS, SC, Q):
            return
    rhs = V[2]
    for a in range(m):
        rhs[a] = 0.0
        for c in range(6):
            w = 1.0 if c < 3 else 2.0
            rhs[a] += w * MV[idx[a], V_PS, c] * E[c]
        for b in range(m):
            A[a, b] = 0.0
            for c in range(6):
                w = 1.0 if c < 3 else 2.0
                A[a, b] += w * MV[idx[a], V_PS, c] * MV[idx[b], V_PS, c]
    if m == 0 or not lu_factor(A, m, piv):
        return
    out = V[3]
    lu_solve(A, piv, m, rhs, out)
    for a in range(m):
        Y[7 + m + a] = max(out[a], 0.0)


@jit
def active_mask(idx, m, tidx, mt):
    """Bit k set for every mechanism slot k of the active set (the decision record's form)."""
    mask = 0
    for a in range(m):
        mask |= 1 << idx[a]
    for t in range(mt):
        mask |= 1 << tidx[t]
    return mask


@jit
def _finish(P, sig6, st, Y, m, idx, mt, tidx, R, J, dY, piv, SC, WI, dse6, T, chain, frac):
    """Tangent chain and write-back of a converged backward-Euler step (J factorised at Y).

    WI[3, NM + k]: 2 marks a neutral isotropic mechanism (ACT = NEUTRAL), 3 a reversal left to
    the next step (ACT = 1), 4 a lagged reversal (ACT = PENDING, made at the end of the update:
    :func:`lagged_reversals`); a mechanism already PENDING from an earlier sub-step of the
    update stays so; the active mechanisms get ACT = 1, the others 0.
    """
    # the tangent from the converged, factorised J (rows scaled 1/|p_ref|, sigma columns
    # per |p_ref|): J dY = -dR/d d_eps d(d_eps) - dR/dZ_n dZ_n, with dR_sigma/d d_eps =
    # -C(p_{n+1}) and dR/dZ_n = -1 on the rows of sigma, eps_v^p and the active radii
    n = 7 + 2 * m + mt
    sc = 1.0 / abs(P[PREF])
    if chain:
        K1, G1, _d1 = moduli6(P, Y)
        for c in range(12):
            for a in range(n):
                R[a] = 0.0
            for a in range(6):
                dse6[a] = 0.0
                dY[a] = 0.0
            if c < 6:  # d R_sigma / d d_eps = -C(p_{n+1}); columns 6-11: sigma_start only
                dse6[c] = frac
                c6(K1, G1, dse6, dY, 0)
            for a in range(6):
                R[a] = (dY[a] + T[a, c]) * sc
            R[6] = T[6, c]
            for a in range(m):
                R[7 + a] = T[7 + current_radius_slot(st, idx[a]), c] * SC[idx[a], S_W]
            solve_local(J, piv, n, m, R, dY)
            for a in range(6):
                T[a, c] = dY[a] * abs(P[PREF])
            T[6, c] = dY[6]
            for a in range(m):
                T[7 + current_radius_slot(st, idx[a]), c] = dY[7 + a]
    # write back
    for a in range(6):
        sig6[a] = Y[a]
    st[EVP] = Y[6]
    drift = 0.0
    for k in range(4):
        w = WI[3, NM + k]
        if w == 2:
            st[ACT + k] = NEUTRAL
        elif w == 3:
            st[ACT + k] = 1.0
        elif w == 4 or st[ACT + k] < -0.5:
            st[ACT + k] = PENDING
        else:
            st[ACT + k] = 0.0
    for a in range(m):
        k = idx[a]
        st[current_radius_slot(st, k)] = Y[7 + a]
        st[ACT + k] = 1.0
        drift = max(drift, abs(SC[k, S_F]) / max(SC[k, S_SC], 1e-300))
    if mt > 0:
        st[TENS] = max(st[TENS], 0.5)
    st[DRIFT] = max(st[DRIFT], drift)
    # double memory and return to the monotonic mechanism (as the explicit kernel); lagged
    # returns (P[MONOLAG]): at the update's end only (:func:`lagged_returns`)
    if P[MONOLAG] < 0.5:
        restore_memory(st)


@jit
def implicit_step(P, sig6, st, de6, T, chain, frac, WS, WI, J, piv, MV, DPS, SC, Q, V, WT, pred,
                  ste, dec, use, s1, mem):  # fmt: skip
    """One backward-Euler step from (sig6, st) with the increment de6 (in place).

    Start-of-step decisions (return to the monotonic surface, reversals) use the elastic
    trial direction C(p_n) : d_eps; then the active-set loop around :func:`newton`. With
    ``chain`` the chained tangent T (NZ, 6) (d Z_n / d d_eps_total, Z = sigma, eps_v^p,
    radii) is propagated: on return T[0:6] = d sigma / d d_eps_total, where this step's
    increment is ``frac`` times the total.
    With ``pred`` the explicit kernel's end state of the same step (stress in ``WS[10, 0:6]``,
    state ``ste``) is the predictor: the mechanisms it reversed are reversed at sigma_n before
    the solve, the mechanisms plastic in its last sub-step are the first active set, and its
    stress, eps_v^p, radii and least-squares multipliers are the Newton start. The converged
    backward-Euler solution and its checks (dlambda >= 0, f <= 0 of the inactive mechanisms,
    reversal of an unloaded one) stay the decision, as without a predictor.
    WS (11, NY) float scratch, WI (4, NY) int scratch, WT explicit-kernel (16, 3, 3) scratch.
    dec (ND,): the point's decision record, s1 this sub-step's 1-based index. Without ``use``
    the discrete decisions of this sub-step (reversals, returns to monotonic) are taken as
    above and recorded in dec; with ``use`` they are replayed from dec instead (applied at the
    start, none taken), so the update is a smooth function of d_eps for fixed decisions; a
    mechanism that would reverse then stays marked plastic (ACT = 1), so the next step, from
    its own start state, reverses it.
    Returns (total Newton iterations, ok).
    """
    Y, R, dY, sn6, Ytr, dse6 = WS[0], WS[1], WS[2], WS[3], WS[4], WS[5]
    idx, tidx, cand, Wf = WI[0], WI[1], WI[2], WI[3]
    lag = 1 if P[REVLAG] > 0.5 else 0
    lagm = P[MONOLAG] > 0.5  # returns to monotonic at the update's end (lagged_returns)
    Yw, Wr, Wl = WS[7], WS[8], WS[9]
    warm = False
    for a in range(6):
        sn6[a] = sig6[a]
    evpn = st[EVP]
    pcn = P[PCO] * math.exp(-P[BETA] * evpn)
    Kn, Gn, _d = moduli6(P, sn6)
    # tensor views for the explicit kernel's helpers
    sig_t = WT[14]
    dse_t = WT[15]
    for a in range(6):
        sig_t[V_I[a], V_J[a]] = sn6[a]
        sig_t[V_J[a], V_I[a]] = sn6[a]
    c6(Kn, Gn, de6, dse6, 0)
    for a in range(6):
        dse_t[V_I[a], V_J[a]] = dse6[a]
        dse_t[V_J[a], V_I[a]] = dse6[a]
    Nm = WT[0:1]
    PSI = WT[1:2]
    # 1. a cyclic mechanism on its monotonic surface that loads it returns to monotonic
    for k in range(4):
        cyc = st[MODE4] > 0.5 if k == 3 else st[MODE + k] > 0.5
        if use:  # replayed (those taken after a solve, step 4, after the reversals)
            if cyc and dec[D_MONO + k] == s1:
                if k == 3:
                    st[MODE4] = 0.0
                else:
                    st[MODE + k] = 0.0
                    st[HASP + k] = 0.0
            continue
        if cyc and not lagm:
            fm, sm, okm = mono_value(P, sig_t, st, k, pcn)
            if okm and fm > -1e-6 * sm:
                mechanism(P, sig_t, st, k, pcn, True, Nm, PSI, 0)
                if _E.ddot32(Nm, 0, dse_t) > 0.0:
                    if k == 3:
                        st[MODE4] = 0.0
                    else:
                        st[MODE + k] = 0.0
                        st[HASP + k] = 0.0
                    dec[D_MONO + k] = s1
    # 2. reversals are decided in the active-set loop below: a mechanism plastic in the last
    # step that ends this step elastic on its current surface unloaded; its cyclic surface,
    # pinned at sigma_n (the start of the step), joins the candidates of the same step
    sn_t = WT[13]
    for a in range(3):
        for b in range(3):
            sn_t[a, b] = sig_t[a, b]
    for k in range(4):
        WI[3, NM + k] = 0  # reversed in this step
    for k in range(NM):
        Wf[k] = 0
    # the explicit predictor's reversals (pinned at sigma_n), or the recorded ones
    for k in range(4):
        if use:
            revk = dec[D_REV + k] == s1
        else:
            # lagged: no reversal within the update (the predictor only gives the start)
            revk = pred and lag == 0 and st[ACT + k] > 0.25 and _reversed_by(st, ste, k)
        if revk:
            reverse(P, st, k, sn_t, pcn)
            if s1 == 1:  # the memory pinned at sigma_n: recorded, or replayed as recorded
                if use:
                    memory_in(st, k, mem)
                else:
                    memory_out(st, k, mem)
            WI[3, NM + k] = 1
            dec[D_REV + k] = s1
            if chain:  # the new cyclic radius is a constant
                slot = R4C if k == 3 else RC + k
                for c in range(12):
                    T[7 + slot, c] = 0.0
        if use and dec[D_MONO + k] == -s1:
            if k == 3:
                st[MODE4] = 0.0
            else:
                st[MODE + k] = 0.0
                st[HASP + k] = 0.0
    if pred:
        # the explicit predictor's active set and end state: the Newton start
        Yp = WS[10]
        m = 0
        for k in range(4):
            if ste[ACT + k] > 0.75:
                idx[m] = k
                m += 1
        for a in range(6):
            Yw[a] = Yp[a]
        Yw[6] = ste[EVP]
        for a in range(m):
            slot = current_radius_slot(st, idx[a])
            Yw[7 + a] = max(ste[slot], st[slot])  # radii only grow
        predict_multipliers(P, st, sn6, de6, Yw, m, idx, MV, DPS, SC, Q, V, J, piv)
        for a in range(m):
            k = idx[a]
            Wf[k] = 1
            Wr[k] = Yw[7 + a]
            Wl[k] = Yw[7 + m + a]
        # a mechanism the predictor ends outside of (its last sub-step elastic, or a first-order
        # miss) joins the first set at its start radius and dlambda = 0: one solve less
        for k in range(4):
            if Wf[k] == 0:
                r = st[current_radius_slot(st, k)]
                if eval_mech(P, st, k, Yw, Yw[6], r, MV, DPS, SC, Q):
                    if SC[k, S_F] > FTOL * SC[k, S_SC]:
                        Wf[k] = 1
                        Wr[k] = r
                        Wl[k] = 0.0
        # ROBUST: traction mechanisms of the planes the predictor ends beyond their cap
        for k in range(4, NM):
            if ROBUST:
                eval_mech(P, st, k, Yw, Yw[6], 0.0, MV, DPS, SC, Q)
                if SC[k, S_F] > 0.0:
                    Wf[k] = 1
                    Wl[k] = 0.0
        warm = True
    its = 0
    settled = False
    m = 0
    mt = 0
    for _mode_pass in range(4):
        if warm:
            # the last converged (or the predicted) active set and solution are the start
            for k in range(NM):
                cand[k] = 1 if Wf[k] == 1 else 0
        else:
            # 3. elastic trial (implicit p): m = 0; its violated criteria are the candidates
            for a in range(6):
                Ytr[a] = sn6[a] + dse6[a]
            Ytr[6] = evpn
            for a in range(7):
                Y[a] = Ytr[a]
            nit = newton(P, st, sn6, evpn, de6, Y, 0, idx, 0, tidx, R, J, dY, piv, MV, DPS, SC,
                         Q, V, WS[6])  # fmt: skip
            if nit < 0:
                return its, False
            its += nit
            for a in range(7):
                Ytr[a] = Y[a]
            for k in range(NM):
                cand[k] = 0
                r = 0.0 if k >= 4 else st[current_radius_slot(st, k)]
                if eval_mech(P, st, k, Ytr, evpn, r, MV, DPS, SC, Q):
                    if SC[k, S_F] > FTOL * SC[k, S_SC]:
                        cand[k] = 1
        m = 0
        mt = 0
        done = False
        for _pass in range(16):
            m = 0
            mt = 0
            for k in range(4):
                if cand[k] == 1:
                    idx[m] = k
                    m += 1
            for k in range(4, NM):
                if cand[k] == 1:
                    tidx[mt] = k
                    mt += 1
            # warm start from the last converged set (the root does not depend on it)
            for a in range(7):
                Y[a] = Yw[a] if warm else Ytr[a]
            if not warm and mt > 0:
                # a trial in tension: start on the segment sigma_n -> trial where every plane
                # keeps a tenth of its start compression (the criteria need p_k < 0)
                tt = 1.0
                for kk in range(3):
                    i = (kk + 1) % 3
                    j = (kk + 2) % 3
                    p0 = 0.5 * (sn6[i] + sn6[j]) - P[PTRAC]
                    p1 = 0.5 * (Ytr[i] + Ytr[j]) - P[PTRAC]
                    if p1 > 0.1 * p0 and p0 < 0.0:
                        tt = min(tt, 0.9 * p0 / (p0 - p1))
                for a in range(6):
                    Y[a] = sn6[a] + tt * (Ytr[a] - sn6[a])
            for a in range(m):
                k = idx[a]
                Y[7 + a] = Wr[k] if (warm and Wf[k] == 1) else st[current_radius_slot(st, k)]
                Y[7 + m + a] = Wl[k] if (warm and Wf[k] == 1) else 0.0
            for t in range(mt):
                k = tidx[t]
                Y[7 + 2 * m + t] = Wl[k] if (warm and Wf[k] == 1) else 0.0
            nit = newton(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, dY, piv, MV, DPS,
                         SC, Q, V, WS[6])  # fmt: skip
            if nit < 0:
                return its, False
            its += nit
            warm = True
            for a in range(7):
                Yw[a] = Y[a]
            for k in range(NM):
                Wf[k] = 0
            for a in range(m):
                Wf[idx[a]] = 1
                Wr[idx[a]] = Y[7 + a]
                Wl[idx[a]] = Y[7 + m + a]
            for t in range(mt):
                Wf[tidx[t]] = 1
                Wl[tidx[t]] = Y[7 + 2 * m + t]
            # drop the most negative multiplier
            worst = 0.0
            wk = -1
            for a in range(m):
                if Y[7 + m + a] < worst:
                    worst = Y[7 + m + a]
                    wk = idx[a]
            for t in range(mt):
                if Y[7 + 2 * m + t] < worst:
                    worst = Y[7 + 2 * m + t]
                    wk = tidx[t]
            if wk >= 0:
                cand[wk] = 2  # dropped: not re-added in this step
                continue
            # add a violated inactive mechanism
            added = False
            for k in range(NM):
                if cand[k] != 1:
                    r = 0.0 if k >= 4 else st[current_radius_slot(st, k)]
                    if eval_mech(P, st, k, Y, Y[6], r, MV, DPS, SC, Q):
                        if SC[k, S_F] > FTOL * SC[k, S_SC]:
                            cand[k] = 1
                            added = True
            if added:
                continue
            # unloading of a mechanism plastic in the last step: reversal (§5), re-solve
            rev = False
            for k in range(4):
                if st[ACT + k] > 0.25 and cand[k] != 1 and WI[3, NM + k] == 0:
                    if k == 3 and not _iso_reversed_at(P, st, sn_t, pcn, Y, WT[12]):
                        # neutral (e.g. undrained and elastic): neither plastic nor reversed
                        WI[3, NM + 3] = 2
                        continue
                    if lag:  # lagged: elastic unloading now, the reversal at the update's end
                        WI[3, NM + k] = 4
                        continue
                    if use:  # decisions replayed: the reversal is left to the next step
                        WI[3, NM + k] = 3
                        dec[D_BAD] |= B_REV
                        continue
                    reverse(P, st, k, sn_t, pcn)
                    if s1 == 1:
                        memory_out(st, k, mem)
                    WI[3, NM + k] = 1
                    dec[D_REV + k] = s1
                    Wf[k] = 0
                    cand[k] = 0
                    rev = True
                    if chain:  # the new cyclic radius is a constant
                        slot = R4C if k == 3 else RC + k
                        for c in range(12):
                            T[7 + slot, c] = 0.0
            if rev:
                r_any = False
                for k in range(4):
                    if WI[3, NM + k] == 1 and cand[k] == 0:
                        r = st[current_radius_slot(st, k)]
                        if eval_mech(P, st, k, Y, Y[6], r, MV, DPS, SC, Q):
                            if SC[k, S_F] > FTOL * SC[k, S_SC]:
                                cand[k] = 1
                                r_any = True
                if r_any:
                    continue
            done = True
            break
        if not done:
            return its, False
        # 4. cyclic mechanisms whose end stress is outside the monotonic surface
        switched = False
        pce = P[PCO] * math.exp(-P[BETA] * Y[6])
        for a in range(6):
            sig_t[V_I[a], V_J[a]] = Y[a]
            sig_t[V_J[a], V_I[a]] = Y[a]
        for k in range(4):
            cyc = st[MODE4] > 0.5 if k == 3 else st[MODE + k] > 0.5
            if cyc and not use and not lagm:
                fm, sm, okm = mono_value(P, sig_t, st, k, pce)
                # isotropic: 1e-7 on |p|/(d|p_c|) - r_4 (code_aster tole1, as the explicit kernel)
                if okm and fm > (1e-7 if k == 3 else FTOL) * sm:
                    if k == 3:
                        st[MODE4] = 0.0
                    else:
                        st[MODE + k] = 0.0
                        st[HASP + k] = 0.0
                    dec[D_MONO + k] = -s1  # after the solve: replayed after the reversals
                    Wr[k] = st[current_radius_slot(st, k)]  # same multiplier, monotonic radius
                    switched = True
        if not switched:
            settled = True
            break
    if not settled:
        return its, False
    if not use and s1 <= NACT:  # the active set of this sub-step, replayed by later iterates
        dec[D_ACT + s1 - 1] = active_mask(idx, m, tidx, mt)
    _finish(P, sig6, st, Y, m, idx, mt, tidx, R, J, dY, piv, SC, WI, dse6, T, chain, frac)
    return its, True


@jit
def memory_out(st, k, mem):
    """Copy into mem the start-stress-dependent slots :func:`reverse` wrote for mechanism k."""
    if k == 3:
        mem[MEM_ISO] = st[X4R]
        return
    mem[MEM_K * k] = st[RM + k]
    for a in range(2):
        mem[MEM_K * k + 1 + a] = st[XIR + 2 * k + a]
        mem[MEM_K * k + 3 + a] = st[NR + 2 * k + a]


@jit
def memory_in(st, k, mem):
    """The recorded reversal memory of mechanism k back into st (:func:`memory_out`)."""
    if k == 3:
        st[X4R] = mem[MEM_ISO]
        return
    st[RM + k] = mem[MEM_K * k]
    for a in range(2):
        st[XIR + 2 * k + a] = mem[MEM_K * k + 1 + a]
        st[NR + 2 * k + a] = mem[MEM_K * k + 3 + a]


@jit
def _to_mono(st, k):
    """Switch mechanism k from its cyclic surface back to the monotonic one (§5)."""
    if k == 3:
        st[MODE4] = 0.0
    else:
        st[MODE + k] = 0.0
        st[HASP + k] = 0.0


@jit
def replay_step(P, sig6, st, de6, T, frac, WS, WI, J, piv, MV, DPS, SC, Q, V, WT, pred, ste,
                dec, s_rec, first, mem):  # fmt: skip
    """One backward-Euler step with every discrete decision frozen at the record (in place).

    The decisions of the recorded sub-step ``s_rec`` (1-based) of ``dec``: at its ``first``
    step the returns to monotonic at the start and after the solve and the reversals (pinned
    at this step's start stress), then one local Newton on the recorded active set (no
    active-set loop): for fixed decisions the update is a smooth function of d_eps, and its
    tangent (:func:`_finish`) is the derivative of that map. Newton start: the elastic trial
    (sigma_n + C(p_n) : d_eps, radii r_n, dlambda = 0) or, with ``pred``, the explicit
    kernel's update of the step (``WS[10]``, ``ste``) as in :func:`implicit_step`.
    Then the checks the deciding integration would make at the end state (B_* flags):
    dlambda >= 0 of the active mechanisms, f <= FTOL of the inactive ones, an unloaded
    mechanism plastic before is reversed (isotropic: or neutral), a cyclic mechanism inside
    its monotonic surface, the return to monotonic at the start as the increment's direction
    says. A reversal the record lacks is left to the next step (ACT = 1), as in
    :func:`implicit_step`. Returns (Newton iterations, ok, flags).
    """
    Y, R, dY, sn6, dse6 = WS[0], WS[1], WS[2], WS[3], WS[5]
    idx, tidx = WI[0], WI[1]
    for a in range(6):
        sn6[a] = sig6[a]
    evpn = st[EVP]
    pcn = P[PCO] * math.exp(-P[BETA] * evpn)
    Kn, Gn, _d = moduli6(P, sn6)
    sig_t = WT[14]
    dse_t = WT[15]
    sn_t = WT[13]
    for a in range(6):
        sig_t[V_I[a], V_J[a]] = sn6[a]
        sig_t[V_J[a], V_I[a]] = sn6[a]
        sn_t[V_I[a], V_J[a]] = sn6[a]
        sn_t[V_J[a], V_I[a]] = sn6[a]
    c6(Kn, Gn, de6, dse6, 0)
    for a in range(6):
        dse_t[V_I[a], V_J[a]] = dse6[a]
        dse_t[V_J[a], V_I[a]] = dse6[a]
    bad = 0
    for k in range(4):
        WI[3, NM + k] = 0
    if first:
        Nm = WT[0:1]
        PSI = WT[1:2]
        for k in range(4):
            cyc = st[MODE4] > 0.5 if k == 3 else st[MODE + k] > 0.5
            want = False
            if cyc and P[MONOLAG] < 0.5:  # the start-of-step test of implicit_step (step 1)
                fm, sm, okm = mono_value(P, sig_t, st, k, pcn)
                if okm and fm > -1e-6 * sm:
                    mechanism(P, sig_t, st, k, pcn, True, Nm, PSI, 0)
                    want = _E.ddot32(Nm, 0, dse_t) > 0.0
            rec = cyc and dec[D_MONO + k] == s_rec
            if want != rec:
                bad |= B_MONO
            if rec:
                _to_mono(st, k)
        for k in range(4):
            if dec[D_REV + k] == s_rec:
                reverse(P, st, k, sn_t, pcn)
                if s_rec == 1:  # the memory as recorded: it does not follow the start stress
                    memory_in(st, k, mem)
                WI[3, NM + k] = 1
                slot = R4C if k == 3 else RC + k
                for c in range(12):  # the new cyclic radius is a constant
                    T[7 + slot, c] = 0.0
            if dec[D_MONO + k] == -s_rec:
                _to_mono(st, k)
    mask = dec[D_ACT + s_rec - 1]
    m = 0
    mt = 0
    for k in range(4):
        if (mask >> k) & 1:
            idx[m] = k
            m += 1
    for k in range(4, NM):
        if (mask >> k) & 1:
            tidx[mt] = k
            mt += 1
    if pred:
        Yp = WS[10]
        for a in range(6):
            Y[a] = Yp[a]
        Y[6] = ste[EVP]
        for a in range(m):
            slot = current_radius_slot(st, idx[a])
            Y[7 + a] = max(ste[slot], st[slot])
        predict_multipliers(P, st, sn6, de6, Y, m, idx, MV, DPS, SC, Q, V, J, piv)
    else:
        # the trial with p+ at the start modulus; a trial in tension starts on the segment
        # sigma_n -> trial where every plane keeps a tenth of its start compression
        tt = 1.0
        if mt > 0:
            for kk in range(3):
                i = (kk + 1) % 3
                j = (kk + 2) % 3
                p0 = 0.5 * (sn6[i] + sn6[j]) - P[PTRAC]
                p1 = p0 + 0.5 * (dse6[i] + dse6[j])
                if p1 > 0.1 * p0 and p0 < 0.0:
                    tt = min(tt, 0.9 * p0 / (p0 - p1))
        for a in range(6):
            Y[a] = sn6[a] + tt * dse6[a]
        Y[6] = evpn
        for a in range(m):
            Y[7 + a] = st[current_radius_slot(st, idx[a])]
            Y[7 + m + a] = 0.0
    for t in range(mt):
        Y[7 + 2 * m + t] = 0.0
    nit = newton(P, st, sn6, evpn, de6, Y, m, idx, mt, tidx, R, J, dY, piv, MV, DPS, SC, Q, V,
                 WS[6])  # fmt: skip
    if nit < 0:
        return 0, False, bad
    # the deciding integration's checks at the end state
    dtol = 0.0
    for a in range(6):
        dtol = max(dtol, abs(de6[a]))
    dtol *= 1e-8
    for a in range(m + mt):
        if Y[7 + m + a] < -dtol:
            bad |= B_DLAM
    for k in range(NM):
        if not (mask >> k) & 1:
            r = 0.0 if k >= 4 else st[current_radius_slot(st, k)]
            if eval_mech(P, st, k, Y, Y[6], r, MV, DPS, SC, Q):
                if SC[k, S_F] > FTOL * SC[k, S_SC]:
                    bad |= B_VIOL
    for k in range(4):
        if st[ACT + k] > 0.25 and not (mask >> k) & 1 and WI[3, NM + k] == 0:
            if k == 3 and not _iso_reversed_at(P, st, sn_t, pcn, Y, WT[12]):
                WI[3, NM + 3] = 2  # neutral
            elif P[REVLAG] > 0.5:
                WI[3, NM + k] = 4  # lagged: reversed at the update's end, not a decision here
            else:
                WI[3, NM + k] = 3  # left to the next step
                bad |= B_REV
    pce = P[PCO] * math.exp(-P[BETA] * Y[6])
    for a in range(6):
        sig_t[V_I[a], V_J[a]] = Y[a]
        sig_t[V_J[a], V_I[a]] = Y[a]
    for k in range(4):
        cyc = st[MODE4] > 0.5 if k == 3 else st[MODE + k] > 0.5
        if cyc and P[MONOLAG] < 0.5:  # lagged: the update's end switches it, no decision
            fm, sm, okm = mono_value(P, sig_t, st, k, pce)
            if okm and fm > (1e-7 if k == 3 else FTOL) * sm:
                bad |= B_CYC
    _finish(P, sig6, st, Y, m, idx, mt, tidx, R, J, dY, piv, SC, WI, dse6, T, True, frac)
    return nit, True, bad


@jit
def accuracy_substeps(P, s6, st, de6, dse6):
    """Equal sub-steps for accuracy (code_aster ``hujdp``): ceil(ratio / SUBTOL_IMPLICIT).

    ratio = max(|dp| / |p|, |dp| / (d |p_c|), |dq_k| / (sin phi |p_k| F_k)) of the elastic
    trial C(p_n) : d_eps: the change of the mean stress and of each plane's mobilisation
    that one backward-Euler step would have to take (its error is first order in them).
    dse6 (6,) scratch.
    """
    K, G, _d = moduli6(P, s6)
    c6(K, G, de6, dse6, 0)
    p = (s6[0] + s6[1] + s6[2]) / 3.0 - P[PTRAC]
    dp = abs(dse6[0] + dse6[1] + dse6[2]) / 3.0
    pc = P[PCO] * math.exp(-P[BETA] * st[EVP])
    ratio = dp / max(abs(p), 1e-3 * abs(P[PREF]))
    ratio = max(ratio, dp / (P[D_] * abs(pc)))
    for k in range(3):
        i = (k + 1) % 3
        j = (k + 2) % 3
        pk = 0.5 * (s6[i] + s6[j]) - P[PTRAC]
        if pk < 0.0:
            F = 1.0 - P[B_] * math.log(pk / pc)
            S = -P[SPHI] * pk * F
            if S > 0.0:
                d1 = 0.5 * (dse6[i] - dse6[j])
                d2 = dse6[3 + k]
                ratio = max(ratio, math.sqrt(d1 * d1 + d2 * d2) / S)
    return int(min(max(1.0, math.ceil(ratio / SUBTOL_IMPLICIT)), MAXSPLIT))


@jit
def elastic_tangent6(P, s6, T):
    """T[0:6] = C(p) at the stress s6 (d sigma / d d_eps of a frozen-moduli step)."""
    K, G, _d = moduli6(P, s6)
    lam = K - 2.0 * G / 3.0
    for a in range(6):
        for c in range(6):
            T[a, c] = 0.0
    for a in range(3):
        for c in range(3):
            T[a, c] = lam
        T[a, a] += 2.0 * G
    for a in range(3, 6):
        T[a, a] = 2.0 * G


@jit
def identity_sensitivity(T):
    """T[0:6, 6:12] = identity (d sigma / d sigma_start of an elastic frozen-moduli step)."""
    for a in range(6):
        for c in range(6):
            T[a, 6 + c] = 1.0 if a == c else 0.0


@jit
def tangent_out(T, D):
    """D (3, 3, 3, 3) from T[0:6] = d sigma6 / d eps6 (tensor shear: D_ijkl = T / 2, k != l)."""
    for i in range(3):
        for j in range(3):
            a = i if i == j else 6 - i - j
            for k in range(3):
                for q in range(3):
                    if k == q:
                        D[i, j, k, q] = T[a, k]
                    else:
                        D[i, j, k, q] = 0.5 * T[a, 6 - k - q]


@jit
def _start_substeps(sig_n, st_n, de6, ns, st, s6, ds6, T):
    """Reset a point's sub-stepping: state and stress at the start, d_eps / ns, T = [0 | I]."""
    for a in range(NS):
        st[a] = st_n[a]
    st[TENS] = 0.0
    st[DRIFT] = 0.0
    for a in range(6):
        s6[a] = sig_n[V_I[a], V_J[a]]
        ds6[a] = de6[a] / ns
    for a in range(NZ):
        for c in range(12):
            T[a, c] = 0.0
    for a in range(6):
        T[a, 6 + a] = 1.0  # d sigma_0 / d sigma_start


@jit
def _predict(P, s6, st, ds6, WS, WT, WV, WB, EWI, A, de, sb, stb, WC, ds, XS, XD, SE, STE, DE):
    """The explicit kernel's sub-stepped update of one step (stress -> WS[10], state -> STE).

    Returns whether it is a usable predictor: it covered the step and the tension cut-off
    did not reset it.
    """
    for a in range(6):
        XS[V_I[a], V_J[a]] = s6[a]
        XS[V_J[a], V_I[a]] = s6[a]
        XD[V_I[a], V_J[a]] = ds6[a]
        XD[V_J[a], V_I[a]] = ds6[a]
    explicit_point(P, XS, st, XD, SE, STE, DE, 0, WT, WV, WB, EWI, A, de, sb, stb, WC, ds)
    for a in range(6):
        WS[10, a] = SE[V_I[a], V_J[a]]
    return STE[NSUB] > 0 and STE[TENS] < 0.75


@jit
def _replay(P, sig_n, st_n, de6, st, s6, ds6, T, WS, WI, J, piv, MV, DPS, SC, Q, V, WT, WV, WB,
            EWI, A, de, sb, stb, WC, ds, XS, XD, SE, STE, DE, dec, mult, usep, mem):  # fmt: skip
    """The recorded decisions of ``dec`` replayed over ``mult`` x the recorded sub-steps.

    Each recorded sub-step is split into ``mult`` equal ones with its decisions (applied at
    the first) and its active set (:func:`replay_step`); ``usep``: started from the explicit
    predictor. Returns (Newton iterations, ok, consistency flags).
    """
    ns = dec[D_NS] * mult
    _start_substeps(sig_n, st_n, de6, ns, st, s6, ds6, T)
    total = 0
    bad = 0
    for s in range(ns):
        pred = False
        if usep:
            pred = _predict(P, s6, st, ds6, WS, WT, WV, WB, EWI, A, de, sb, stb, WC, ds, XS, XD,
                            SE, STE, DE)  # fmt: skip
        its, ok, b = replay_step(P, s6, st, ds6, T, 1.0 / ns, WS, WI, J, piv, MV, DPS, SC, Q, V,
                                 WT, pred, STE, dec, s // mult + 1, s % mult == 0,
                                 mem)  # fmt: skip
        total += its
        bad |= b
        if not ok:
            return total, False, bad
    return total, True, bad


@jit
def trial_elastic(P, s6, st, de6, Ytr, dse6, MV, DPS, SC, Q):
    """Whether the explicit trial sigma_n + C(p_n) : d_eps violates no mechanism (f <= FTOL).

    Then the step needs no explicit predictor (:func:`_decide`): :func:`implicit_step` starts
    from its own (implicit) elastic trial and takes the same decisions (a violated criterion
    there still runs the active-set loop). Ytr, dse6 (NY,) scratch.
    """
    K, G, _d = moduli6(P, s6)
    c6(K, G, de6, dse6, 0)
    for a in range(6):
        Ytr[a] = s6[a] + dse6[a]
    for k in range(NM):
        r = 0.0 if k >= 4 else st[current_radius_slot(st, k)]
        if eval_mech(P, st, k, Ytr, st[EVP], r, MV, DPS, SC, Q):
            if SC[k, S_F] > FTOL * SC[k, S_SC]:
                return False
        elif k < 4:  # a plane in tension: the predictor's cut-off handles it
            return False
    return True


@jit
def _decide(P, sig_n, st_n, de6, st, s6, ds6, T, WS, WI, J, piv, MV, DPS, SC, Q, V, WT, WV, WB,
            EWI, A, de, sb, stb, WC, ds, XS, XD, SE, STE, DE, dec, use, ns0, mem):  # fmt: skip
    """Sub-stepped backward Euler that takes (or, with ``use``, replays) the decisions.

    :func:`implicit_step` per sub-step, each started from the explicit predictor; on failure
    the sub-step count doubles, up to 2 MAXSPLIT (a failed replay decides anew first).
    Returns (Newton iterations, ok, sub-steps, whether the replay held).
    """
    ns = dec[D_NS] if use else ns0
    total = 0
    ok = False
    while 0 < ns <= 2 * MAXSPLIT:
        if not use:
            for a in range(D_NSS):  # the step's sub-step count (D_NSS) stays
                dec[a] = 0
        _start_substeps(sig_n, st_n, de6, ns, st, s6, ds6, T)
        ok = True
        for _s in range(ns):
            pred = False
            if not trial_elastic(P, s6, st, ds6, WS[4], WS[5], MV, DPS, SC, Q):
                pred = _predict(P, s6, st, ds6, WS, WT, WV, WB, EWI, A, de, sb, stb, WC, ds, XS,
                                XD, SE, STE, DE)  # fmt: skip
            if pred and ROBUST:  # the sub-step's start, for a retry from the elastic trial
                for a in range(NS):
                    stb[a] = st[a]
                for a in range(6):
                    XS[a // 3, a % 3] = s6[a]
                for a in range(8):
                    EWI[a // 4, a % 4] = dec[D_REV + a]
            its, ok = implicit_step(P, s6, st, ds6, T, True, 1.0 / ns, WS, WI, J, piv, MV, DPS,
                                    SC, Q, V, WT, pred, STE, dec, use, _s + 1, mem)  # fmt: skip
            total += its
            if not ok and pred and ROBUST:
                for a in range(NS):
                    st[a] = stb[a]
                for a in range(6):
                    s6[a] = XS[a // 3, a % 3]
                for a in range(8):
                    dec[D_REV + a] = EWI[a // 4, a % 4]
                its, ok = implicit_step(P, s6, st, ds6, T, True, 1.0 / ns, WS, WI, J, piv, MV,
                                        DPS, SC, Q, V, WT, False, STE, dec, use, _s + 1,
                                        mem)  # fmt: skip
                total += its
            if not ok:
                break
        if ok:
            break
        if use:  # the replayed decisions do not fit this increment: take them anew
            use = False
            ns = ns0
            continue
        ns *= 2
    return total, ok, ns, use


@jit
def lagged_reversals(P, sig, st):
    """Lagged reversals: every PENDING mechanism reversed at the update's end stress sig (§5).

    ``Hujeux(reversal="lagged")`` (P[REVLAG] = 1): within an update a plastic mechanism that
    unloads only leaves the active set (ACT = PENDING, :func:`_finish`); its cyclic surface
    is opened here, after the stress of the update is computed, at that end stress (the next
    step's start stress before its rotation). The stress and tangent of the update do not
    depend on it, so the global residual of a step has no reversal jumps, and the memory is a
    function of the committed state only; the reversal point is one step's elastic unloading
    past the "now" policy's (first order in dt). sig (3, 3) tensor.
    """
    pc = P[PCO] * math.exp(-P[BETA] * st[EVP])
    for k in range(4):
        if st[ACT + k] < -0.5:
            reverse(P, st, k, sig, pc)
            st[ACT + k] = 0.0


@jit
def lagged_returns(P, sig, st):
    """Lagged returns to monotonic: made at the update's end stress sig, for the next step (§5).

    ``Hujeux(returns="lagged")`` (P[MONOLAG] = 1): within an update a cyclic mechanism stays
    cyclic (no return from the trial direction at the start, none after a solve, no double
    memory restore in :func:`_finish`), so the update's stress and tangent do not depend on
    these decisions. Here, after them: the double memory (:func:`restore_memory`: a cyclic
    surface grown back to the previous one restores its reversal point; r^c >= r_k returns to
    monotonic), and a cyclic mechanism whose end stress lies outside its monotonic surface
    returns to it with the monotonic radius raised to the end stress's mobilisation (r_k =
    q_k / (sin phi |p_k| F_k), r_4 = |p| / (d |p_c|), capped below 1), so the committed
    state is admissible. The return is one step late at most (first order in dt, as
    :func:`lagged_reversals`). sig (3, 3) tensor.
    """
    restore_memory(st)
    pc = P[PCO] * math.exp(-P[BETA] * st[EVP])
    for k in range(4):
        cyc = st[MODE4] > 0.5 if k == 3 else st[MODE + k] > 0.5
        if not cyc:
            continue
        fm, sm, okm = mono_value(P, sig, st, k, pc)
        if okm and fm > (1e-7 if k == 3 else FTOL) * sm:
            slot = R4 if k == 3 else RM + k
            st[slot] = min(st[slot] + fm / sm, 1.0 - 1e-12)
            _to_mono(st, k)


@jit
def update_point(P, sig_n, st_n, deps, sig, st, D, tangent_mode, WS, WI, J, piv, MV, DPS, SC,
                 Q, V, WT, T, s6, de6, ds6, WV, WB, EWI, A, de, sb, stb, WC, ds, XS, XD, SE, STE,
                 DE, DS, dec, frz, decw, mem, memw):  # fmt: skip
    """Implicit Hujeux update at one point (outputs in place); returns Newton iterations.

    Deciding (no valid record, or ``frz`` off): :func:`accuracy_substeps` equal
    backward-Euler sub-steps, each started from the explicit kernel's update of that sub-step
    (:func:`implicit_step`), with the chained tangent; on failure the count doubles, up to
    2 MAXSPLIT; beyond, the explicit kernel. The decisions taken are recorded in dec (ND,):
    sub-step count, explicit fallback, reversals, returns to monotonic, the active set of
    each sub-step.

    Replaying (``frz`` and a valid record of <= NACT sub-steps): every decision frozen
    (:func:`replay_step`), so the update is a smooth function of d_eps and D its exact
    derivative; dec[D_BAD] gets the consistency flags (B_*) of the end state. If the replay's
    local Newton fails it is retried from the explicit predictor, then with 2, 4, 8 sub-steps
    per recorded one (same decisions); only then is the update decided anew for this call
    (into the scratch record decw; dec is kept, flagged B_FAIL). A record of more sub-steps
    replays its sub-step count, reversals and returns to monotonic only (the active set is
    found again; :func:`implicit_step` with ``use``).

    deps is symmetrised here. XS, XD, SE (3, 3), STE (NS,), DE (3, 3, 3, 3): the predictor's
    input and output scratch. DS (3, 3, 3, 3) output: d sigma / d sigma_start at fixed d_eps
    (the identity for the explicit fallback and for ``tangent_mode`` 0, zero after the
    tension reset).
    """
    for a in range(6):
        de6[a] = 0.5 * (deps[V_I[a], V_J[a]] + deps[V_J[a], V_I[a]])
    for a in range(6):
        s6[a] = sig_n[V_I[a], V_J[a]]
    ns0 = accuracy_substeps(P, s6, st_n, de6, ds6)
    if dec[D_NSS] > 0:  # the step's count, taken by its first update
        ns0 = dec[D_NSS]
    elif dec[D_NSS] == 0:
        dec[D_NSS] = ns0
    total = 0
    ok = False
    ns = 0
    # frz: 0 decide, 1 (True) replay every decision, 2 replay all but the active sets
    replay = frz == 1 and dec[D_OK] == 1 and 0 < dec[D_NS] <= NACT
    if replay:
        for attempt in range(5):
            mult = 1 if attempt < 2 else 1 << (attempt - 1)
            its, ok, bad = _replay(P, sig_n, st_n, de6, st, s6, ds6, T, WS, WI, J, piv, MV, DPS,
                                   SC, Q, V, WT, WV, WB, EWI, A, de, sb, stb, WC, ds, XS, XD, SE,
                                   STE, DE, dec, mult, attempt > 0, mem)  # fmt: skip
            total += its
            if ok:
                ns = dec[D_NS] * mult
                dec[D_BAD] = bad | (B_NS if ns0 > dec[D_NS] else 0)
                break
    if not ok:
        if replay:  # decided anew for this update only: the record stays, flagged
            for a in range(ND):
                decw[a] = dec[a]
            for a in range(NMEM):
                memw[a] = mem[a]
            its, ok, ns, _u = _decide(P, sig_n, st_n, de6, st, s6, ds6, T, WS, WI, J, piv, MV,
                                      DPS, SC, Q, V, WT, WV, WB, EWI, A, de, sb, stb, WC, ds, XS,
                                      XD, SE, STE, DE, decw, False, ns0, memw)  # fmt: skip
            dec[D_BAD] = B_FAIL
        else:
            use0 = frz > 0 and dec[D_OK] == 1
            dec[D_BAD] = 0
            its, ok, ns, use = _decide(P, sig_n, st_n, de6, st, s6, ds6, T, WS, WI, J, piv, MV,
                                       DPS, SC, Q, V, WT, WV, WB, EWI, A, de, sb, stb, WC, ds, XS,
                                       XD, SE, STE, DE, dec, use0, ns0, mem)  # fmt: skip
            if not use:
                dec[D_OK] = 1
                dec[D_NS] = ns if ok else -1
            if use0 and not use:
                dec[D_BAD] |= B_FAIL
        total += its
    if not ok:
        # the implicit fallback failed too: the explicit sub-stepped update for this point
        explicit_point(P, sig_n, st_n, deps, sig, st, D, tangent_mode, WT, WV, WB, EWI, A, de,
                       sb, stb, WC, ds)  # fmt: skip
        n = st[NSUB]
        st[NSUB] = 1000.0 + n if n >= 0 else n - 1000.0
        identity_sensitivity(T)  # the explicit kernel has none: the identity
        tangent_out(T[:, 6:12], DS)
        return -total
    st[NSUB] = ns
    for a in range(6):
        sig[V_I[a], V_J[a]] = s6[a]
        sig[V_J[a], V_I[a]] = s6[a]
    if P[MONOLAG] > 0.5:
        lagged_returns(P, sig, st)
    if P[REVLAG] > 0.5:
        lagged_reversals(P, sig, st)
    if tension(P, sig, st):
        for a in range(6):
            s6[a] = sig[V_I[a], V_J[a]]
        elastic_tangent6(P, s6, T)
        for a in range(6):  # reset to a fixed stress: no dependence on sigma_start
            for c in range(6, 12):
                T[a, c] = 0.0
    elif tangent_mode == 0:
        elastic_tangent6(P, s6, T)
        identity_sensitivity(T)
    tangent_out(T, D)
    tangent_out(T[:, 6:12], DS)
    return total


@jit_alloc
def update_points(P, sig_n, st_n, deps, tangent_mode):
    """Loop of :func:`update_point` over points: (nq,3,3), (nq,NS), (nq,3,3) -> new arrays.

    Returns sigma, state, D and the local Newton iterations per point (negative: the point
    fell back to the explicit kernel).
    """
    sig, st, D, _DS, its = update_points_start(P, sig_n, st_n, deps, tangent_mode)
    return sig, st, D, its


@jit_alloc
def update_points_start(P, sig_n, st_n, deps, tangent_mode):
    """As :func:`update_points`, also returning DS = d sigma / d sigma_start (nq, 3, 3, 3, 3).

    Returns sigma, state, D, DS, iterations. DS is the implicit-function derivative of the
    converged backward-Euler system(s) in the start stress (dR_sigma / d sigma_n = -1), chained
    through the sub-steps as D; the finite-strain stress update needs it for its rotated start
    stress (:mod:`dolfinx_meshfree.physics.stress_update`).
    """
    dec = np.zeros((sig_n.shape[0], ND), dtype=np.int64)
    mem = np.zeros((sig_n.shape[0], NMEM))
    return update_points_dec(P, sig_n, st_n, deps, tangent_mode, dec, False, mem)


@jit_alloc
def update_points_dec(P, sig_n, st_n, deps, tangent_mode, dec, frz, mem):
    """As :func:`update_points_start`, with the decision record dec (nq, ND) (in place).

    mem (nq, NMEM): the record's reversal memory (recorded by a deciding update, replayed).

    ``frz``: replay the valid records' decisions (:func:`update_point`); the global Newton of a
    step passes the same record to every iterate, so within a step the update of a point is a
    smooth function of its strain increment and the residual has no jumps.
    """
    nq = sig_n.shape[0]
    DS = np.empty((nq, 3, 3, 3, 3))
    sig = np.empty_like(sig_n)
    st = np.empty_like(st_n)
    D = np.empty((nq, 3, 3, 3, 3))
    its = np.zeros(nq, dtype=np.int64)
    WS = np.zeros((11, NY))
    WI = np.zeros((4, NY), dtype=np.int64)
    J = np.zeros((NY, NY))
    piv = np.zeros(NY, dtype=np.int64)
    MV = np.zeros((NM, 5, 6))
    DPS = np.zeros((NM, 6, 6))
    SC = np.zeros((NM, 9))
    Q = np.zeros((3, 5))
    V = np.zeros((4, 6))
    WT = np.zeros((16, 3, 3))
    T = np.zeros((NZ, 12))
    s6 = np.zeros(6)
    de6 = np.zeros(6)
    ds6 = np.zeros(6)
    WV = np.zeros((12, 4))
    WB = np.zeros((2, 4), dtype=np.bool_)
    EWI = np.zeros((2, 4), dtype=np.int64)
    A = np.zeros((4, 4))
    de = np.empty((3, 3))
    sb = np.empty((3, 3))
    stb = np.empty(NS)
    WC = np.full(NC, np.nan)
    ds = np.empty((3, 3))
    XS = np.zeros((3, 3))
    XD = np.zeros((3, 3))
    SE = np.zeros((3, 3))
    STE = np.zeros(NS)
    DE = np.zeros((3, 3, 3, 3))
    decw = np.zeros(ND, dtype=np.int64)
    memw = np.zeros(NMEM)
    _points(P, sig_n, st_n, deps, tangent_mode, sig, st, D, its, WS, WI, J, piv, MV, DPS, SC, Q,
            V, WT, T, s6, de6, ds6, WV, WB, EWI, A, de, sb, stb, WC, ds, XS, XD, SE, STE,
            DE, DS, dec, frz, decw, mem, memw)  # fmt: skip
    return sig, st, D, DS, its


@jit
def _points(P, sig_n, st_n, deps, tangent_mode, sig, st, D, its, WS, WI, J, piv, MV, DPS, SC, Q,
            V, WT, T, s6, de6, ds6, WV, WB, EWI, A, de, sb, stb, WC, ds, XS, XD, SE, STE,
            DE, DS, dec, frz, decw, mem, memw):  # fmt: skip
    """The point loop of :func:`update_points` (compiled without reference counting)."""
    for q in range(sig_n.shape[0]):
        its[q] = update_point(P, sig_n[q], st_n[q], deps[q], sig[q], st[q], D[q], tangent_mode,
                              WS, WI, J, piv, MV, DPS, SC, Q, V, WT, T, s6, de6, ds6, WV, WB,
                              EWI, A, de, sb, stb, WC, ds, XS, XD, SE, STE, DE,
                              DS[q], dec[q], frz, decw, mem[q], memw)  # fmt: skip
