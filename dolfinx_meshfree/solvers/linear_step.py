"""Linear problems solved linearly: constant cell matrices, one factorisation, one solve a step.

With a linear elastic law (:class:`~dolfinx_meshfree.materials.hooke.Hooke`, or a
:class:`~dolfinx_meshfree.materials.zoned.Zoned` law of Hooke zones) and the small-strain model
(``rate="small"``: F = 1 in (3.115), (3.117)), every cell integral of the u-p residual is an
affine function of the fields,

    R_u^c = K_uu U + K_up P + M a + r_u(g(t)),     R_p^c = Q v + S pdot + H P + r_p,

with constant matrices (stiffness, coupling, mass, storage, Darcy) and a constant part (the
initial stress, gravity -- through g(t) when a base acceleration is imposed -- and the gravity
Darcy flux). :class:`LinearCells` extracts them once per run from the cell backend itself (two
evaluations of the tangent: the scheme's rate coefficients at 0 and at 1 separate M, Q, S;
d + 1 residuals at zero fields give the constant part and its gravity dependence), and
then plays the backend's role with sparse products. The step's residual is therefore exact
and affine in the unknowns, so one solve with the step's effective matrix gives the solution
the Newton iteration would converge to: :func:`linear_step` assembles the residual once at the
predictor, factorises the effective (free-free) matrix only when dt or the scheme changes
(MUMPS, :class:`~dolfinx_meshfree.solvers.newton.Factor`), solves once and updates the stress
by the law at the solution (as OpenSees's ``Linear`` algorithm). Everything else (boundary
terms, loads, the alpha points of the scheme, damping, stabilisation) is the driver's own
composition (:func:`~dolfinx_meshfree.solvers.residual.evaluate`), unchanged.

``Options.solver``: ``auto`` (linear when :func:`is_linear`, else Newton), ``linear`` (an
error for a nonlinear model), ``newton`` (always Newton).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.errors import InputError, NewtonDivergence
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.materials.zoned import Zoned
from dolfinx_meshfree.solvers.algebra import algebra
from dolfinx_meshfree.solvers.dynamic_model import Model, Options, Setup, State
from dolfinx_meshfree.solvers.newton import (
    NoConvergence,
    StepReport,
    finish_step,
    physical_scale,
    restrict,
    start_step,
)
from dolfinx_meshfree.solvers.residual import evaluate

__all__ = ["LinearCells", "is_linear", "linear_step", "uses_linear"]

Array = npt.NDArray[np.float64]
log = logging.getLogger(__name__)


def _law_is_linear(law: Any) -> bool:
    """Hooke, or a zoned law whose every zone is Hooke."""
    if isinstance(law, Hooke):
        return True
    if isinstance(law, Zoned):
        return all(_law_is_linear(z) for z in law.laws.values())
    return False


def is_linear(model: Model, options: Options) -> bool:
    """True when every term of the residual is affine in the unknowns.

    Linear elastic law and small strain; the boundary terms (Nitsche / penalty, dashpots,
    Rayleigh damping, projection stabilisation) and the small-strain Biot forms are linear.
    """
    return options.rate == "small" and _law_is_linear(model.law)


def uses_linear(model: Model, options: Options) -> bool:
    """Whether a run takes the linear path (``Options.solver``); InputError if impossible."""
    if options.solver == "newton":
        return False
    linear = is_linear(model, options)
    if options.solver == "linear" and not linear:
        raise InputError(
            "solver=linear needs a linear elastic law (Hooke) and small strain "
            f"(got {type(model.law).__name__}, rate={options.rate}); use solver=auto or newton"
        )
    return linear


def _gradient_operator(op: Any) -> sp.csr_array:
    """G (nq d d, N d) with (G U.ravel())[q d d + i d + j] = dU_i/dX_j at point q."""
    nq, m = op.index.shape
    d = op.gdim
    q, a = np.nonzero(op.index >= 0)
    node = op.index[q, a]
    rows, cols, vals = [], [], []
    for i in range(d):  # d x d small fixed loops: a sparse pattern per component pair
        for j in range(d):
            rows.append(q * d * d + i * d + j)
            cols.append(node * d + i)
            vals.append(op.values[q, a, 1 + j])
    return sp.csr_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(nq * d * d, op.n * d),
    )


class LinearCells:
    """The cell integrals of a linear model as constant sparse matrices (the module docstring).

    Callable like a cell backend (``Setup.cells``): (R_u, R_p, tangent blocks, None, None);
    the stress is not formed here (:func:`linear_step` updates it once per step).
    """

    def __init__(self, s: Setup, base: Any) -> None:
        self.base = base
        self.mode = s.options.mode
        d = s.opu.gdim
        U = np.zeros((s.opu.n, d))
        P = np.zeros(s.np_dofs)
        nq = s.quad.size
        sigma0 = np.zeros((nq, 3, 3)) if s.model.sigma0 is None else np.asarray(s.model.sigma0)
        # the reference state: zero fields, the initial stress (Hooke: sigma = sigma0 + C : eps)
        ref = State(0.0, U, U, U, P, P, sigma0, s.model.law.initial_state(sigma0),
                    np.zeros((nq, d, d)))
        fields = (U, U, U, P, P if s.coupled else None)
        pred = {"Ut": U, "Pt": P, "An": U, "Vt": U, "Pdn": P if s.coupled else None}
        prm = s.model.params

        def cells(g, coefficients, tangent):
            pm = dataclasses.replace(prm, gravity=tuple(float(x) for x in g))
            return base(s, ref, fields, pred, coefficients, pm, tangent)

        g0 = np.asarray(prm.gravity, float)
        Ru0, Rp0, b0, _, _ = cells(np.zeros(d), (0.0, 0.0, 0.0), True)
        _, _, b1, _, _ = cells(np.zeros(d), (1.0, 1.0, 1.0), True)
        self.r_u = Ru0  # initial-stress internal force, no gravity
        self.gravity_u = np.stack(  # d r_u / d g_k, column k
            [cells(np.eye(d)[k], (0.0, 0.0, 0.0), False)[0] - Ru0 for k in range(d)], axis=1
        )
        self.r_p = None
        if s.coupled:  # the mass balance sees the model's gravity (Darcy flux), not g(t)
            self.r_p = cells(g0, (0.0, 0.0, 0.0), False)[1]
        self.K_uu = sp.csr_array(b0["uu"])
        self.M = sp.csr_array(b1["uu"] - b0["uu"])
        if s.coupled:
            self.K_up = sp.csr_array(b0["up"])
            self.K_pu = sp.csr_array(b0["pu"])
            self.Q = sp.csr_array(b1["pu"] - b0["pu"])
            self.H = sp.csr_array(b0["pp"])
            self.S = sp.csr_array(b1["pp"] - b0["pp"])
        # the whole cell residual as one product: [R_u; R_p] = B [u; v; a; p; pdot] + constants
        # (drained: R_u = B [u; a] + constants)
        M_res = self.M if self.mode == "dynamic" else sp.csr_array(self.M.shape)
        if s.coupled:
            self.B = sp.csr_array(sp.block_array([
                [self.K_uu, None, M_res, self.K_up, None],
                [self.K_pu, self.Q, None, self.H, self.S],
            ], format="csr"))
        else:
            self.B = sp.csr_array(sp.block_array([[self.K_uu, M_res]], format="csr"))
        self.nu = s.nu_dofs
        self.G = _gradient_operator(s.opu)
        self.stress = _stress_operator(s.model.law, sigma0, self.G, d)
        self._tangent: tuple[tuple, dict] | None = None

    def __call__(self, s, state, fields, predictor, coefficients, params_m, tangent):
        """(R_u, R_p, blocks, None, None) at the fields (U, V, A, P, Pdot) by sparse products."""
        if s.options.mode != self.mode:  # extracted for another mode (e.g. a static a_0)
            return self.base(s, state, fields, predictor, coefficients, params_m, tangent)
        U, V, A, P, Pd = fields
        z = [U.ravel(), V.ravel(), A.ravel(), P, Pd] if s.coupled else [U.ravel(), A.ravel()]
        R = self.B @ np.concatenate(z)
        Ru = R[: self.nu] + self.r_u + self.gravity_u @ np.asarray(params_m.gravity, float)
        Rp = R[self.nu :] + self.r_p if s.coupled else None
        blocks = self.blocks(coefficients, s.coupled) if tangent else None
        return Ru, Rp, blocks, None, None

    def blocks(self, coefficients: tuple, coupled: bool) -> dict:
        """Tangent blocks K + c_mass M, K_pu + c_damping Q, H + c_storage S (cached)."""
        key = tuple(float(c) for c in coefficients)
        if self._tangent is not None and self._tangent[0] == key:
            return self._tangent[1]
        c_mass, c_damp, c_store = key
        b = {"uu": sp.csr_array(self.K_uu + c_mass * self.M)}
        if coupled:
            b.update(up=self.K_up, pu=sp.csr_array(self.K_pu + c_damp * self.Q),
                     pp=sp.csr_array(self.H + c_store * self.S))
        self._tangent = (key, b)
        return b

    def gradient(self, U: Array, d: int) -> Array:
        """Grad u at the points, (nq, d, d)."""
        return (self.G @ U.ravel()).reshape(-1, d, d)


def _stress_operator(law: Any, sigma0: Array, G: sp.csr_array, d: int) -> sp.csr_array:
    """S (nq 9, N d): sigma.ravel() = sigma_n.ravel() + S (U - U_n).ravel() (3.53, small strain).

    S = T_sym E G: G the gradient operator, E the embedding of the d x d gradient in 3 x 3,
    T_sym the law's (constant) tangent per point acting on sym(Grad u), as a block diagonal.
    """
    nq = sigma0.shape[0]
    _, T, _ = law.update(sigma0, law.initial_state(sigma0), np.zeros((nq, 3, 3)))
    T = np.broadcast_to(np.asarray(T, dtype=np.float64), (nq, 3, 3, 3, 3))
    Tsym = 0.5 * (T + np.swapaxes(T, 3, 4))  # d sigma / d Grad u (small strain)
    blocks = Tsym[:, :, :, :d, :d].reshape(nq, 9, d * d)
    D = sp.bsr_array((blocks, np.arange(nq), np.arange(nq + 1)), shape=(nq * 9, nq * d * d))
    return sp.csr_array(D.tocsr() @ G)


def linear_stress(cells: LinearCells, state: State, U: Array) -> tuple[Array, Array]:
    """(sigma_{n+1}, Grad u_{n+1}) at the points by the constant operators of ``cells``.

    A linear law has no evolving internal variables: the law's state is kept as it is.
    """
    d = U.shape[1]
    gu = cells.gradient(U, d)
    dsig = cells.stress @ (U - state.U).ravel()
    return state.sigma + dsig.reshape(-1, 3, 3), gu


class _QuadraticFit:
    """K(s) = A + B s + C s^2, s = 1/dt, through three probes (Lagrange form), on one pattern.

    Every dt-dependence of a linear model's effective matrix is of this form for a fixed scheme
    (tangent_coefficients: 1/(beta dt^2), gamma/(beta dt), 1/(theta dt); the pressure Nitsche
    penalty K^/h + h S/(theta dt)), so the fit is exact up to round-off. Probes at s_max,
    s_max/2, s_max/4: for s in [0, s_max] the Lagrange weights sum in magnitude to <= 5 (no
    amplification of the probes' round-off beyond that).
    """

    def __init__(self, s: tuple, mats: list) -> None:
        n = mats[0].shape[0]
        lins = []
        for K in mats:
            K.sort_indices()
            rows = np.repeat(np.arange(n), np.diff(K.indptr))
            lins.append(rows * n + K.indices)
        union = np.unique(np.concatenate(lins))  # the probes' patterns can differ by zeros
        self.data = np.zeros((len(mats), union.size))
        for k, (K, lin) in enumerate(zip(mats, lins, strict=True)):
            self.data[k, np.searchsorted(union, lin)] = K.data
        indptr = np.concatenate([[0], np.cumsum(np.bincount(union // n, minlength=n))])
        self.template = sp.csr_array((np.zeros(union.size), union % n, indptr), shape=(n, n))
        self.template.has_sorted_indices = True
        self.s = np.asarray(s, dtype=np.float64)
        self.s_max = float(np.max(self.s))

    def __call__(self, s: float) -> sp.csr_array:
        """K at s = 1/dt."""
        a, b, c = self.s
        w = np.array([(s - b) * (s - c) / ((a - b) * (a - c)),
                      (s - a) * (s - c) / ((b - a) * (b - c)),
                      (s - a) * (s - b) / ((c - a) * (c - b))])
        K = self.template.copy()
        K.data = w @ self.data
        return K


class LinearFactor:
    """The run's factorisation of the effective matrix, kept while (dt, scheme, mode) holds."""

    def __init__(self) -> None:
        self.key: tuple | None = None
        self.factor = None
        self.K: sp.csr_array | None = None
        self._map: tuple | None = None  # (pattern of K, positions of K[free, free] in it)
        self.fixed: npt.NDArray[np.int64] | None = None  # prescribed DOFs, and the free ones
        self.free: npt.NDArray[np.int64] | None = None
        self.fits: dict = {}  # (scheme, mode, n_free) -> _QuadraticFit of K(1/dt)
        self.n_free_u = 0
        self.check: tuple = (0.0, (0.0, 0.0))  # (relative residual, reference) of the solve
        self.solver = "petsc"  # Factor's LU: PETSc's own, MUMPS after a failed check

    def matches(self, dt: float, options: Options, nfree: int) -> bool:
        """True when the stored factorisation is that of this step's matrix."""
        if self.key is None:
            return False
        kdt, scheme, mode, n = self.key
        return (abs(dt - kdt) <= 1e-12 * dt and scheme == options.scheme and mode == options.mode
                and n == nfree)

    def restrict(self, K: sp.csr_array) -> sp.csr_array:
        """K[free, free] (:func:`~dolfinx_meshfree.solvers.newton.restrict`), by a data map.

        The effective matrices of a run share one sparsity pattern: the positions of the
        free-free entries in K.data are found once, then every restriction is a gather.
        """
        K = sp.csr_array(K)
        m = self._map
        if m is not None and m[0].shape == K.indptr.shape and np.array_equal(m[0], K.indptr) \
                and np.array_equal(m[1], K.indices) and m[2] is self.free:
            Kf = m[3].copy()
            Kf.data = K.data[m[4]]
            return Kf
        pos = sp.csr_array((np.arange(K.nnz, dtype=np.float64) + 1.0, K.indices, K.indptr),
                           shape=K.shape)
        sub = restrict(pos, self.free)
        sub.sort_indices()
        take = sub.data.astype(np.int64) - 1
        Kf = sp.csr_array((K.data[take], sub.indices, sub.indptr), shape=sub.shape)
        self._map = (K.indptr.copy(), K.indices.copy(), self.free, Kf.copy(), take)
        return Kf

    def effective(self, dt: float, options: Options, probe) -> sp.csr_array:
        """K[free, free] of a step dt, from the quadratic fit in 1/dt (:class:`_QuadraticFit`).

        ``probe(dt)`` assembles the effective matrix of a step dt (``evaluate``): once for a
        scheme's first step size, three times at its second, and again only when a step is
        shorter than the shortest probed one; so a changing step costs a combination of three
        arrays and a numeric refactorisation.
        """
        key = (options.scheme, options.mode, self.free.size)
        fit = self.fits.get(key)
        if fit is None:  # a scheme's first step size: assembled directly (the Rannacher start
            self.fits[key] = False  # keeps one step size; a second one makes the fit)
            return self.restrict(probe(dt))
        if fit is False or 1.0 / dt > fit.s_max * (1.0 + 1e-9):
            s_max = 1.0 / dt
            probes = (s_max, s_max / 2, s_max / 4)
            fit = self.fits[key] = _QuadraticFit(
                probes, [self.restrict(probe(1.0 / sv)) for sv in probes]
            )
        return fit(1.0 / dt)

    def destroy(self) -> None:
        """Free the PETSc objects."""
        if self.factor is not None:
            self.factor.destroy()
        self.factor, self.key, self.K, self.fixed = None, None, None, None


def linear_step(s: Setup, state: State, dt: float, store: LinearFactor):
    """One step of a linear model: residual at the predictor, one solve, stress at the end.

    Returns (State, StepReport) like :func:`~dolfinx_meshfree.solvers.newton.newton_step`;
    ``iterations`` = 1 (one solve), ``relative`` = max_f ||(R + K dx)_f|| / F_f with
    F_f = max(||R_f||, ||K_fu du||, ||K_fp dp||, load scale): the solve's own residual, which
    is the step's residual at the solution since R is affine, against the forces in play as
    in Newton's test; measured on the first step of each factorisation (the later solves with
    it repeat the same triangular factors) and reported for every step it serves.
    """
    o = s.options
    t = state.t + dt
    d = s.opu.gdim
    nu = s.nu_dofs
    state, predictor, x, fixed = start_step(s, state, dt)
    la = algebra(s)  # serial, or distributed: norms, solves and decisions over all ranks
    if store.fixed is None or not la.all_ranks(np.array_equal(store.fixed, fixed)):
        store.fixed, store.free = fixed, la.free_dofs(fixed, x.size)
        store.n_free_u = int(np.searchsorted(store.free, nu))
        store.key = None  # another set of prescribed DOFs: another matrix
    free = store.free
    is_u = free < nu
    need_K = not store.matches(dt, o, free.size)
    U, P = x[:nu].reshape(-1, d), x[nu:]
    ev = evaluate(s, state, U, P, dt, t, predictor, tangent=False)
    r_free = ev.R[free]
    if not la.all_finite(r_free):
        raise NoConvergence("non-finite residual")
    if need_K:
        Kf = store.effective(
            dt, o, lambda h: evaluate(s, state, U, P, h, t, predictor, tangent=True).K
        )
        store.K = Kf
        store.key = (dt, o.scheme, o.mode, free.size)
    k = store.n_free_u  # free DOFs are sorted: the u ones first

    def norms(v):
        if la.distributed:  # the owned entries of every rank
            return la.field_norms(v, is_u, free)
        return np.array([np.linalg.norm(v[:k]), np.linalg.norm(v[k:])])

    r0 = norms(r_free)
    for solver in (store.solver, "mumps"):  # PETSc's LU, unless the check asks for MUMPS
        if need_K:
            store.factor = la.factorise(store.factor, store.K, solver, free)
        try:
            dx = store.factor.solve(-r_free)
        except NewtonDivergence as err:
            if solver == "mumps":
                store.destroy()
                raise NoConvergence(str(err)) from None
            dx = np.full_like(r_free, np.nan)
        if not need_K:
            break
        # the solve's quality, checked with each new factorisation: Newton's reference
        # (newton_step), the forces in play (the change each field's increment makes in each
        # equation: K du, K dp) and the loads
        du = np.where(np.arange(dx.size) < k, dx, 0.0)
        K_du, Kdx = la.products(store.K, store.factor, (du, dx))
        ref = np.maximum(np.maximum(r0, physical_scale(s, t, free, is_u)),
                         np.maximum(norms(K_du), norms(Kdx - K_du)))
        store.check = (float(np.max(norms(r_free + Kdx) / np.where(ref > 0, ref, 1.0))),
                       (float(ref[0]), float(ref[1])))
        if store.check[0] <= 1e-10 or solver == "mumps":  # (NaN fails the test)
            break
        store.solver = "mumps"  # for the rest of the run
        log.info("linear_step: PETSc LU residual %.1e; MUMPS from t = %g", store.check[0], t)
    if not la.all_finite(dx):
        raise NoConvergence("non-finite increment")
    x[free] += dx
    rel, ref = store.check
    sigma, gu = linear_stress(s.cells, state, x[:nu].reshape(-1, d))
    new = finish_step(s, state, x, predictor, dt, sigma, state.law_state, gu)
    return new, StepReport(1, [(float(r0[0]), float(r0[1]))], ref, rel)
