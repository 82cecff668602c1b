"""The residual and consistent tangent of a step of the u-p driver at one iterate.

Split from :mod:`dolfinx_meshfree.solvers.dynamic` (which re-exports the public names): the
cell integrals (:mod:`dolfinx_meshfree.physics.biot` forms after the stress update, through
the one assembler or a backend of :mod:`dolfinx_meshfree.solvers.dynamic_fem`), the loads,
damping and projection stabilisation, and the Nitsche / penalty terms of
:mod:`dolfinx_meshfree.solvers.nitsche`, composed at the alpha points of the time scheme
(:class:`Weights`; the scheme's paragraph in :mod:`dolfinx_meshfree.solvers.dynamic`).

Only what the forms read is interpolated (Grad u always; a in dynamic mode; Grad v, p,
Grad p and pdot when coupled), by the compiled gathers of
:class:`~dolfinx_meshfree.spaces.base.PointOperators`. The tangent of an evaluation is
assembled when :attr:`Evaluation.K` is first read, from the pointwise tangents it kept
(one-assembler backend; the dolfinx backend assembles at once, its quadrature functions are
overwritten by the next evaluation).
"""

from __future__ import annotations

import dataclasses
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector
from dolfinx_meshfree.physics.biot import BiotParameters, mass_packed, momentum_packed
from dolfinx_meshfree.physics.stress_update import update_stress
from dolfinx_meshfree.solvers.algebra import algebra
from dolfinx_meshfree.solvers.boundary import facet_load
from dolfinx_meshfree.solvers.dynamic_model import Options, Setup, State
from dolfinx_meshfree.solvers.newmark import (
    gn11_correct,
    gn22_correct,
    tangent_coefficients,
)
from dolfinx_meshfree.solvers.nitsche import nitsche_rhs

__all__ = [
    "Blocks", "Evaluation", "Weights", "add_scaled", "cell_backend", "committed_forces", "evaluate",
    "external_loads", "step_weights",
]

Array = npt.NDArray[np.float64]


@dataclass
class Evaluation:
    """Residual, tangent and the pointwise stress update at one iterate.

    ``tangent`` is the tangent matrix itself or, from :func:`evaluate`, a function that
    assembles it from the pointwise tangents the evaluation kept: :attr:`K` calls it on first
    access, so a Newton that discards an iterate (a rejected line-search trial, the converged
    iterate) never assembles it. None if the evaluation was made without a tangent.
    """

    R: Array
    tangent: Callable[[], sp.csr_array] | sp.csr_array | None
    stress: Any
    grad_u: Array  # (nq, d, d) at the iterate

    @property
    def K(self) -> sp.csr_array | None:
        """The tangent at the iterate (assembled once, on first access)."""
        if callable(self.tangent):
            self.tangent = self.tangent()  # the pointwise tangents are released with it
        return self.tangent


def _cells_custom(
    s: Setup, state: State, fields: tuple, predictor: dict, coefficients: tuple,
    params_m: BiotParameters, tangent: bool,
) -> tuple[Array, Array | None, dict | None, Any, Array]:
    """Cell integrals through the one assembler: (R_u, R_p, tangent blocks, stress, Grad u).

    ``fields`` = (U, V, A, P, Pdot) coefficients; ``coefficients`` = (c_mass, c_damping,
    c_storage) of the time scheme.
    """
    m, o = s.model, s.options
    U, V, A, P, Pd = fields
    c_mass, c_damp, c_store = coefficients
    # only what the forms read: Grad u; a (inertia); Grad v, p, Grad p, pdot (mass balance)
    gu = s.opu.gradient(U)
    # A (dP/dGrad u) only in plane and only when a tangent is assembled (StressUpdate.A)
    st = update_stress(state.grad_u, gu, state.sigma, state.law_state, m.law, o.rate,
                       in_plane=True, defer_tangent=True)
    p_q = gp_q = pd_q = gv = None
    if s.coupled:
        gv = s.opu.gradient(V)
        p_q, gp_q = s.opp.interpolate(P)
        pd_q = s.opp.value(Pd)
    # inertia in the cell integrals (consistent mass); a lumped mass is added by evaluate
    accel = s.opu.value(A) if o.mode == "dynamic" and o.mass == "consistent" else None
    f_u, mom_tangent = momentum_packed(
        st, params_m, p=p_q, accel=accel, c_mass=c_mass, finite=o.finite
    )
    Ru = assemble_vector(s.opu, f_u)
    Rp = None
    if s.coupled:
        f_p, mass_tangent = mass_packed(
            gu, gv, p_q, pd_q, gp_q, m.params, c_damping=c_damp, c_storage=c_store,
            finite=o.finite,
        )
        Rp = assemble_vector(s.opp, f_p)
    blocks = None
    if tangent:  # assembled when first read (Evaluation.K), from these pointwise tangents

        def assemble() -> dict[str, sp.csr_array]:
            pat = s.patterns
            out = {"uu": assemble_matrix(s.opu, s.opu, mom_tangent("u"), pat["uu"])}
            if s.coupled:
                out["up"] = assemble_matrix(s.opu, s.opp, mom_tangent("p"), pat["up"])
                out["pu"] = assemble_matrix(s.opp, s.opu, mass_tangent("u"), pat["pu"])
                out["pp"] = assemble_matrix(s.opp, s.opp, mass_tangent("p"), pat["pp"])
            return out

        blocks = Blocks(assemble)
    return Ru, Rp, blocks, st, gu


class Blocks(Mapping):
    """Tangent blocks ``{"uu", "up", "pu", "pp"}`` assembled on first access.

    A read-only mapping, so a caller uses it like the dict of blocks a cell backend returns;
    ``build()`` (the assembly) runs once, when the first block is read.
    """

    def __init__(self, build: Callable[[], dict[str, sp.csr_array]]) -> None:
        self._build: Callable[[], dict[str, sp.csr_array]] | None = build
        self._blocks: dict[str, sp.csr_array] | None = None

    def _get(self) -> dict[str, sp.csr_array]:
        if self._blocks is None:
            self._blocks = self._build()
            self._build = None  # the pointwise tangents are released with it
        return self._blocks

    def __getitem__(self, key: str) -> sp.csr_array:
        return self._get()[key]

    def __iter__(self):  # noqa: ANN204
        return iter(self._get())

    def __len__(self) -> int:
        return len(self._get())


def cell_backend(s: Setup):
    """The cell-integral callable of a run: ``Setup.cells``, or the one assembler."""
    return _cells_custom if s.cells is None else s.cells


@dataclass(frozen=True)
class Weights:
    """How a step's residual is composed (the alpha points, :mod:`~.newmark`).

    R_f = s_f [G_f + B_f](x_{n+1}, rates at the alpha points / s_f) + (1 - s_f) [G_f + B_f](x_n)
    for each equation f (u, p): G the cell terms, loads, damping and projection stabilisation
    (G(x_n) committed in ``State.forces``), B the Nitsche / penalty terms (linear: B(x_n) from
    the state, with the step's penalty). rho_inf = 1 then reproduces Newmark exactly.
    """

    u: float  # s_u: weight of t_{n+1} in the momentum balance (1 in quasi-static mode)
    p: float  # s_p: weight of t_{n+1} in the mass balance
    m: float  # weight of a_{n+1} in the acceleration
    r: float  # weight of the end-of-step first-order rates (pdot; v in quasi-static)

    @property
    def trivial(self) -> bool:
        """True for the thesis's GN22/GN11: everything at t_{n+1}."""
        return self.u == self.p == self.m == self.r == 1.0


def step_weights(o: Options) -> Weights:
    """The alpha-point weights of a step for the scheme and mode of ``o``."""
    wf, wm, wr = o.scheme.weights
    if o.mode == "static":
        return Weights(1.0, 1.0, 1.0, 1.0)
    # quasi-static: the momentum balance has no rate, it is a constraint enforced at t_{n+1}
    # (Arnold & Bruls, Multibody Syst. Dyn. 18, 2007); the mass balance is averaged
    return Weights(wf if o.mode == "dynamic" else 1.0, wf, wm, wr)


def evaluate(
    s: Setup, state: State, U: Array, P: Array, dt: float, t: float, predictor: dict,
    tangent: bool = True,
) -> Evaluation:
    """Residual (N_u d + N_p,) and block tangent at the iterate (U, P) of the step to t.

    ``predictor`` holds the GN22/GN11 predictors of the step (``Ut``, ``Vt``, ``Pt``). With an
    alpha scheme the residual is the balance at the alpha points in the generalised
    trapezoidal form (:class:`Weights`; ``state.forces`` holds G(x_n), see
    :func:`committed_forces`), and the tangent is its exact derivative with respect to the
    end-of-step unknowns, e.g. K_eff = (1 - alpha_m)/(beta dt^2) M + (1 - alpha_f) gamma/(beta dt)
    C + (1 - alpha_f) K_t for the momentum balance.
    """
    o = s.options
    d = s.opu.gdim
    co = tangent_coefficients(dt, o.scheme)
    w = step_weights(o)
    base = {"Ut": predictor.get("Ut", U), "Pt": predictor.get("Pt", P)}
    if o.mode == "dynamic":
        V, A = gn22_correct(U, predictor["Ut"], predictor["Vt"], state.A, dt, o.scheme)
        # acceleration at the alpha point, over s_u: A_n / s_u + w_m c_mass / s_u (U - U~)
        A_c = (w.m * A + (1.0 - w.m) * state.A) / w.u
        c_mass, c_damp = w.m * co.mass / w.u, co.damping
        V_c = V
        base.update(An=state.A / w.u, Vt=predictor["Vt"])
    elif o.mode == "quasi-static":
        V = gn11_correct(U, predictor["Ut"], state.V, dt, o.scheme)
        A = A_c = np.zeros_like(U)
        # dJ/dt: a first-order rate of the mass balance, at its alpha point over s_p
        V_c = (w.r * V + (1.0 - w.r) * state.V) / w.p
        c_mass, c_damp = co.mass, w.r * co.storage / w.p
        base.update(An=np.zeros_like(U), Vt=state.V / w.p)
    else:
        V, A, c_damp, c_mass = np.zeros_like(U), np.zeros_like(U), 0.0, co.mass
        V_c, A_c = V, A
        base.update(An=A, Vt=V)
    params_m = _momentum_params(s, t)
    Pd = Pd_c = None
    c_store = 0.0
    if s.coupled:
        Pd = gn11_correct(P, predictor["Pt"], state.Pd, dt, o.scheme) if predictor else state.Pd
        Pd_c = (w.r * Pd + (1.0 - w.r) * state.Pd) / w.p
        c_store = w.r * co.storage / w.p if o.mode != "static" else 0.0
        base.update(Pdn=state.Pd / w.p)
    cells = cell_backend(s)
    Ru, Rp, blocks, st, gu = cells(
        s, state, (U, V_c, A_c, P, Pd_c), base, (c_mass, c_damp, c_store), params_m, tangent
    )
    if o.mode == "dynamic" and o.mass != "consistent":  # the diagonal inertia M_l a (solvers.mass)
        Ru = Ru + s.mass @ A_c.ravel()
        if tangent:  # the cell blocks may be assembled on demand: add M_l when they are
            blocks = Blocks(lambda b=blocks: dict(b, uu=b["uu"] + c_mass * s.mass))
    Ru, Rp = _averaged_terms(s, Ru, Rp, V, Pd_c, t)
    if not w.trivial:
        if state.forces is None:
            raise ValueError("evaluate: an alpha scheme needs state.forces (committed_forces)")
        nu = s.nu_dofs
        Ru = w.u * Ru + (1.0 - w.u) * state.forces[:nu]
        if s.coupled:
            Rp = w.p * Rp + (1.0 - w.p) * state.forces[nu:]
    # Nitsche / penalty terms (linear in U, P): averaged like the forces, B_n from the state
    for entry in s.nitsche_u:
        Ru += entry.matrix @ (w.u * U.ravel() + (1.0 - w.u) * state.U.ravel())
    if s.nitsche_u:
        Ru -= w.u * nitsche_rhs(s.nitsche_u, t, d)
        if w.u < 1.0:
            Ru -= (1.0 - w.u) * nitsche_rhs(s.nitsche_u, state.t, d)
    R = Ru
    rate_p = co.storage if o.mode != "static" else 0.0  # d pdot_{n+1} / d p_{n+1}
    if s.coupled:
        for e in s.nitsche_p:
            beta_p = e.beta(rate_p)
            Kb = e.matrix(beta_p)
            Rp += w.p * (Kb @ P - e.rhs(t, beta_p))
            if w.p < 1.0:
                Rp += (1.0 - w.p) * (Kb @ state.P - e.rhs(state.t, beta_p))
        R = np.concatenate([Ru, Rp])
    # every term above sums over this rank's points: the whole residual (serial: R itself)
    R = algebra(s).accumulate(R)
    if not tangent:
        return Evaluation(R, None, st, gu)

    def assemble_tangent() -> sp.csr_array:
        return _tangent(s, blocks, co, w, c_store, rate_p)

    return Evaluation(R, assemble_tangent, st, gu)


def _tangent(
    s: Setup, blocks: dict, co: Any, w: Weights, c_store: float, rate_p: float
) -> sp.csr_array:
    """The block tangent of :func:`evaluate` from the cell blocks and the constant matrices."""
    o = s.options
    Kuu = blocks["uu"]
    if s.damping is not None and o.mode != "static":
        Kuu = add_scaled(Kuu, co.damping if o.mode == "dynamic" else co.storage, s.damping)
    for entry in s.nitsche_u:
        Kuu = Kuu + entry.matrix
    if w.u != 1.0:  # (1.0 x is x: the product is skipped, not its result changed)
        Kuu = w.u * Kuu
    if s.coupled:
        Kpp = blocks["pp"]
        if s.stab is not None:
            Kpp = Kpp + c_store * s.stab
        for e in s.nitsche_p:
            Kpp = Kpp + e.matrix(e.beta(rate_p))
        Kpp = w.p * Kpp
        K = sp.csr_array(
            sp.block_array(
                [[Kuu, w.u * blocks["up"]], [w.p * blocks["pu"], Kpp]], format="csr"
            )
        )
    else:
        K = sp.csr_array(Kuu)
    return K


#: id of a constant matrix B -> (weak reference to B, the indptr and indices of the last
#: structure A it was placed in, the positions of B's entries in A.data) (:func:`add_scaled`)
_PLACEMENTS: dict[int, tuple] = {}


def add_scaled(A: sp.csr_array, c: float, B: sp.csr_array) -> sp.csr_array:
    """A + c B: the matrix scipy's ``A + c * B`` makes, by one gather-add when B fits A.

    The tangents of a run share the structure of their
    :class:`~dolfinx_meshfree.assembly.MatrixPlan`, and the Rayleigh damping, assembled
    through the same plan, lies in it; so the positions of B's entries in A's data are found
    once per structure, and each sum is ``A.data[pos] + c B.data``: entry by entry the value
    scipy computes, A_ij + (c B_ij), after which the entries that sum to zero are dropped as
    scipy's sum drops them (the factorisation sees the same pattern). Measured on the dam's
    RPIM tangent (2 x 13 735 node pairs): 0.03 ms against scipy's 1.6 ms (a freshly assembled
    A, as in the Newton loop). Any other structure takes scipy's sum.
    """
    if not (isinstance(A, sp.csr_array) and isinstance(B, sp.csr_array)
            and A.shape == B.shape and A.has_canonical_format and B.has_canonical_format):
        return sp.csr_array(A + c * B)
    placed = _PLACEMENTS.get(id(B))
    if placed is None or placed[0]() is not B or not (
        np.array_equal(placed[1], A.indptr) and np.array_equal(placed[2], A.indices)
    ):
        n_col = A.shape[1]
        rows_a = np.repeat(np.arange(A.shape[0], dtype=np.int64), np.diff(A.indptr))
        rows_b = np.repeat(np.arange(B.shape[0], dtype=np.int64), np.diff(B.indptr))
        keys_a = rows_a * n_col + A.indices  # increasing: rows in order, sorted columns
        keys_b = rows_b * n_col + B.indices
        pos = np.searchsorted(keys_a, keys_b)
        if keys_a.size == 0 or np.any(pos >= keys_a.size) or not np.array_equal(
            keys_a[np.minimum(pos, keys_a.size - 1)], keys_b
        ):
            return sp.csr_array(A + c * B)  # B has entries outside A's structure
        if len(_PLACEMENTS) > 16:  # the matrices of earlier runs
            _PLACEMENTS.clear()
        placed = _PLACEMENTS[id(B)] = (weakref.ref(B), A.indptr.copy(), A.indices.copy(), pos)
    data = A.data.copy()
    data[placed[3]] += c * B.data
    out = sp.csr_array((data, A.indices.copy(), A.indptr.copy()), shape=A.shape)
    out.eliminate_zeros()  # scipy's sum stores no zero
    return out


def _momentum_params(s: Setup, t: float) -> BiotParameters:
    """Material data of the momentum balance at t (gravity minus the base acceleration)."""
    o, m = s.options, s.model
    if o.base_acceleration is None:
        return m.params
    ab = np.asarray(o.base_acceleration(t), float)
    return dataclasses.replace(m.params, gravity=tuple(np.asarray(m.params.gravity) - ab))


def _averaged_terms(
    s: Setup, Ru: Array, Rp: Array | None, V: Array, Pd_c: Array | None, t: float
) -> tuple[Array, Array | None]:
    """Add the loads at t, the damping C v and the projection stabilisation to the cell terms."""
    m, o = s.model, s.options
    if m.nodal_loads is not None:
        Ru = Ru - np.asarray(m.nodal_loads, float)
    f_u, f_p = external_loads(s, t)
    if f_u is not None:
        Ru = Ru - f_u
    if s.damping is not None and o.mode != "static":
        Ru = Ru + s.damping @ V.ravel()
    if Rp is not None:
        if f_p is not None:
            Rp = Rp - f_p
        if s.stab is not None:
            Rp = Rp + s.stab @ Pd_c
    return Ru, Rp


def external_loads(s: Setup, t: float) -> tuple[Array | None, Array | None]:
    """(tractions on u, inflow on p) assembled at t; None where the model has none.

    The last two times are kept (``Setup.load_cache``): a step evaluates the loads at t_{n+1}
    and, for the alpha schemes, at t_n, which the previous step evaluated.
    """
    cache = s.load_cache
    if t in cache:
        return cache[t]
    d = s.opu.gdim
    f_u = f_p = None
    for fop, fq, bc in s.facet_tr:
        f = facet_load(fop, np.asarray(bc.value(fq.x, fq.normal, t), float).reshape(fq.size, d))
        f_u = f if f_u is None else f_u + f
    for fop, fq, bc in s.facet_fx:
        f = facet_load(fop, np.asarray(bc.value(fq.x, fq.normal, t), float).reshape(-1, 1))
        f_p = f if f_p is None else f_p + f
    if len(cache) >= 2:
        cache.pop(next(iter(cache)))
    cache[t] = (f_u, f_p)
    return f_u, f_p


def committed_forces(s: Setup, state: State) -> Array:
    """G(x_n): the averaged group of the residual at a committed state, rates set to zero.

    The cell terms without inertia, storage and (quasi-static) dJ/dt, with the loads at
    ``state.t``, the damping force C v_n (dynamic) and the internal force of the committed
    stress (the update from sigma_n with a zero increment): the (1 - s) part of the
    generalised trapezoidal residual (:class:`Weights`). (N_u d + N_p,).
    """
    o = s.options
    U, P = state.U, state.P
    z = np.zeros_like(U)
    V = state.V if o.mode == "dynamic" else z
    Pd = np.zeros_like(P) if s.coupled else None
    base = {"Ut": U, "Pt": P, "An": z, "Vt": V, "Pdn": Pd}
    cells = cell_backend(s)
    Ru, Rp, _, _, _ = cells(
        s, state, (U, V, z, P, Pd), base, (0.0, 0.0, 0.0), _momentum_params(s, state.t), False
    )
    Ru, Rp = _averaged_terms(s, Ru, Rp, state.V, Pd, state.t)
    return Ru if Rp is None else np.concatenate([Ru, Rp])
