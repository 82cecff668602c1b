"""Implicit Hujeux integration: algorithmic tangent vs finite differences, twin, T1/T2."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _hujeux_refs import T2

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials import _hujeux_implicit as KI
from dolfinx_meshfree.materials.driver import IsotropicCycle, isotropic_cycle
from dolfinx_meshfree.materials.hujeux import (
    DECIDING_UPDATES,
    Hujeux,
    hujeux_data_path,
    load_hujeux_params,
    reference_implicit_kernel,
)

FD_TOL = 1e-6


def _law(**kw):
    kw.setdefault("integration", "implicit")
    return load_hujeux_params(hujeux_data_path("hostun"), **kw)


def _inc(rng, size, nq=1):
    B = rng.normal(size=(nq, 3, 3))
    B = 0.5 * (B + np.swapaxes(B, 1, 2))
    B[:, 2, 2] -= 1.0
    return size * B


def _central(stress_of, de, h):
    """Central differences of ``stress_of(d_eps)`` (3, 3) in each component of de (3, 3)."""
    D = np.zeros((3, 3, 3, 3))
    for k in range(3):
        for m in range(3):
            dp, dm = de.copy(), de.copy()
            dp[k, m] += h
            dm[k, m] -= h
            D[..., k, m] = (stress_of(dp) - stress_of(dm)) / (2 * h)
    return D


def _fd(P, sig, st, de, h):
    """Central differences of the numba kernel's stress, one point: de (1, 3, 3)."""
    return _central(lambda e: KI.update_points(P, sig, st, e[None], 1)[0][0], de[0], h)


def _history(law, n, size, seed, sig0=(-60e3, -60e3, -100e3), unload_every=0):
    """(sig, state, d_eps) of n random steps; every unload_every-th increment is reversed."""
    rng = np.random.default_rng(seed)
    sig = np.diag(sig0)[None].astype(float)
    st = law.initial_state(sig)["hujeux"]
    out = []
    de_prev = _inc(rng, size)
    for i in range(n):
        de = -de_prev if unload_every and i % unload_every == unload_every - 1 else _inc(rng, size)
        out.append((sig, st, de))
        sig, st, _, _ = KI.update_points(law.packed, sig, st, de, 1)
        de_prev = de
    return out


def test_tangent_matches_finite_differences_for_every_active_set():
    """0..4 active mechanisms, monotonic and cyclic surfaces (after reversals)."""
    law = _law()
    P = law.packed
    seen = {}
    iso = -60e3 * np.eye(3)[None]
    st_iso = law.initial_state(iso)["hujeux"]
    st_iso[0, KI.R4] *= 1.5  # off the isotropic surface (a kink of sigma(d_eps) there)
    shear = np.zeros((1, 3, 3))
    shear[0, 0, 1] = shear[0, 1, 0] = 1e-5  # plane xy only
    cases = [(iso, st_iso, 1e-6 * np.eye(3)[None]), (iso, st_iso, shear)]
    for sig, st, de in cases + _history(law, 40, 1e-5, 0, unload_every=5):
        s, st1, D, its = KI.update_points(P, sig, st, de, 1)
        if st1[0, KI.NSUB] != 1 or its[0] <= 0:
            continue  # the sub-stepped fallback chains an approximate tangent
        Dfd = _fd(P, sig, st, de, 1e-10)
        err = np.abs(D[0] - Dfd).max() / np.abs(Dfd).max()
        nact = int(st1[0, KI.ACT : KI.ACT + 4].sum())
        cyc = bool(np.any(st1[0, KI.ACT : KI.ACT + 3] * st1[0, KI.MODE : KI.MODE + 3] > 0))
        assert err < FD_TOL, (nact, cyc, err)
        seen.setdefault((nact, cyc), err)
    counts = {n for n, _ in seen}
    assert counts >= {0, 1, 2, 3, 4}, seen
    assert any(c for _, c in seen), seen  # a cyclic surface was plastic


def test_near_the_tension_cap():
    """Near p' = 0: exact tangent while the implicit step converges; beyond, the cap holds.

    An increment that reaches the traction mechanisms (planes capped at p_k = ptrac - 1e-6
    |p_ref|): the cap holds, whether the implicit sub-steps converge (NSUB < 1000) or the
    point falls back to the explicit kernel (NSUB >= 1000).
    """
    law = _law()
    P = law.packed
    sig = np.diag([-3e3, -3e3, -3e3])[None]
    st = law.initial_state(sig)["hujeux"]
    shape = np.array([[1.0, 0.1, 0.0], [0.1, 0.5, 0.0], [0.0, 0.0, -0.2]])[None]
    s, st1, D, its = KI.update_points(P, sig, st, 5e-5 * shape, 1)
    # accuracy sub-steps (|dp| / |p| is large near p' = 0), chained tangent, no fallback
    assert 1 < st1[0, KI.NSUB] < 1000 and np.trace(s[0]) / 3 > -1e3  # within 1 kPa of p' = 0
    Dfd = _fd(P, sig, st, 5e-5 * shape, 1e-11)
    assert np.abs(D[0] - Dfd).max() / np.abs(Dfd).max() < FD_TOL
    s, st1, D, its = KI.update_points(P, sig, st, 1e-4 * shape, 1)
    assert st1[0, KI.NSUB] < 1000  # the implicit step converged (no explicit fallback)
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3
        assert 0.5 * (s[0, i, i] + s[0, j, j]) <= law.ptrac - 1e-6 * abs(law.pref) + 1e-6


def test_numba_matches_reference_twin():
    law = _law()
    hist = _history(law, 12, 2e-5, 3, unload_every=4)
    sig = np.concatenate([h[0] for h in hist])
    st = np.concatenate([h[1] for h in hist])
    de = np.concatenate([h[2] for h in hist])
    fast = law.update(sig, {"hujeux": st}, de)
    slow = replace(law, backend="reference").update(sig, {"hujeux": st}, de)
    assert np.abs(fast[0] - slow[0]).max() <= 1e-9 * np.abs(slow[0]).max()
    assert np.abs(fast[1] - slow[1]).max() <= 1e-8 * np.abs(slow[1]).max()
    assert np.allclose(fast[2]["hujeux"], slow[2]["hujeux"], rtol=1e-9, atol=1e-12)
    its = reference_implicit_kernel().update_points(law.packed, sig, st, de, 1)[3]
    assert np.array_equal(its, KI.update_points(law.packed, sig, st, de, 1)[3])


def test_elastic_step_integrates_p_implicitly():
    """p+ = p_n + K_i (p+/p_ref)^n tr(d_eps) (code_aster hujci1), tangent included."""
    law = _law()
    P = law.packed
    sig = np.diag([-80e3, -80e3, -80e3])[None]
    st = law.initial_state(sig)["hujeux"]
    st[0, KI.R4] = 0.5  # far inside: elastic (and not active: no reversal)
    st[0, KI.ACT + 3] = 0.0
    de = -2e-5 * np.eye(3)[None] * -1.0  # isotropic swelling
    s, st1, D, _ = KI.update_points(P, sig, st, de, 1)
    p = np.trace(s[0]) / 3
    assert p == pytest.approx(-80e3 + law.k * (p / law.pref) ** law.n * 6e-5, rel=1e-10)
    assert st1[0, KI.ACT : KI.ACT + 4].sum() == 0
    Dfd = _fd(P, sig, st, de, 1e-10)
    assert np.abs(D[0] - Dfd).max() / np.abs(Dfd).max() < FD_TOL


def test_t2_isotropic_cycle_implicit():
    law = _law()
    steps = 200
    h = isotropic_cycle(law, IsotropicCycle(steps=steps))
    p = -h["sig"][:, :3].mean(axis=1)
    from dolfinx_meshfree.materials.hujeux import hujeux_radii

    for branch, p_ref, r4, r4c, evp in T2:
        lo = (branch - 1) * steps
        i = lo + int(np.argmin(np.abs(p[lo : lo + steps + 1] - p_ref)))
        R = hujeux_radii(h["states"][i])
        assert abs(R["r"][0, 3] / r4 - 1) <= 0.03
        assert abs(R["rc"][0, 3] / r4c - 1) <= 0.03
        assert abs(R["eps_v_p"][0] / evp - 1) <= 0.03


def test_integration_is_validated():
    with pytest.raises(InputError, match="integration = 'rk4'"):
        _law(integration="rk4")
    assert Hujeux.__dataclass_fields__["integration"].default in ("implicit", "explicit")
    with pytest.raises(InputError, match="freeze = 'some'"):
        _law(freeze="some")


def test_start_sensitivity_matches_finite_differences():
    """S = d sigma / d sigma_start (fixed d_eps) of update_with_start_sensitivity == central FD.

    Steps that open a cyclic surface are skipped: the reversal memory pinned at the start
    stress is held fixed in S (documented).
    """
    law = _law()
    P = law.packed
    checked = 0
    mem = slice(KI.XIR, KI.S4 + 1)
    for sig, st, de in _history(law, 30, 1e-5, 2):
        s, D, st1, S = law.update_with_start_sensitivity(sig, {"hujeux": st}, de)
        st1 = st1["hujeux"]
        if st1[0, KI.NSUB] >= 1000 or not np.array_equal(st1[0, mem], st[0, mem]):
            continue
        h = 1e-6 * np.abs(sig).max()
        Sfd = np.zeros((3, 3, 3, 3))
        for k in range(3):
            for m in range(3):
                E = np.zeros((3, 3))
                E[k, m] += 0.5 * h
                E[m, k] += 0.5 * h
                sp = KI.update_points(P, sig + E, st, de, 1)[0][0]
                sm = KI.update_points(P, sig - E, st, de, 1)[0][0]
                Sfd[..., k, m] = (sp - sm) / (2 * h)
        assert np.abs(S[0] - Sfd).max() < 1e-5 * np.abs(Sfd).max(), np.abs(S[0] - Sfd).max()
        checked += int(st1[0, KI.ACT : KI.ACT + 4].sum() > 0)
    assert checked >= 5


def test_decisions_replayed_within_a_global_step():
    """begin_step: the first updates from a start state decide, the next ones replay.

    A plane plastic in the last step: loaded on at the first iterate (no reversal), unloaded at
    the next one. Deciding anew reverses it (a jump of the memory between iterates, the stall
    of the global Newton on the dam); the replay keeps the first decision, leaves the
    reversal to the next step (ACT stays 1) and stays a smooth function of d_eps (D == FD of
    the replayed map), the same in the pure-Python twin. A new step decides anew.
    """
    law = _law(freeze="all")
    sig = np.diag([-60e3, -60e3, -100e3])[None].astype(float)
    st = law.initial_state(sig)["hujeux"]
    shear = np.zeros((1, 3, 3))
    shear[0, 0, 1] = shear[0, 1, 0] = 1e-5  # plane xy, mechanism 2
    for _ in range(6):
        sig, _, new = law.update(sig, {"hujeux": st}, shear)
        st = new["hujeux"]
    assert st[0, KI.ACT + 2] == 1.0 and st[0, KI.MODE + 2] == 0.0
    free = _law().update(sig, {"hujeux": st}, -shear)[2]["hujeux"]
    assert free[0, KI.MODE + 2] == 1.0  # deciding anew: unloading reverses (cyclic surface)
    state = {"hujeux": st}
    law.begin_step()
    for _ in range(DECIDING_UPDATES):  # the deciding updates (here: loading on)
        first = law.update(sig, state, shear)
    ref = _law().update(sig, state, shear)
    assert np.array_equal(first[0], ref[0]) and np.array_equal(first[1], ref[1])
    s, D, rep = law.update(sig, state, -shear)
    rep = rep["hujeux"]
    assert rep[0, KI.MODE + 2] == 0.0 and rep[0, KI.ACT + 2] == 1.0  # reversal left to next step
    assert np.array_equal(rep[0, KI.XIR : KI.S4 + 1], st[0, KI.XIR : KI.S4 + 1])
    dec, mem = law._records[id(st)][1], law._records[id(st)][3]
    assert dec[0, KI.D_OK] == 1 and np.all(dec[0, KI.D_REV : KI.D_REV + 4] == 0)
    # unloading every plane (xy by the shear, yz and zx by the z extension) keeps the FD off
    # the kinks of the planes a pure xy shear leaves on their surfaces
    back = -shear + np.diag([0.0, 0.0, 5e-6])[None]
    s, D, _ = law.update(sig, state, back)
    h = 1e-10
    Dfd = np.zeros((3, 3, 3, 3))
    for k in range(3):
        for m in range(3):
            dp, dm = back.copy(), back.copy()
            dp[0, k, m] += h
            dm[0, k, m] -= h
            sp = KI.update_points_dec(law.packed, sig, st, dp, 1, dec.copy(), True, mem)[0][0]
            sm = KI.update_points_dec(law.packed, sig, st, dm, 1, dec.copy(), True, mem)[0][0]
            Dfd[..., k, m] = (sp - sm) / (2 * h)
    assert np.abs(D[0] - Dfd).max() < FD_TOL * np.abs(Dfd).max()
    fast = KI.update_points_dec(law.packed, sig, st, -shear, 1, dec.copy(), True, mem)
    slow = reference_implicit_kernel().update_points_dec(law.packed, sig, st, -shear, 1,
                                                         dec.copy(), True, mem)  # fmt: skip
    assert np.abs(slow[0] - fast[0]).max() <= 1e-9 * np.abs(fast[0]).max()
    assert np.allclose(slow[1], rep, rtol=1e-9, atol=1e-12) and np.allclose(fast[1], rep)
    law.begin_step()
    assert law.update(sig, state, -shear)[2]["hujeux"][0, KI.MODE + 2] == 1.0


def test_zoned_forwards_begin_step():
    """The dynamic driver opens a step on the model's law; Zoned opens it on every zone's."""
    from dolfinx_meshfree.materials.hooke import Hooke
    from dolfinx_meshfree.materials.zoned import Zoned

    a, b = _law(), _law()
    zoned = Zoned({"a": a, "b": b, "c": Hooke(1e8, 0.3)}, np.array([0, 1, 2]))
    assert a._records is None and b._records is None
    zoned.begin_step()
    assert a._records == {} and b._records == {}


def test_frozen_replay_tangent_matches_finite_differences():
    """Replayed decisions (active set, reversals, sub-steps): D == central FD of the replay map.

    Each step of a cyclic history is decided (and recorded) at its increment, then replayed
    with the record frozen: at the recorded increment the replay gives the deciding update's
    stress with no consistency flag, and its tangent is the exact derivative of the frozen
    map (also in steps whose decisions are reversals and with several sub-steps; a reversal
    after the first sub-step pins its memory at a stress that depends on d_eps, held fixed:
    skipped).
    """
    law = _law()
    P = law.packed
    seen = set()
    hist = _history(law, 40, 1e-5, 5, unload_every=3) + _history(law, 10, 2e-4, 6, unload_every=2)
    for sig, st, de in hist:
        dec = np.zeros((1, KI.ND), dtype=np.int64)
        mem = np.zeros((1, KI.NMEM))
        s0 = KI.update_points_dec(P, sig, st, de, 1, dec, False, mem)[0]
        if not 0 < dec[0, KI.D_NS] <= KI.NACT or np.any(dec[0, KI.D_REV : KI.D_REV + 4] > 1):
            continue
        rec = dec.copy()
        s, st1, D, _S, its = KI.update_points_dec(P, sig, st, de, 1, rec, True, mem)
        assert rec[0, KI.D_BAD] == 0 and np.abs(s - s0).max() <= 1e-9 * np.abs(s0).max()
        h = 1e-10
        Dfd = np.zeros((3, 3, 3, 3))
        for k in range(3):
            for m in range(3):
                dp, dm = de.copy(), de.copy()
                dp[0, k, m] += h
                dm[0, k, m] -= h
                sp = KI.update_points_dec(P, sig, st, dp, 1, dec.copy(), True, mem)[0][0]
                sm = KI.update_points_dec(P, sig, st, dm, 1, dec.copy(), True, mem)[0][0]
                Dfd[..., k, m] = (sp - sm) / (2 * h)
        err = np.abs(D[0] - Dfd).max() / np.abs(Dfd).max()
        assert err < FD_TOL, (dec[0], err)
        seen.add((int(dec[0, KI.D_NS]) > 1, bool(np.any(dec[0, KI.D_REV : KI.D_REV + 4])),
                  bin(int(dec[0, KI.D_ACT])).count("1")))
    assert any(sub for sub, _, _ in seen), seen  # several sub-steps
    assert any(rev for _, rev, _ in seen), seen  # a reversal replayed
    assert {n for _, _, n in seen} >= {1, 2, 3, 4}, seen  # active mechanisms (incl. tension)


def test_check_step_redecides_inconsistent_points():
    """A replay whose frozen decisions fail at its end state is flagged; check_step re-decides.

    Loading on is recorded; the unloading iterate replays it (the plane stays plastic with a
    negative multiplier: flagged), check_step clears that record, and the next update decides
    anew at the unloading increment (the reversal, as deciding without a record), which later
    updates replay without a flag.
    """
    law = _law(freeze="all")
    sig = np.diag([-60e3, -60e3, -100e3])[None].astype(float)
    st = law.initial_state(sig)["hujeux"]
    shear = np.zeros((1, 3, 3))
    shear[0, 0, 1] = shear[0, 1, 0] = 1e-5
    for _ in range(6):
        sig, _, new = law.update(sig, {"hujeux": st}, shear)
        st = new["hujeux"]
    state = {"hujeux": st}
    law.begin_step()
    for _ in range(DECIDING_UPDATES):
        law.update(sig, state, shear)
    out = law.update(sig, state, -shear)[2]
    counts = law.check_step(out)
    assert counts["points"] == 1 and counts["negative_multiplier"] == 1, counts
    again = law.update(sig, state, -shear)
    free = _law().update(sig, state, -shear)
    assert again[2]["hujeux"][0, KI.MODE + 2] == 1.0
    assert np.abs(again[0] - free[0]).max() <= 1e-9 * np.abs(free[0]).max()
    final = law.update(sig, state, -shear)[2]
    assert law.check_step(final)["points"] == 0


def test_freeze_memory_finds_the_active_set_again():
    """freeze="memory": the replay keeps the reversals (none here) but not the active set.

    The loading-on record replayed for an unloading increment: the plane is dropped (no
    negative multiplier, unlike freeze="all"), the reversal is left to the next step and
    flagged, so check_step re-decides the point.
    """
    law = _law(freeze="memory")
    sig = np.diag([-60e3, -60e3, -100e3])[None].astype(float)
    st = law.initial_state(sig)["hujeux"]
    shear = np.zeros((1, 3, 3))
    shear[0, 0, 1] = shear[0, 1, 0] = 1e-5
    for _ in range(6):
        sig, _, new = law.update(sig, {"hujeux": st}, shear)
        st = new["hujeux"]
    state = {"hujeux": st}
    law.begin_step()
    for _ in range(DECIDING_UPDATES):
        law.update(sig, state, shear)
    out = law.update(sig, state, -shear)[2]
    rep = out["hujeux"]
    assert rep[0, KI.MODE + 2] == 0.0 and rep[0, KI.ACT + 2] == 1.0  # left to the next step
    counts = law.check_step(out)
    assert counts["reversal"] == 1 and counts["negative_multiplier"] == 0, counts


def _shear_path(law, n, gmax=2e-3):
    """Simple shear (plane xy) at p' = 100 kPa: load to gmax, unload to -gmax, reload to gmax,
    n steps per gmax; returns the shear stress after each step."""
    P = law.packed
    sig = np.diag([-100e3] * 3)[None].astype(float)
    st = law.initial_state(sig)["hujeux"]
    tau = []
    for d in [gmax / n] * n + [-gmax / n] * (2 * n) + [gmax / n] * (2 * n):
        de = np.zeros((1, 3, 3))
        de[0, 0, 1] = de[0, 1, 0] = 0.5 * d
        sig, st, _, _ = KI.update_points(P, sig, st, de, 1)
        tau.append(sig[0, 0, 1])
    return np.array(tau)


def _loaded_then_unloaded(law, n=10, dg=1e-4):
    """(sig, st) after n plastic simple-shear steps, and the unloading increment -dg."""
    sig = np.diag([-100e3] * 3)[None].astype(float)
    st = law.initial_state(sig)["hujeux"]
    de = np.zeros((1, 3, 3))
    de[0, 0, 1] = de[0, 1, 0] = 0.5 * dg
    for _ in range(n):
        sig, st, _, _ = KI.update_points(law.packed, sig, st, de, 1)
    assert st[0, KI.ACT + 2] == 1.0 and st[0, KI.MODE + 2] == 0.0  # plastic, monotonic
    return sig, st, -de


def test_lagged_reversal_is_made_at_the_end_of_the_unloading_step():
    """reversal='lagged': the unloading update is elastic (no memory change within it) and the
    cyclic surface opens at its end stress; 'now' opens it at its start stress."""
    now, lag = _law(), _law(reversal="lagged")
    sig, st, de = _loaded_then_unloaded(now)
    s_now, st_now, _, _ = KI.update_points(now.packed, sig, st, de, 1)
    s_lag, st_lag, _, _ = KI.update_points(lag.packed, sig, st, de, 1)
    # elastic unloading: the stress of the same step with the mechanism not plastic before
    st_el = st.copy()
    st_el[0, KI.ACT + 2] = 0.0
    s_el = KI.update_points(now.packed, sig, st_el, de, 1)[0]
    assert np.allclose(s_lag, s_el, rtol=0, atol=1e-9 * abs(sig).max())
    assert abs(s_now[0, 0, 1] - s_lag[0, 0, 1]) > 1e-3 * abs(sig[0, 0, 1])  # 'now' is plastic
    # both end the step on a cyclic surface of plane xy, pinned at different stresses
    assert st_now[0, KI.MODE + 2] == 1.0 and st_lag[0, KI.MODE + 2] == 1.0
    assert st_lag[0, KI.ACT + 2] == 0.0  # the PENDING mark was consumed
    pc = now.pco * np.exp(-now.beta * st[0, KI.EVP])  # the lagged step is elastic: same p_c
    for s_pin, st_out, law in ((sig[0], st_now, now), (s_lag[0], st_lag, lag)):
        ref = st.copy()[0]
        KI.reverse(law.packed, ref, 2, np.ascontiguousarray(s_pin), pc)
        xi = slice(KI.XIR + 4, KI.XIR + 6)
        assert np.allclose(st_out[0, xi], ref[xi], rtol=0, atol=1e-9), (st_out[0, xi] - ref[xi])
    assert abs(st_now[0, KI.XIR + 5] - st_lag[0, KI.XIR + 5]) > 1e-3  # the shear coordinate


def test_lagged_reversal_converges_to_now_at_first_order():
    """Load-unload-reload in simple shear: the lagged path's gap to the 'now' path is first
    order in the step (measured: max |d tau| / max |tau| 0.13, 0.067, 0.033 at 40, 80, 160
    steps per 2e-3)."""
    now, lag = _law(), _law(reversal="lagged")
    gap = []
    for n in (40, 160):
        a, b = _shear_path(now, n), _shear_path(lag, n)
        gap.append(np.abs(a - b).max() / np.abs(a).max())
    assert gap[1] < 0.05, gap
    assert 0.15 < gap[1] / gap[0] < 0.35, gap  # ~ 1/4 for 4x smaller steps


def test_lagged_tangent_matches_finite_differences():
    """reversal='lagged': D == central FD, also in the steps that open a cyclic surface (made
    after the stress, which does not depend on it), and numba == twin."""
    lag = _law(reversal="lagged")
    P = lag.packed
    reversing = 0
    for sig, st, de in _history(lag, 40, 1e-5, 0, unload_every=5):
        st1, D, its = KI.update_points(P, sig, st, de, 1)[1:]
        if st1[0, KI.NSUB] != 1 or its[0] <= 0:
            continue
        Dfd = _fd(P, sig, st, de, 1e-10)
        assert np.abs(D[0] - Dfd).max() / np.abs(Dfd).max() < FD_TOL
        reversing += not np.array_equal(st1[0, KI.XIR : KI.S4], st[0, KI.XIR : KI.S4])
    assert reversing >= 10, reversing  # measured: 37 of 40 steps reverse a mechanism
    hist = _history(lag, 12, 2e-5, 3, unload_every=4)
    sig = np.concatenate([h[0] for h in hist])
    st = np.concatenate([h[1] for h in hist])
    de = np.concatenate([h[2] for h in hist])
    fast = lag.update(sig, {"hujeux": st}, de)
    slow = replace(lag, backend="reference").update(sig, {"hujeux": st}, de)
    assert np.abs(fast[0] - slow[0]).max() <= 1e-9 * np.abs(slow[0]).max()
    assert np.allclose(fast[2]["hujeux"], slow[2]["hujeux"], rtol=1e-9, atol=1e-12)
    with pytest.raises(InputError, match="reversal"):
        _law(reversal="later")


def test_step_stats_count_decision_changes_between_updates():
    """step_stats: per update of the open step, the points whose decisions changed since the
    previous update from the same start state (here: the active set of plane xy, loaded then
    unloaded), and nothing outside a step; Zoned sums its zones' rows."""
    from dolfinx_meshfree.materials.hooke import Hooke
    from dolfinx_meshfree.materials.hujeux import STAT_COLUMNS
    from dolfinx_meshfree.materials.zoned import Zoned

    law = _law(reversal="lagged")
    sig, st, de = _loaded_then_unloaded(law)
    state = {"hujeux": st}
    assert law.step_stats() == {}
    law.begin_step()
    law.update(sig, state, -de)  # loading on: plastic
    law.update(sig, state, -de)  # the same: nothing changed
    law.update(sig, state, de)  # unloading: elastic (and a lagged reversal)
    rows = law.step_stats()["updates"]
    col = {n: i for i, n in enumerate(law.step_stats()["columns"])}
    assert list(law.step_stats()["columns"]) == list(STAT_COLUMNS) and len(rows) == 3
    assert rows[1][col["changed_active"]] == 0 and rows[2][col["changed_active"]] == 1
    assert rows[2][col["changed_reversal"]] == 1 and rows[2][col["changed_monotonic"]] == 0
    two = Zoned({"a": law, "b": _law(reversal="lagged"), "c": Hooke(1e8, 0.3)},
                np.array([0, 1, 2]))
    two.begin_step()
    pts = np.concatenate([sig, sig, sig])
    zst = {"a/hujeux": st, "b/hujeux": st}
    for d in (-de, de):
        two.update(pts, zst, np.concatenate([d, d, d]))
    zrows = two.step_stats()["updates"]
    assert len(zrows) == 2 and zrows[1][col["changed_active"]] == 2 and zrows[1][0] == 0


def _lagged(**kw):
    return _law(reversal="lagged", returns="lagged", **kw)


def test_lagged_returns_are_made_at_the_end_of_the_update():
    """returns='lagged': a cyclic surface loaded back to the monotonic one stays cyclic within
    the update and returns to monotonic at its end (r^c >= r_k, or the end stress outside
    the monotonic surface, whose radius is then raised to it): the committed state is
    admissible (f_mono <= 0)."""
    law = _lagged()
    P = law.packed
    sig = np.diag([-100e3] * 3)[None].astype(float)
    st = law.initial_state(sig)["hujeux"]
    de = np.zeros((1, 3, 3))
    de[0, 0, 1] = de[0, 1, 0] = 0.5e-4
    for d in [1.0] * 10 + [-1.0] * 2:  # plastic loading, then a short unloading (cyclic)
        sig, st, _, _ = KI.update_points(P, sig, st, d * de, 1)
    assert st[0, KI.MODE + 2] == 1.0
    returned = 0
    for _ in range(12):  # reloading: the cyclic surface grows back to the monotonic one
        st0 = st
        sig, st, _, _ = KI.update_points(P, sig, st, de, 1)
        if st0[0, KI.MODE + 2] == 1.0 and st[0, KI.MODE + 2] == 0.0:
            returned += 1
            assert st[0, KI.RM + 2] >= st0[0, KI.RM + 2]
            pc = law.pco * np.exp(-law.beta * st[0, KI.EVP])
            fm, sm, ok = KI.mono_value(P, np.ascontiguousarray(sig[0]), st[0], 2, pc)
            assert ok and fm <= 1e-8 * sm, (fm, sm)  # on or inside: admissible
    assert returned == 1


def test_lagged_returns_tangent_matches_finite_differences():
    """returns='lagged' (with lagged reversals): D == central FD in every single-sub-step
    update of a cyclic history, also in those that return to monotonic at their end."""
    law = _lagged()
    P = law.packed
    returning = 0
    for sig, st, de in _history(law, 40, 1e-5, 2, unload_every=4):
        st1, D, its = KI.update_points(P, sig, st, de, 1)[1:]
        if st1[0, KI.NSUB] != 1 or its[0] <= 0:
            continue
        Dfd = _fd(P, sig, st, de, 1e-10)
        assert np.abs(D[0] - Dfd).max() / np.abs(Dfd).max() < FD_TOL
        returning += np.any((st[0, KI.MODE:KI.MODE + 4] > 0.5)
                            & (st1[0, KI.MODE:KI.MODE + 4] < 0.5))
    assert returning >= 10, returning  # measured: 21 of 39


def test_lagged_returns_converge_to_now_at_first_order():
    """Load-unload-reload in simple shear with every decision lagged: the gap to the 'now'
    path is first order in the step."""
    now, lag = _law(), _lagged()
    gap = []
    for n in (40, 160):
        a, b = _shear_path(now, n), _shear_path(lag, n)
        gap.append(np.abs(a - b).max() / np.abs(a).max())
    assert gap[1] < 0.05, gap
    assert 0.15 < gap[1] / gap[0] < 0.35, gap


def test_substeps_per_step_are_taken_by_the_first_update():
    """substeps='step': the accuracy sub-step count of a step is the first update's, kept by
    every later update from the same start state (no jump between iterates); 'update' takes
    it anew; a new step takes it anew."""
    sig = np.diag([-60e3, -60e3, -100e3])[None].astype(float)
    big = np.zeros((1, 3, 3))
    big[0, 0, 1] = big[0, 1, 0] = 2e-3
    small = 1e-3 * big
    for mode, want in (("step", None), ("update", 1)):
        law = _lagged(substeps=mode)
        st = law.initial_state(sig)["hujeux"]
        state = {"hujeux": st}
        law.begin_step()
        n_big = law.update(sig, state, big)[2]["hujeux"][0, KI.NSUB]
        n_small = law.update(sig, state, small)[2]["hujeux"][0, KI.NSUB]
        assert n_big > 1
        assert n_small == (n_big if want is None else want), (mode, n_big, n_small)
        law.begin_step()
        assert law.update(sig, state, small)[2]["hujeux"][0, KI.NSUB] == 1
    with pytest.raises(InputError, match="returns"):
        _law(returns="later")
    with pytest.raises(InputError, match="substeps"):
        _law(substeps="never")


def test_captured_fallback_starts_converge_with_exact_tangent(monkeypatch):
    """Updates of the El Infiernillo dam that fall back converge with ``ROBUST`` on.

    ``data/hujeux_fallback_starts.npz``: four deciding updates captured by
    ``scripts/hujeux_fallback_capture.py`` on the dam (docs/hujeux.md §7.1) that end in the
    explicit fallback (NSUB >= 1000) with the default kernel: two near the apex (p'_n ~ 1 Pa,
    64-128 sub-steps once they converge) and two at the corner of three planes (p'_n 70-290
    kPa, 1-2 sub-steps). With the robustness rules (``_hujeux_implicit.ROBUST``, a
    compile-time constant, so here in the pure-Python twin, on the corner pair) each
    converges implicitly and its chained tangent equals central differences.
    """
    d = np.load(Path(__file__).with_name("data") / "hujeux_fallback_starts.npz")

    def upd(kernel, q, de):
        return kernel.update_points_dec(
            d["P"][q], d["sig"][q : q + 1], d["st"][q : q + 1], de[None], 1,
            d["dec"][q : q + 1].copy(), int(d["level"][q]), d["mem"][q : q + 1].copy(),
        )  # fmt: skip

    for q in range(len(d["sig"])):  # the default (compiled) kernel falls back
        assert upd(KI, q, d["de"][q])[1][0, KI.NSUB] >= 1000, q
    twin = reference_implicit_kernel()
    monkeypatch.setattr(twin, "ROBUST", True)
    for q in (2, 3):
        de = d["de"][q]
        s, st, D = upd(twin, q, de)[:3]
        assert st[0, KI.NSUB] < 1000, (q, st[0, KI.NSUB])
        Dfd = _central(lambda e, q=q: upd(twin, q, e)[0][0], de, 1e-6 * np.abs(de).max())
        assert np.abs(D[0] - Dfd).max() / np.abs(Dfd).max() < FD_TOL, q
