"""The compiled stress update (physics/_stress_jit.py) against the numpy reference."""

import json

import numpy as np
import pytest

from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.materials.hujeux import hujeux_data_path, load_hujeux_params
from dolfinx_meshfree.physics.stress_update import JIT_RATES, RATES, update_stress

NQ = 40


def _rotation(rng, nq, angle):
    """Rotations by ``angle`` (nq,) about random axes (Rodrigues)."""
    a = rng.standard_normal((nq, 3))
    a /= np.linalg.norm(a, axis=1)[:, None]
    K = np.zeros((nq, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
    K -= K.transpose(0, 2, 1)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * K @ K


def _plane_rotation(angle):
    R = np.zeros((len(angle), 2, 2))
    R[:, 0, 0] = R[:, 1, 1] = np.cos(angle)
    R[:, 1, 0], R[:, 0, 1] = np.sin(angle), -np.sin(angle)
    return R


def _gradients(case, d, increment, seed):
    """(grad_u_n, grad_u), (NQ, d, d): ``moderate`` |H| ~ 0.05, or ``rotation``: F_n and F
    rotated by up to a turn, 20-70 deg of rotation in the step, plus a stretch."""
    rng = np.random.default_rng(seed)
    if case == "moderate":
        grad_u_n = 0.05 * rng.standard_normal((NQ, d, d))
        return grad_u_n, grad_u_n + increment * rng.standard_normal((NQ, d, d))
    theta_n = rng.uniform(0, 2 * np.pi, NQ)
    dtheta = np.radians(rng.uniform(20, 70, NQ))
    U_n = np.eye(d) + 0.02 * rng.standard_normal((NQ, d, d))
    U = U_n + increment * rng.standard_normal((NQ, d, d))
    if d == 2:
        R_n, R = _plane_rotation(theta_n), _plane_rotation(theta_n + dtheta)
    else:
        R_n = _rotation(rng, NQ, theta_n)
        R = _rotation(rng, NQ, dtheta) @ R_n
    return R_n @ U_n - np.eye(d), R @ U - np.eye(d)


def _sym_stress(rng, d, mean, amplitude):
    s = amplitude * rng.standard_normal((NQ, 3, 3))
    s = 0.5 * (s + s.transpose(0, 2, 1)) + mean * np.eye(3)
    if d == 2:  # plane strain: no out-of-plane shear
        s[:, 2, :2] = s[:, :2, 2] = 0.0
    return s


def _law_and_state(name, d, seed):
    rng = np.random.default_rng(seed + 100)
    if name == "hooke":
        return Hooke(250e6, 0.3), _sym_stress(rng, d, 0.0, 2e5), {}, 0.01
    law = load_hujeux_params(hujeux_data_path("hostun"))
    s = _sym_stress(rng, d, -100e3, 8e3)  # compressive, inside the failure surface
    return law, s, law.initial_state(s), 2e-4  # small strain steps: plastic but few sub-steps


def _rel(x, ref):
    return np.abs(x - ref).max() / np.abs(ref).max()


class _Replay:
    """A law wrapper: records the inputs of its first call, feeds them to every later call.

    The Hujeux law is very sensitive to its inputs (sub-stepping, mechanism switches): the
    strain increment f - 1 (Jaumann) or sym G under a large spin (Hughes-Winget) cancels, so
    the numpy and compiled paths hand the law increments that differ by round-off of |F|,
    i.e. eps |F| / |Delta eps| relative (~1e-12 at 2e-4), and the law amplifies that ~10x
    (far more in larger steps). Replaying the reference inputs isolates what the kernels
    compute (kinematics, chain rule, Piola) from the law's own conditioning.
    """

    def __init__(self, law):
        self.law, self.recorded, self.seen = law, None, None

    def update(self, sigma_n, state_n, d_eps):
        if self.recorded is None:
            self.recorded = (sigma_n.copy(), d_eps.copy())
        else:
            self.seen = (sigma_n.copy(), d_eps.copy())
            sigma_n, d_eps = self.recorded
        return self.law.update(sigma_n, state_n, d_eps)


def _assert_same(jit, ref, tol, state=True):
    for name in ("P", "A", "sigma", "F"):
        assert _rel(getattr(jit, name), getattr(ref, name)) < tol, name
    for key in ref.state if state else ():
        assert np.array_equal(jit.state[key], ref.state[key])


def _fd_tangent(P_of, grad_u, eps):
    """Central differences of the first Piola stress P_of(grad_u) w.r.t. grad_u (nq,3,3,3,3)."""
    cols = {}
    for k in range(3):
        for m in range(3):
            hp, hm = grad_u.copy(), grad_u.copy()
            hp[:, k, m] += eps
            hm[:, k, m] -= eps
            cols[k, m] = (P_of(hp) - P_of(hm)) / (2 * eps)
    A = np.zeros(cols[0, 0].shape + (3, 3))
    for (k, m), c in cols.items():
        A[..., k, m] = c
    return A


@pytest.mark.parametrize("case", ["moderate", "rotation"])
@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("law_name", ["hooke", "hujeux"])
@pytest.mark.parametrize("rate", JIT_RATES)
def test_compiled_equals_numpy(rate, law_name, d, case):
    seed = 7 * d + (case == "rotation")
    law, s, state, inc = _law_and_state(law_name, d, seed)
    grad_u_n, grad_u = _gradients(case, d, inc, seed)
    ref = update_stress(grad_u_n, grad_u, s, state, law, rate, backend="numpy")
    jit = update_stress(grad_u_n, grad_u, s, state, law, rate, backend="numba")
    if law_name == "hooke":  # linear law: the paths agree to round-off
        _assert_same(jit, ref, 1e-12)
    else:
        assert np.any(jit.state["hujeux"][:, :3] != state["hujeux"][:, :3])  # plastic steps
        # end to end (the states differ at round-off in near-zero entries: not compared); the
        # sub-stepped law amplifies round-off differences of its inputs (measured up to 1.4e-9
        # on the 3D rotation case), so exactness is checked on the replayed inputs below
        _assert_same(jit, ref, 1e-8, state=False)
        replay = _Replay(law)
        ref = update_stress(grad_u_n, grad_u, s, state, replay, rate, backend="numpy")
        jit = update_stress(grad_u_n, grad_u, s, state, replay, rate, backend="numba")
        (sig_ref, de_ref), (sig_jit, de_jit) = replay.recorded, replay.seen
        assert _rel(sig_jit, sig_ref) < 1e-14
        round_off = 16 * np.finfo(float).eps * (1 + np.abs(grad_u).max())  # of F, absolute
        assert np.abs(de_jit - de_ref).max() < round_off
        _assert_same(jit, ref, 1e-12)  # same law inputs and output: kernels == numpy
    # the default backend is the compiled one
    default = update_stress(grad_u_n, grad_u, s, state, law, rate)
    assert np.array_equal(default.P, update_stress(
        grad_u_n, grad_u, s, state, law, rate, backend="numba").P)  # fmt: skip


@pytest.mark.parametrize("rate", [r for r in JIT_RATES if r != "small"])
def test_compiled_tangent_matches_finite_differences(rate):
    law, s, _, _ = _law_and_state("hooke", 3, 0)
    grad_u_n, grad_u = _gradients("rotation", 3, 0.02, 3)
    up = update_stress(grad_u_n, grad_u, s, {}, law, rate, backend="numba")
    eps = 1e-6
    A_fd = _fd_tangent(
        lambda g: update_stress(grad_u_n, g, s, {}, law, rate, backend="numba").P, grad_u, eps
    )
    assert _rel(up.A, A_fd) < 1e-6


def test_rates_without_kernel_fall_back_to_numpy():
    law, s, _, _ = _law_and_state("hooke", 3, 1)
    grad_u_n, grad_u = _gradients("moderate", 3, 0.01, 1)
    for rate in set(RATES) - set(JIT_RATES):
        a = update_stress(grad_u_n, grad_u, s, {}, law, rate, backend="numba")
        b = update_stress(grad_u_n, grad_u, s, {}, law, rate, backend="numpy")
        assert np.array_equal(a.A, b.A) and np.array_equal(a.P, b.P)


def test_unknown_backend_is_rejected():
    law, s, _, _ = _law_and_state("hooke", 2, 0)
    grad_u_n, grad_u = _gradients("moderate", 2, 0.01, 0)
    with pytest.raises(ValueError, match="Unknown backend 'cuda'"):
        update_stress(grad_u_n, grad_u, s, {}, law, "jaumann", backend="cuda")


def test_bench_runs_and_writes_json(tmp_path):
    from dolfinx_meshfree.bench.stress import main

    out = tmp_path / "b.json"
    assert main(["--points", "50", "--repeat", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert {r["rate"] for r in data["runs"]} == {"jaumann", "hughes-winget"}
    assert all(r["numpy_s"] > 0 and r["numba_s"] > 0 for r in data["runs"])


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("rate", [r for r in JIT_RATES if r != "small"])
def test_implicit_hujeux_tangent_matches_finite_differences(rate, backend):
    """Rotation included: A uses the law's per-point d sigma / d sigma_start (implicit Hujeux).

    Points whose step opens a cyclic surface (memory pinned at the rotated start stress, held
    fixed in that derivative) or leaves the implicit kernel are not compared.
    """
    law, s, state, inc = _law_and_state("hujeux", 3, 5)
    law = load_hujeux_params(hujeux_data_path("hostun"), integration="implicit")
    from dolfinx_meshfree.materials import _hujeux_implicit as KI

    state = law.initial_state(s)
    state["hujeux"][:, KI.ACT : KI.ACT + 4] = 0.0  # no unloading of an active one: monotonic
    grad_u_n, grad_u = _gradients("rotation", 3, inc, 5)
    up = update_stress(grad_u_n, grad_u, s, state, law, rate, backend=backend)

    st0, st1 = state["hujeux"], up.state["hujeux"]
    mem = slice(KI.XIR, KI.S4 + 1)  # the reversal memory
    keep = np.all(st1[:, mem] == st0[:, mem], axis=1) & (st1[:, KI.NSUB] < 1000)
    plastic = keep & (st1[:, KI.ACT : KI.ACT + 4].max(axis=1) > 0.75)
    assert plastic.sum() >= 5
    eps = 1e-7
    A_fd = _fd_tangent(
        lambda g: update_stress(grad_u_n, g, s, state, law, rate, backend=backend).P, grad_u, eps
    )
    err = np.abs(up.A - A_fd)[keep].max() / np.abs(A_fd[keep]).max()
    assert err < 1e-6, err


def test_zoned_law_forwards_the_start_sensitivity():
    """A Zoned law with an implicit Hujeux zone and a Hooke zone: each zone's S (the law's,
    T : C^-1) reaches the stress update; A == central FD on the kept points."""
    from dolfinx_meshfree.materials import _hujeux_implicit as KI
    from dolfinx_meshfree.materials.zoned import Zoned

    _, s, _, inc = _law_and_state("hujeux", 3, 5)
    huj = load_hujeux_params(hujeux_data_path("hostun"), integration="implicit")
    zone = (np.arange(NQ) % 4 == 0).astype(np.int64)  # zone 1: Hooke
    law = Zoned({"soil": huj, "rock": Hooke(250e6, 0.3)}, zone)
    state = law.initial_state(s)
    state["soil/hujeux"][:, KI.ACT : KI.ACT + 4] = 0.0
    grad_u_n, grad_u = _gradients("rotation", 3, inc, 5)
    up = update_stress(grad_u_n, grad_u, s, state, law, "jaumann")
    keep = np.ones(NQ, dtype=bool)
    st0, st1 = state["soil/hujeux"], up.state["soil/hujeux"]
    mem = slice(KI.XIR, KI.S4 + 1)
    keep[zone == 0] = np.all(st1[:, mem] == st0[:, mem], axis=1) & (st1[:, KI.NSUB] < 1000)
    eps = 1e-7
    A_fd = _fd_tangent(
        lambda g: update_stress(grad_u_n, g, s, state, law, "jaumann").P, grad_u, eps
    )
    assert keep[zone == 1].all() and keep.sum() >= 15
    assert np.abs(up.A - A_fd)[keep].max() / np.abs(A_fd[keep]).max() < 1e-6


class _WithSensitivity:
    """Hooke with a per-point start sensitivity S (the implicit Hujeux interface), so the
    ``use_S`` branch of the kernels is exercised by a cheap law."""

    def __init__(self, law, seed):
        self.law, self.rng = law, np.random.default_rng(seed)

    def update_with_start_sensitivity(self, sigma_n, state_n, d_eps):
        sigma, T, state = self.law.update(sigma_n, state_n, d_eps)
        S = np.eye(9).reshape(3, 3, 3, 3) + 0.1 * self.rng.standard_normal((len(sigma), 3, 3, 3, 3))
        return sigma, T, state, S


@pytest.mark.parametrize("law_kind", ["C", "S", "none"])
@pytest.mark.parametrize("rate", [r for r in JIT_RATES if r != "small"])
def test_in_plane_and_deferred_tangent_are_the_same_bits(rate, law_kind):
    """in_plane: the plane-strain entries of A equal the full A's bit for bit, the others are
    zero; defer_tangent: the same P, sigma and A, A computed on its first read only."""
    law, s, _, inc = _law_and_state("hooke", 2, 5)
    if law_kind == "S":
        law = _WithSensitivity(law, 0)
    elif law_kind == "none":  # no C, no S: the identity start sensitivity
        law = _Replay(law)
    grad_u_n, grad_u = _gradients("rotation", 2, inc, 5)
    full = update_stress(grad_u_n, grad_u, s, {}, law, rate)
    if law_kind == "S":
        law.rng = np.random.default_rng(0)  # the same S again
    plane = update_stress(grad_u_n, grad_u, s, {}, law, rate, in_plane=True, defer_tangent=True)
    assert callable(plane.tangent)  # not computed yet
    assert np.array_equal(plane.P, full.P) and np.array_equal(plane.sigma, full.sigma)
    A = plane.A
    assert not callable(plane.tangent) and plane.A is A  # computed once
    assert np.array_equal(A[:, :2, :2, :2, :2], full.A[:, :2, :2, :2, :2])
    outside = np.ones((3, 3, 3, 3), bool)
    outside[:2, :2, :2, :2] = False
    assert np.all(A[:, outside] == 0.0) and np.any(full.A[:, outside] != 0.0)
    # 3D gradients: in_plane keeps the full tangent
    law3, s3, _, _ = _law_and_state("hooke", 3, 5)
    g_n, g = _gradients("moderate", 3, 0.01, 5)
    a3 = update_stress(g_n, g, s3, {}, law3, rate, in_plane=True).A
    assert np.array_equal(a3, update_stress(g_n, g, s3, {}, law3, rate).A)
