"""Incremental (hypoelastic) stress update at quadrature points, thesis (3.53)-(3.62).

:func:`update_stress` takes the displacement gradients at the start of the step and at the
current Newton iterate, the effective Cauchy stress of the start of the step, the law's state
and a law with the :mod:`dolfinx_meshfree.materials` interface, and returns the effective first
Piola-Kirchhoff stress ``P' = J sigma' F^-T`` (the stress the total-Lagrangian residual
(3.115) uses: ``int S' : dE(v) = int P' : Grad v``), its consistent tangent
``A = dP'/dGrad u`` and the updated effective Cauchy stress and state.

Rates (``rate=``):

* ``"small"``: linearised kinematics, ``sigma' = law(sigma'_n, sym Grad(Delta u))``,
  ``P' = sigma'``.
* ``"jaumann"``: thesis (3.53)-(3.55) on the start-of-step configuration:
  ``sigma' = law(sigma'_n + dw sigma'_n - sigma'_n dw, Delta E)`` with ``h = Grad(Delta u)
  F_n^-1``, ``dw = skew h`` and ``Delta E = sym h + h^T h / 2`` (see
  :func:`~dolfinx_meshfree.physics.kinematics.start_of_step_increment` for why the quadratic
  term (3.48) is kept).
* ``"hughes-winget"``: mid-step increments and the Cayley rotation
  ``sigma' = law(Q sigma'_n Q^T, sym G)`` [HUG 80b] (not in the thesis).
* ``"green-naghdi"``: rotation increment of the polar decomposition ``dR = R R_n^T``,
  ``sigma' = law(dR sigma'_n dR^T, Q_h sym(G) Q_h^T)`` with ``Q_h = R R_{n+1/2}^T`` rotating the
  mid-step strain increment into the end-of-step frame (3.39); our algorithm, the thesis gives
  none.
* ``"ul-plain"``: updated Lagrangian without objective rate (3.56)-(3.58):
  ``S = law(sigma'_n, Delta E)`` on Omega_n, ``sigma' = f S f^T / det f`` with ``f = F F_n^-1``.
  Deviation: (3.56) uses the linearised Delta eps; we use the full Delta E (3.46) so the scheme
  is objective.
* ``"tl-incremental"``: total Lagrangian incremental (3.59)-(3.62):
  ``S'_n = J_n F_n^-1 sigma'_n F_n^-T``, ``S' = law(S'_n, E - E_n)``, ``P' = F S'``. With Hooke this
  is St Venant-Kirchhoff (see the Sidoroff caveat, L8760-8767).

Measured behaviour (tests/physics/test_material_point.py, E = 250 kPa, nu = 0):

* rigid full turn in 50 steps, stress-free: every finite rate stays at round-off (<= 1e-15 E);
  ``"small"`` does not (rotation read as strain).
* rigid turn with a pre-stress: hughes-winget, green-naghdi, ul-plain and tl-incremental rotate
  it exactly; the explicit first-order rotation of (3.54) (``"jaumann"``) is not
  norm-preserving and amplifies the pre-stress ~4.3x over a turn at 7.2 deg/step (first-order
  convergent: 17 % error at 400 steps/turn). Prefer ``"hughes-winget"`` when large rotations
  meet large initial stresses (e.g. gravity).
* biaxial / isochoric: jaumann and ul-plain converge at first order, hughes-winget and
  green-naghdi at second order; simple shear: jaumann -> mu sin(gamma) (oscillates),
  green-naghdi -> Dienes's monotone solution.
* hughes-winget and green-naghdi need a rotation increment below 180 deg per step (Cayley
  transform, F_n + F invertible).

Tangent note: the laws return ``T = d sigma / d d_eps`` at fixed start stress, but the rotated
start stress of the objective rates depends on Grad u too. The chain rule needs
``d sigma / d sigma_start``: a law with ``update_with_start_sensitivity(sigma_n, state_n,
d_eps) -> (sigma, T, state, S)`` gives it per point (S (nq, 3, 3, 3, 3), or None; the
implicit Hujeux law: the exact derivative of its backward-Euler system); when the law
exposes a constant elastic tensor ``law.C`` (Hooke, Drucker-Prager) we use ``T : C^-1``,
exact for every law whose result depends on (sigma_start, d_eps) only through the trial
stress sigma_start + C : d_eps (elastic and perfectly plastic return mappings); otherwise
(e.g. explicit Hujeux) the identity, exact in elastic steps and an approximation in plastic
ones.

Back ends (``backend=``): ``"numba"`` (the default) runs ``"small"``, ``"jaumann"`` and
``"hughes-winget"`` through the compiled per-point kernels of
:mod:`~dolfinx_meshfree.physics._stress_jit`: the same formulas on 3x3 blocks, without the
(nq, 3, 3, 3, 3) chain-rule temporaries (only the returned A has that size); the law is still
called once on the whole batch, between the two compiled stages. The other rates, and every
rate when numba is not installed, run the numpy code below, which stays the reference the
tests compare against (``backend="numpy"``): P', A and sigma' agree to ~1e-15 relative for the
same law output; the strain increment handed to the law agrees to round-off of F (it cancels,
see :mod:`~dolfinx_meshfree.physics._stress_jit`), which a sensitive law such as Hujeux
amplifies to 1e-11-1e-9. Measured with ``python -m dolfinx_meshfree.bench stress``: the update
without the law is ~6-7x faster (1324 points: ~9 ms -> ~1.3 ms CPU).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.physics.kinematics import (
    deformation_gradient,
    embed_gradient,
    green_lagrange,
    hughes_winget_increment,
    polar_decomposition,
    polar_rotation_derivative,
    start_of_step_increment,
)

try:  # numba is a declared dependency; without it every rate runs the numpy reference
    from dolfinx_meshfree.physics import _stress_jit
except ImportError:  # pragma: no cover
    _stress_jit = None

__all__ = ["BACKENDS", "JIT_RATES", "RATES", "StressUpdate", "update_stress"]

Array = npt.NDArray[np.float64]

RATES = ("small", "jaumann", "hughes-winget", "green-naghdi", "ul-plain", "tl-incremental")

#: Values of ``update_stress(..., backend=)``.
BACKENDS = ("numba", "numpy")

#: Rates with a compiled kernel (:mod:`~dolfinx_meshfree.physics._stress_jit`).
JIT_RATES = ("small", "jaumann", "hughes-winget")

_I3 = np.eye(3)


class Law(Protocol):
    """Pointwise constitutive law (see :mod:`dolfinx_meshfree.materials.hooke`)."""

    def update(
        self, sigma_n: Array, state_n: dict[str, Any], d_eps: Array
    ) -> tuple[Array, Array, dict[str, Any]]:
        """Return (sigma, d sigma/d d_eps (nq, 3, 3, 3, 3), new_state)."""
        ...


@dataclass(frozen=True)
class StressUpdate:
    """Result of :func:`update_stress` at nq points (all SI, Pa, compression negative).

    Attributes:
        P: Effective first Piola-Kirchhoff stress P' = J sigma' F^-T, (nq, 3, 3); for
            ``rate="small"`` P' = sigma'. The residual flux is ``P[:, :d, :d]``.
        A: Consistent tangent A_iJkL = dP'_iJ / d(Grad u)_kL, (nq, 3, 3, 3, 3); plane strain
            uses ``A[:, :2, :2, :2, :2]``. Built from ``tangent`` on first read when that is
            a function (``update_stress(..., defer_tangent=True)``).
        sigma: Effective Cauchy stress at the end of the step, (nq, 3, 3) (keeps sigma_zz).
        state: The law's new state (commit it only when the step is accepted).
        F: Current deformation gradient, (nq, 3, 3) (identity for ``rate="small"``).
        tangent: A itself, or the function that computes it (called once, by :attr:`A`).
    """

    P: Array
    tangent: Array | Callable[[], Array]
    sigma: Array
    state: dict[str, Any]
    F: Array

    @property
    def A(self) -> Array:  # noqa: N802 (the tangent's symbol)
        """The consistent tangent (computed on first read if it was deferred)."""
        if callable(self.tangent):
            object.__setattr__(self, "tangent", self.tangent())  # the law's T is released
        return self.tangent


def _lmul(M: Array, X: Array) -> Array:
    """(M X)_ij,kl = M_ia X_aj,kl (batched matmul)."""
    nq = X.shape[0]
    return (M @ X.reshape(nq, 3, 27)).reshape(nq, 3, 3, 3, 3)


def _rmul(X: Array, M: Array) -> Array:
    """(X M)_ij,kl = X_ia,kl M_aj (batched matmul)."""
    nq = X.shape[0]
    Xt = np.ascontiguousarray(X.transpose(0, 1, 3, 4, 2)).reshape(nq, 27, 3)
    return (Xt @ M).reshape(nq, 3, 3, 3, 3).transpose(0, 1, 4, 2, 3)


def _ddot(T: Array, X: Array) -> Array:
    """(T : X)_ij,kl = T_ijab X_ab,kl (batched matmul)."""
    nq = X.shape[0]
    T9 = np.broadcast_to(T, (nq, 3, 3, 3, 3)).reshape(nq, 9, 9)
    return (T9 @ X.reshape(nq, 9, 9)).reshape(nq, 3, 3, 3, 3)


def _tr(X: Array) -> Array:
    """Transpose of the first index pair of a derivative array."""
    return np.swapaxes(X, 1, 2)


def _sym(X: Array) -> Array:
    return 0.5 * (X + _tr(X))


def _skew(X: Array) -> Array:
    return 0.5 * (X - _tr(X))


def _t(M: Array) -> Array:
    return np.swapaxes(M, 1, 2)


def _right_factor(M: Array) -> Array:
    """d(dH M)_ij/dH_kL = delta_ik M_Lj, (nq, 3, 3, 3, 3)."""
    out = np.zeros((M.shape[0], 3, 3, 3, 3))
    for i in range(3):  # fixed tensor axis, not a point loop
        out[:, i, :, i, :] = _t(M)
    return out


def _first_piola(F: Array, sigma: Array, dsigma: Array) -> tuple[Array, Array]:
    """P = J sigma F^-T and dP/dH from dsigma/dH.

    A_iJkL = P_iJ Fi_Lk + J dsigma_imkL Fi_Jm - P_iL Fi_Jk.
    """
    Fi = np.linalg.inv(F)
    J = np.linalg.det(F)
    P = J[:, None, None] * sigma @ _t(Fi)
    A = (
        np.einsum("qij,qlk->qijkl", P, Fi)
        + J[:, None, None, None, None] * _rmul(dsigma, _t(Fi))
        - np.einsum("qil,qjk->qijkl", P, Fi)
    )
    return P, A


@functools.lru_cache(maxsize=32)
def _pinv9(C_bytes: bytes) -> Array:
    """Pseudo-inverse of a 9x9 elastic matrix given by its bytes.

    Cached by value: the laws' ``C`` property rebuilds C on every call, and the SVD of ``pinv``
    (~50 us) would be a few per cent of a compiled update of a thousand points.
    """
    Cinv = np.linalg.pinv(np.frombuffer(C_bytes, dtype=np.float64).reshape(9, 9))
    Cinv.flags.writeable = False  # shared between calls
    return Cinv


def _compliance(law: Law) -> Array | None:
    """C^-1 as a 9x9 matrix (pseudo-inverse: C acts on symmetric tensors), None without ``C``."""
    C = getattr(law, "C", None)
    if C is None:
        return None
    return _pinv9(np.ascontiguousarray(C, dtype=np.float64).tobytes())


def _law_update(law: Law, sigma_n: Array, state_n: dict, d_eps: Array) -> tuple:
    """(sigma, T, state, S): the law's update and its per-point d sigma / d sigma_start.

    S comes from ``law.update_with_start_sensitivity`` when the law has it (implicit Hujeux:
    the exact derivative of its backward-Euler system), else None (the caller then uses
    T : C^-1 or the identity).
    """
    method = getattr(law, "update_with_start_sensitivity", None)
    if method is None:
        return (*law.update(sigma_n, state_n, d_eps), None)
    return method(sigma_n, state_n, d_eps)


def _start_sensitivity(law: Law, T: Array, dsig_start: Array, S: Array | None = None) -> Array:
    """Stress change from a change of the rotated start stress: S, (T : C^-1) or identity."""
    if S is not None:
        return _ddot(np.asarray(S, dtype=np.float64), dsig_start)
    Cinv = _compliance(law)
    if Cinv is None:
        return dsig_start
    return _ddot(np.einsum("qijab,abkl->qijkl", T, Cinv.reshape(3, 3, 3, 3)), dsig_start)


def _jaumann(F_n, F, sigma_n, state_n, law):
    h, d_eps, d_omega = start_of_step_increment(F_n, F)
    dh = _right_factor(np.linalg.inv(F_n))
    dd_eps = _sym(_lmul(_t(_I3 + h), dh))  # d(Delta E) = sym(f^T dh)
    dd_omega = _skew(dh)
    sig_rot = sigma_n + d_omega @ sigma_n - sigma_n @ d_omega
    dsig_rot = _rmul(dd_omega, sigma_n) - _lmul(sigma_n, dd_omega)
    sigma, T, state, S = _law_update(law, sig_rot, state_n, d_eps)
    return sigma, _ddot(T, dd_eps) + _start_sensitivity(law, T, dsig_rot, S), state


def _mid_step(F_n, F):
    """Hughes-Winget increments and d(sym G)/dH, d(skew G)/dH, dQ/dH."""
    G, d_eps, d_omega, Q = hughes_winget_increment(F_n, F)
    M = np.linalg.inv(0.5 * (F_n + F))
    dG = _right_factor(M) - 0.5 * np.einsum("qik,qlj->qijkl", G, M)
    dd_omega = _skew(dG)
    Ainv = np.linalg.inv(_I3 - 0.5 * d_omega)
    dQ = 0.5 * _rmul(_lmul(Ainv, dd_omega), Q + _I3)
    return d_eps, Q, _sym(dG), dQ


def _hughes_winget(F_n, F, sigma_n, state_n, law):
    d_eps, Q, dd_eps, dQ = _mid_step(F_n, F)
    X = _rmul(dQ, sigma_n @ _t(Q))
    sigma, T, state, S = _law_update(law, Q @ sigma_n @ _t(Q), state_n, d_eps)
    return sigma, _ddot(T, dd_eps) + _start_sensitivity(law, T, X + _tr(X), S), state


def _green_naghdi(F_n, F, sigma_n, state_n, law):
    d_eps, _, dd_eps, _ = _mid_step(F_n, F)
    R_n = polar_decomposition(F_n)[0]
    R, _, V, s = polar_decomposition(F)
    R_m, _, V_m, s_m = polar_decomposition(0.5 * (F_n + F))
    dR = polar_rotation_derivative(R, V, s)
    dR_m = 0.5 * polar_rotation_derivative(R_m, V_m, s_m)  # dF_mid = dH / 2
    dRot = R @ _t(R_n)
    ddRot = _rmul(dR, _t(R_n))
    Qh = R @ _t(R_m)
    dQh = _rmul(dR, _t(R_m)) + _lmul(R, _tr(dR_m))
    eps_rot = Qh @ d_eps @ _t(Qh)
    Y = _rmul(dQh, d_eps @ _t(Qh))
    deps_rot = Y + _tr(Y) + _rmul(_lmul(Qh, dd_eps), _t(Qh))
    X = _rmul(ddRot, sigma_n @ _t(dRot))
    sigma, T, state, S = _law_update(law, dRot @ sigma_n @ _t(dRot), state_n, eps_rot)
    return sigma, _ddot(T, deps_rot) + _start_sensitivity(law, T, X + _tr(X), S), state


def _ul_plain(F_n, F, sigma_n, state_n, law):
    h, _, _ = start_of_step_increment(F_n, F)
    f = _I3 + h
    df = _right_factor(np.linalg.inv(F_n))
    d_E = 0.5 * (_t(f) @ f - _I3)
    dd_E = _sym(_lmul(_t(f), df))
    S, T, state = law.update(sigma_n, state_n, d_E)
    j = np.linalg.det(f)
    fi = np.linalg.inv(f)
    sigma = f @ S @ _t(f) / j[:, None, None]
    dlogj = np.einsum("qba,qabkl->qkl", fi, df)  # dj/j
    X = _rmul(df, S @ _t(f))
    dS = _ddot(T, dd_E)
    dsigma = (X + _tr(X) + _rmul(_lmul(f, dS), _t(f))) / j[:, None, None, None, None] - np.einsum(
        "qij,qkl->qijkl", sigma, dlogj
    )
    return sigma, dsigma, state


def _tl_incremental(F_n, F, sigma_n, state_n, law):
    Fi_n = np.linalg.inv(F_n)
    J_n = np.linalg.det(F_n)
    S_n = J_n[:, None, None] * Fi_n @ sigma_n @ _t(Fi_n)
    S, T, state = law.update(S_n, state_n, green_lagrange(F) - green_lagrange(F_n))
    P = F @ S
    dE = _sym(np.einsum("qka,bl->qabkl", F, _I3))  # dE_ab/dH_kL = sym(F_ka delta_bL)
    A = np.einsum("ik,qlj->qijkl", _I3, S) + _lmul(F, _ddot(T, dE))
    J = np.linalg.det(F)
    sigma = P @ _t(F) / J[:, None, None]
    return P, A, sigma, state


# Placeholder C^-1 when the law has none; read-only like the cached ones, so the kernels
# compile a single specialisation for both cases.
_NO_C = np.zeros((9, 9))
_NO_C.flags.writeable = False
_NO_S = np.zeros((1, 3, 3, 3, 3))  # placeholder per-point S (law without one)
_NO_S.flags.writeable = False

_JIT_STAGES = {
    "jaumann": ("jaumann_inputs", "jaumann_tangent"),
    "hughes-winget": ("hughes_winget_inputs", "hughes_winget_tangent"),
}


def _compiled(F_n, F, sigma_n, state_n, law, rate, dim=3, defer=False):
    """Compiled objective-rate update: stage 1 (law inputs), law on the batch, stage 2 (P, A).

    The law is a Python object, so it cannot be called from inside the kernels. Stage 1 also
    returns the per-point kinematics stage 2 needs, a small (nq, m, 3, 3) pack; stage 2 forms
    the derivative pieces point by point (see :mod:`~dolfinx_meshfree.physics._stress_jit`).
    ``dim = 2``: A only for the in-plane indices (the rest zero; the in-plane entries are
    those of ``dim = 3`` bit for bit). ``defer``: P now (``first_piola``, the same bits),
    and A returned as a function that runs stage 2 when called.
    """
    inputs, tangent = (getattr(_stress_jit, name) for name in _JIT_STAGES[rate])
    sig_rot, d_eps, kin = inputs(F_n, F, sigma_n)
    sigma, T, state, S = _law_update(law, sig_rot, state_n, d_eps)
    sigma = np.asarray(sigma, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)  # a broadcast view (Hooke) is read in place, not copied
    Cinv = _compliance(law)
    use_C = Cinv is not None
    use_S = S is not None
    S = np.asarray(S, dtype=np.float64) if use_S else _NO_S
    args = (F, kin, sigma_n, sigma, T, Cinv if use_C else _NO_C, use_C, S, use_S, dim)
    if defer:
        return _stress_jit.first_piola(F, sigma), lambda: tangent(*args)[1], sigma, state
    P, A = tangent(*args)
    return P, A, sigma, state


def update_stress(
    grad_u_n: Array,
    grad_u: Array,
    sigma_n: Array,
    state_n: dict[str, Any],
    law: Law,
    rate: str = "jaumann",
    backend: str = "numba",
    in_plane: bool = False,
    defer_tangent: bool = False,
) -> StressUpdate:
    """Update the effective stress over one step and return P', dP'/dGrad u, sigma', state.

    Thesis (3.53)-(3.62); the rates are described in the module docstring. Pure: nothing is
    mutated, the caller commits ``state`` and ``sigma`` when the step converges.

    Args:
        grad_u_n: Grad u at the start of the step (converged), (nq, d, d), d in {2, 3}.
        grad_u: Grad u at the current iterate, (nq, d, d).
        sigma_n: Effective Cauchy stress sigma'_n at the start of the step, (nq, 3, 3) [Pa].
        state_n: Internal variables of the law at the start of the step.
        law: Object with ``update(sigma_n, state_n, d_eps) -> (sigma, tangent, state)``.
        rate: One of :data:`RATES`.
        backend: ``"numba"`` (default): the compiled kernels for the rates of
            :data:`JIT_RATES`, the numpy code for the others (and for all when numba is
            missing); ``"numpy"``: the numpy reference for every rate. Same formulas, results
            equal to round-off.
        in_plane: With 2D gradients, A only for the indices < 2 (zero elsewhere): the part
            plane strain reads (``A[:, :2, :2, :2, :2]``), about half the cost of the compiled
            tangent stage; those entries are identical bit for bit to the full A. Compiled
            Jaumann and Hughes-Winget only (the other paths compute the full A).
        defer_tangent: Compiled Jaumann and Hughes-Winget: A is computed when
            :attr:`StressUpdate.A` is first read (a residual-only evaluation, e.g. a rejected
            line-search trial or the converged iterate of a Newton step, never pays for it);
            P, sigma and the state are the same bits as without.

    Returns:
        :class:`StressUpdate` with P' (nq, 3, 3), A (nq, 3, 3, 3, 3), sigma' (nq, 3, 3).

    Raises:
        ValueError: Unknown rate or backend, or inconsistent shapes.
    """
    if rate not in RATES:
        raise ValueError(f"Unknown stress rate {rate!r}; choose one of {', '.join(RATES)}.")
    if backend not in BACKENDS:
        raise ValueError(f"Unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}.")
    jit = backend == "numba" and rate in JIT_RATES and _stress_jit is not None
    H_n, H = embed_gradient(grad_u_n), embed_gradient(grad_u)
    sigma_n = np.asarray(sigma_n, dtype=np.float64)
    if H_n.shape != H.shape or sigma_n.shape != H.shape:
        raise ValueError(
            f"Shape mismatch: grad_u_n {np.shape(grad_u_n)}, grad_u {np.shape(grad_u)}, "
            f"sigma_n {sigma_n.shape} (expected (nq, 3, 3))."
        )
    if rate == "small":
        sigma, T, state = law.update(sigma_n, state_n, 0.5 * (H - H_n + _t(H - H_n)))
        if jit:
            A = _stress_jit.small_tangent(np.asarray(T, dtype=np.float64))
        else:
            A = 0.5 * (T + np.swapaxes(T, 3, 4))
        return StressUpdate(sigma, A, sigma, state, np.broadcast_to(_I3, H.shape).copy())
    F_n, F = deformation_gradient(grad_u_n), deformation_gradient(grad_u)
    if jit:
        dim = 2 if in_plane and np.shape(grad_u)[1] == 2 else 3
        P, A, sigma, state = _compiled(F_n, F, sigma_n, state_n, law, rate, dim, defer_tangent)
        return StressUpdate(P, A, sigma, state, F)
    if rate == "tl-incremental":
        P, A, sigma, state = _tl_incremental(F_n, F, sigma_n, state_n, law)
        return StressUpdate(P, A, sigma, state, F)
    step = {
        "jaumann": _jaumann,
        "hughes-winget": _hughes_winget,
        "green-naghdi": _green_naghdi,
        "ul-plain": _ul_plain,
    }[rate]
    sigma, dsigma, state = step(F_n, F, sigma_n, state_n, law)
    P, A = _first_piola(F, sigma, dsigma)
    return StressUpdate(P, A, sigma, state, F)
