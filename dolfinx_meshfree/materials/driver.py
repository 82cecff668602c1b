"""Material-point driver: strain-, stress- or mixed-controlled paths at one point.

A path step prescribes the strain increment through a linear map of a few unknowns,
``d_eps = A x + b`` (Voigt order xx, yy, zz, xy, xz, yz, tensor shear), and closes the
unknowns with stress conditions ``G sigma = target`` (a Newton loop on x that uses the law's
tangent; a step that does not converge is halved, up to 6 times). Every law of
:mod:`dolfinx_meshfree.materials` works (interface of ``hooke.py``). The T1-T6 loadings of
``hujeux-law.md`` are the functions of :data:`PATHS`, each with its own parameter dataclass
(field names are the ``--set`` keys of ``dolfinx-meshfree study material``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError, NewtonDivergence

log = logging.getLogger(__name__)

__all__ = [
    "PATHS",
    "BiaxialPlaneStrain",
    "IsotropicCycle",
    "SimpleShearCyclic",
    "TriaxialDrained",
    "TriaxialUndrained",
    "TriaxialUndrainedCyclic",
    "run_controlled",
    "triangle_signal",
    "voigt_tangent",
]

Array = npt.NDArray[np.float64]
_VOIGT = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _to_tensor(v: Array) -> Array:
    """Voigt (..., 6) tensor components -> symmetric (..., 3, 3)."""
    t = np.zeros(v.shape[:-1] + (3, 3))
    for c, (i, j) in enumerate(_VOIGT):
        t[..., i, j] = v[..., c]
        t[..., j, i] = v[..., c]
    return t


def _to_voigt(t: Array) -> Array:
    """Symmetric (..., 3, 3) -> Voigt (..., 6) tensor components."""
    return np.stack([t[..., i, j] for i, j in _VOIGT], axis=-1)


def voigt_tangent(D: Array) -> Array:
    """D sigma_voigt / d eps_voigt (6, 6) from D (3, 3, 3, 3); shear columns sum ij and ji."""
    out = np.zeros((6, 6))
    for a, (i, j) in enumerate(_VOIGT):
        for b, (k, m) in enumerate(_VOIGT):
            out[a, b] = D[i, j, k, m] + (D[i, j, m, k] if k != m else 0.0)
    return out


def triangle_signal(t: Array, t_peak: float, period: float, first_sign: float = 1.0) -> Array:
    """Triangular signal: 0 at t=0, first_sign at t_peak, then -+1 alternating every period/2."""
    t = np.asarray(t, dtype=float)
    half = 0.5 * period
    ramp = t / t_peak
    after = (t - t_peak) / half  # number of half-periods since the first peak
    k = np.floor(after)
    frac = after - k
    sign = np.where(k % 2 == 0, 1.0, -1.0)
    tri = sign * (1.0 - 2.0 * frac)
    return first_sign * np.where(t <= t_peak, ramp, tri)


def run_controlled(
    law,
    sigma0: Array,
    times: Array,
    A: Array,
    b_incs: Array,
    G: Array,
    targets: Array,
    state0: dict[str, Array] | None = None,
    tol: float = 1e-5,
    max_iter: int = 30,
    accept_tol: float = 1e-3,
) -> dict[str, Array]:
    """Run a controlled path at one point (module docstring).

    Args:
        law: A constitutive law (``initial_state``, ``update``).
        sigma0: Initial stress (3, 3) [Pa].
        times: Times of the load steps (nsteps,), the first is the initial state.
        A: (6, m) map of the m unknowns to the strain increment.
        b_incs: (nsteps, 6) prescribed part of each strain increment (row 0 unused).
        G: (m, 6) stress conditions.
        targets: (nsteps, m) stress targets [Pa] (row 0 unused).
        state0: Initial internal variables (default ``law.initial_state``).
        tol: Newton tolerance on |G sigma - target| relative to the path's stress scale (max of
            |sigma0|, |targets|, current |sigma|); explicit
            sub-stepping makes sigma(d_eps) jump by ~1e-6 relative where the sub-step count
            changes, so do not ask for much less than 1e-5.
        max_iter: Newton iterations before the step is halved.
        accept_tol: a step that still misses ``tol`` after 6 halvings (sigma(d_eps) jumps
            where the traction cap acts, near p' = 0) is accepted if its best residual is
            below ``accept_tol`` * scale. With one unknown, a bracket that collapses onto a
            jump of the response (snap-through at an undrained instability) is accepted at
            once. Both are counted in one logged warning; the largest accepted relative
            residual is returned as ``max_residual``.

    Returns:
        ``{"t": (nsteps,), "eps": (nsteps, 6), "sig": (nsteps, 6), "states": list,
        "max_residual": float}`` with Voigt tensor components; ``states`` holds each step's
        committed state.

    Raises:
        NewtonDivergence: a step did not converge after 6 halvings.
    """
    nsteps = len(times)
    m = A.shape[1]
    sig = np.asarray(sigma0, dtype=float)[None].copy()
    state = law.initial_state(sig) if state0 is None else state0
    eps = np.zeros(6)
    out_eps, out_sig, states = [eps.copy()], [_to_voigt(sig[0])], [state]

    worst = [0.0, 0]  # largest accepted relative residual, number of such steps
    path_scale = max(np.abs(sigma0).max(), np.abs(targets).max() if targets.size else 0.0, 1.0)

    def solve(sig, state, b, target, depth):
        x = np.zeros(m)
        scale = max(np.abs(sig).max(), np.abs(target).max() if m else 0.0, path_scale)
        best = (np.inf, None)
        for _ in range(max_iter):
            d_eps = _to_tensor(A @ x + b)[None]
            s_new, D, st_new = law.update(sig, state, d_eps)
            res = G @ _to_voigt(s_new[0]) - target
            r_max = np.abs(res).max() if m else 0.0
            if r_max < best[0]:
                best = (r_max, (s_new, st_new, A @ x + b))
            if m == 0 or r_max <= tol * scale:
                return s_new, st_new, A @ x + b
            J = G @ voigt_tangent(D[0]) @ A
            try:
                x = x - np.linalg.solve(J, res)
            except np.linalg.LinAlgError:
                break
        if m == 1:  # one unknown: safeguarded bracketing (kinks, softening, liquefaction)
            found = _bracket(law, sig, state, A, b, G, target, tol * scale)
            if found is not None:
                if found[3] > tol * scale:  # sigma(x) jumps across the target: snap-through
                    log.debug("material driver: snap-through, residual %.3g Pa", found[3])
                    worst[0] = max(worst[0], found[3] / scale)
                    worst[1] += 1
                return found[:3]
        if depth >= 6:
            if best[0] <= accept_tol * scale:
                log.debug("material driver: step accepted at residual %.3g Pa", best[0])
                worst[0] = max(worst[0], best[0] / scale)
                worst[1] += 1
                return best[1]
            raise NewtonDivergence(
                f"material driver: no convergence (residual {np.abs(res).max():.3g} Pa) after "
                "6 step halvings; use more --set steps."
            )
        mid_target = 0.5 * (G @ _to_voigt(sig[0]) + target)
        s1, st1, e1 = solve(sig, state, 0.5 * b, mid_target, depth + 1)
        s2, st2, e2 = solve(s1, st1, 0.5 * b, target, depth + 1)
        return s2, st2, e1 + e2

    for n in range(1, nsteps):
        sig, state, de = solve(sig, state, b_incs[n], targets[n], 0)
        eps = eps + de
        out_eps.append(eps.copy())
        out_sig.append(_to_voigt(sig[0]))
        states.append(state)
    if worst[1]:
        log.warning(
            "material driver: %d steps missed the stress target (snap-through or jumps of the "
            "sub-stepped response); largest residual %.2g of the stress scale %.3g Pa",
            worst[1], worst[0], path_scale,
        )  # fmt: skip
    return {
        "t": np.asarray(times, dtype=float),
        "eps": np.array(out_eps),
        "sig": np.array(out_sig),
        "states": states,
        "max_residual": worst[0],
    }


def _bracket(law, sig, state, A, b, G, target, atol, x_max=0.05):
    """Solve a one-unknown step by bracketing then Illinois regula falsi.

    The unknown x (a strain increment) is searched in +-1e-7 * 2^k up to ``x_max``. Returns
    (sigma, state, d_eps, |residual|), or None without a sign change. When the bracket
    collapses onto a jump of the response (a material instability under stress control:
    the target stress cannot be reached continuously), the side with the smaller residual
    is returned, its residual reported so the caller can flag the snap-through.
    """

    def res(x):
        s_new, _, st_new = law.update(sig, state, _to_tensor(A[:, 0] * x + b)[None])
        return (G @ _to_voigt(s_new[0]) - target)[0], s_new, st_new, A[:, 0] * x + b

    r0 = res(0.0)
    if abs(r0[0]) <= atol:
        return r0[1], r0[2], r0[3], abs(r0[0])
    lo = hi = None
    step = 1e-7
    while step <= x_max and lo is None:
        for x in (step, -step):
            rx = res(x)
            if abs(rx[0]) <= atol:
                return rx[1], rx[2], rx[3], abs(rx[0])
            if np.sign(rx[0]) != np.sign(r0[0]):
                lo, hi = (0.0, r0), (x, rx)
                break
        step *= 2.0
    if lo is None:
        return None
    (xa, ra), (xb, rb) = lo, hi
    fa, fb = ra[0], rb[0]
    side = 0
    for _ in range(200):
        xc = (xa * fb - xb * fa) / (fb - fa)
        if not (min(xa, xb) < xc < max(xa, xb)):
            xc = 0.5 * (xa + xb)
        rc = res(xc)
        if abs(rc[0]) <= atol:
            return rc[1], rc[2], rc[3], abs(rc[0])
        if np.sign(rc[0]) == np.sign(rb[0]):
            xb, rb, fb = xc, rc, rc[0]
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            xa, ra, fa = xc, rc, rc[0]
            if side == 1:
                fb *= 0.5
            side = 1
        if abs(xb - xa) <= 1e-12 * max(abs(xa), abs(xb), 1e-9):
            break
    best = ra if abs(ra[0]) <= abs(rb[0]) else rb
    return best[1], best[2], best[3], abs(best[0])


# --------------------------------------------------------------------------- paths (T1-T6)
@dataclass(frozen=True)
class TriaxialDrained:
    """Loading of the ``TriaxialDrained`` path (T1); fields are the ``--set`` keys.

    Drained triaxial compression (T1): isotropic p0, then eps_zz to -eps_max at sigma_xx =
    sigma_yy = -p0. Keys: p0 [Pa, > 0 magnitude], eps_max [-], steps [-].
    """

    p0: float = 100e3
    eps_max: float = 0.2
    steps: int = 2000


@dataclass(frozen=True)
class TriaxialUndrained:
    """Loading of the ``TriaxialUndrained`` path (T5); fields are the ``--set`` keys.

    Undrained triaxial compression (T5, incompressible water: eps_v = 0): isotropic p0,
    then eps_zz to -eps_max with eps_xx = eps_yy = -eps_zz/2 (effective stresses written).
    Keys: p0 [Pa], eps_max [-], steps [-].
    """

    p0: float = 50e3
    eps_max: float = 0.02
    steps: int = 1000


@dataclass(frozen=True)
class TriaxialUndrainedCyclic:
    """Loading of the ``TriaxialUndrainedCyclic`` path (T6); fields are the ``--set`` keys.

    Undrained cyclic triaxial (T6, code_aster wtnv134a): isotropic p0, eps_v = 0, total
    lateral stress fixed, axial stress increment d_sigma_zz = first_sign * amplitude *
    triangle(t) (tension positive): 0 at t=0, first_sign * amplitude at t_peak, then
    alternating every period/2, to t_end. wtnv134a starts with an axial *extension*
    (its pressure multiplier on the top face is -15 kPa at t = 10 s): first_sign = +1; give
    -1 for compression first. Keys: p0 [Pa], amplitude [Pa], period [s], t_peak [s],
    t_end [s], first_sign (+1 or -1), steps [-].
    """

    p0: float = 30e3
    amplitude: float = 15e3
    period: float = 20.0
    t_peak: float = 10.0
    t_end: float = 55.0
    first_sign: float = 1.0
    steps: int = 4400


@dataclass(frozen=True)
class IsotropicCycle:
    """Loading of the ``IsotropicCycle`` path (T2); fields are the ``--set`` keys.

    Drained isotropic loading/unloading (T2): mean stress through the values of p_path
    [Pa, magnitudes, first = initial state], steps per branch. Keys: p_path, steps.
    """

    p_path: tuple[float, ...] = (100e3, 300e3, 100e3, 340e3)
    steps: int = 400


@dataclass(frozen=True)
class SimpleShearCyclic:
    """Loading of the ``SimpleShearCyclic`` path (T3); fields are the ``--set`` keys.

    Drained cyclic simple shear at constant normal stresses -p0 (T3): tensor shear strain
    eps_xy = amplitude * triangle(t) with first peak first_sign*amplitude at t_peak, then
    alternating every period/2 (T3: 0 -> -A at t=10 -> +A at 30 -> -A at 50). Keys: p0 [Pa],
    amplitude [-], period [s], t_peak [s], t_end [s], first_sign (-1 or 1), steps [-].
    """

    p0: float = 50e3
    amplitude: float = 2e-3
    period: float = 40.0
    t_peak: float = 10.0
    t_end: float = 50.0
    first_sign: float = -1.0
    steps: int = 1000


@dataclass(frozen=True)
class BiaxialPlaneStrain:
    """Loading of the ``BiaxialPlaneStrain`` path (T4); fields are the ``--set`` keys.

    Drained plane-strain biaxial compression (T4): isotropic p0, then eps_yy to -eps_max,
    sigma_xx = -p0, eps_zz = 0 (sigma_zz free). Keys: p0 [Pa], eps_max [-], steps [-].
    """

    p0: float = 100e3
    eps_max: float = 0.2
    steps: int = 2000


def _check_positive(**values: float) -> None:
    for key, v in values.items():
        if not v > 0:
            raise InputError(f"--set {key}={v}: must be > 0.")


def triaxial_drained(law, prm: TriaxialDrained) -> dict[str, Array]:
    """T1 path (see :class:`TriaxialDrained`)."""
    _check_positive(p0=prm.p0, eps_max=prm.eps_max, steps=prm.steps)
    t = np.linspace(0.0, 1.0, prm.steps + 1)
    A = np.zeros((6, 2))
    A[0, 0] = A[1, 1] = 1.0
    b = np.zeros((len(t), 6))
    b[1:, 2] = -prm.eps_max / prm.steps
    G = A.T.copy()
    return run_controlled(law, -prm.p0 * np.eye(3), t, A, b, G, np.full((len(t), 2), -prm.p0))


def triaxial_undrained(law, prm: TriaxialUndrained) -> dict[str, Array]:
    """T5 path (see :class:`TriaxialUndrained`)."""
    _check_positive(p0=prm.p0, eps_max=prm.eps_max, steps=prm.steps)
    t = np.linspace(0.0, 1.0, prm.steps + 1)
    b = np.zeros((len(t), 6))
    de = -prm.eps_max / prm.steps
    b[1:, 2] = de
    b[1:, 0] = b[1:, 1] = -0.5 * de
    return run_controlled(
        law, -prm.p0 * np.eye(3), t, np.zeros((6, 0)), b, np.zeros((0, 6)), np.zeros((len(t), 0))
    )


def triaxial_undrained_cyclic(law, prm: TriaxialUndrainedCyclic) -> dict[str, Array]:
    """T6 path (see :class:`TriaxialUndrainedCyclic`)."""
    _check_positive(p0=prm.p0, amplitude=prm.amplitude, period=prm.period, t_peak=prm.t_peak,
                    t_end=prm.t_end, steps=prm.steps)  # fmt: skip
    if prm.first_sign not in (-1.0, 1.0):
        raise InputError(
            f"--set first_sign={prm.first_sign}: give 1 (extension first, as wtnv134a) or -1 "
            "(compression first)."
        )
    t = np.linspace(0.0, prm.t_end, prm.steps + 1)
    A = np.array([[-0.5, -0.5, 1.0, 0.0, 0.0, 0.0]]).T
    G = np.array([[-1.0, 0.0, 1.0, 0.0, 0.0, 0.0]])  # sigma_zz - sigma_xx (total = effective)
    tri = triangle_signal(t, prm.t_peak, prm.period, prm.first_sign)
    target = prm.amplitude * tri[:, None]
    return run_controlled(law, -prm.p0 * np.eye(3), t, A, np.zeros((len(t), 6)), G, target)


def isotropic_cycle(law, prm: IsotropicCycle) -> dict[str, Array]:
    """T2 path (see :class:`IsotropicCycle`): stress-controlled isotropic, no shear strain."""
    _check_positive(steps=prm.steps)
    if len(prm.p_path) < 2 or min(prm.p_path) <= 0:
        raise InputError(f"--set p_path={prm.p_path}: give >= 2 positive pressures [Pa].")
    pairs = zip(prm.p_path[:-1], prm.p_path[1:], strict=True)
    levels = [np.linspace(a, c, prm.steps + 1)[1:] for a, c in pairs]
    p = np.concatenate([[prm.p_path[0]], *levels])
    t = np.arange(len(p), dtype=float) / prm.steps
    A = np.zeros((6, 3))
    A[0, 0] = A[1, 1] = A[2, 2] = 1.0
    return run_controlled(
        law, -prm.p_path[0] * np.eye(3), t, A, np.zeros((len(t), 6)), A.T.copy(),
        -np.repeat(p[:, None], 3, axis=1),
    )  # fmt: skip


def simple_shear_cyclic(law, prm: SimpleShearCyclic) -> dict[str, Array]:
    """T3 path (see :class:`SimpleShearCyclic`)."""
    _check_positive(p0=prm.p0, amplitude=prm.amplitude, period=prm.period, t_peak=prm.t_peak,
                    t_end=prm.t_end, steps=prm.steps)  # fmt: skip
    if prm.first_sign not in (-1.0, 1.0):
        raise InputError(f"--set first_sign={prm.first_sign}: give -1 or 1.")
    t = np.linspace(0.0, prm.t_end, prm.steps + 1)
    gam = prm.amplitude * triangle_signal(t, prm.t_peak, prm.period, prm.first_sign)
    b = np.zeros((len(t), 6))
    b[1:, 3] = np.diff(gam)
    A = np.zeros((6, 3))
    A[0, 0] = A[1, 1] = A[2, 2] = 1.0
    return run_controlled(
        law, -prm.p0 * np.eye(3), t, A, b, A.T.copy(), np.full((len(t), 3), -prm.p0)
    )


def biaxial_plane_strain(law, prm: BiaxialPlaneStrain) -> dict[str, Array]:
    """T4 path (see :class:`BiaxialPlaneStrain`)."""
    _check_positive(p0=prm.p0, eps_max=prm.eps_max, steps=prm.steps)
    t = np.linspace(0.0, 1.0, prm.steps + 1)
    A = np.zeros((6, 1))
    A[0, 0] = 1.0
    b = np.zeros((len(t), 6))
    b[1:, 1] = -prm.eps_max / prm.steps
    return run_controlled(
        law, -prm.p0 * np.eye(3), t, A, b, A.T.copy(), np.full((len(t), 1), -prm.p0)
    )


#: path name -> (parameter dataclass, runner(law, params) -> history)
PATHS: dict[str, tuple[type, Callable]] = {
    "biaxial-plane-strain": (BiaxialPlaneStrain, biaxial_plane_strain),
    "isotropic-cycle": (IsotropicCycle, isotropic_cycle),
    "simple-shear-cyclic": (SimpleShearCyclic, simple_shear_cyclic),
    "triaxial-drained": (TriaxialDrained, triaxial_drained),
    "triaxial-undrained": (TriaxialUndrained, triaxial_undrained),
    "triaxial-undrained-cyclic": (TriaxialUndrainedCyclic, triaxial_undrained_cyclic),
}
