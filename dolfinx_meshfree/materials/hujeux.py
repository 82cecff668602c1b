"""Hujeux (ECP) elastoplastic multi-mechanism law: three plane deviatoric + one isotropic.

Equations (docs/hujeux.md, code_aster signs: compression negative;
phi, psi, beta > 0; p, p_c, p_ref < 0; tensor shear strains):

* elasticity (§1): K = K_i (p/p_ref)^n, G = G_i (p/p_ref)^n, p = tr(sigma)/3, integrated
  explicitly per sub-step (code_aster solves p+ implicitly; both converge to the same rate);
* critical state (§2): p_c = p_c0 exp(-beta eps_v^p);
* deviatoric mechanism k in plane (i, j) = (y, z), (z, x), (x, y) (§2):
  f_k = q_k + sin(phi) p_k F_k r_k, F_k = 1 - b ln(p_k / p_c), p_k = (s_ii + s_jj)/2 - ptrac;
* isotropic mechanism (§2): f_4 = |p| - d |p_c| r_4;
* hardening (§3): dr_k = (1 - r_k)^2 / a(r_k) dlambda_k, a = a_cyc + (a_mon - a_cyc) alpha(r),
  dr_4 = (1 - r_4)^2 / (c_mon p_c / p_ref) dlambda_4 (floored at ``xkimin``);
* Roscoe flow (§4.1): deviatoric part along the in-plane normal, volumetric part
  dlambda_k * (-dila alpha(r_k) (sin psi - q_k/|p_k|)); isotropic flow -I/3 (§4.2);
* cyclic double memory (§5): at a reversal a cyclic circle of radius ``rd_cyc`` (in the plane
  reduced by sin(phi)|p_k|F_k) is pinned, internally tangent, at the reversal point; it grows
  with dr^c = (1 - r^c)^2 / (a(r^c)(1 - n^c . n_R)) dlambda; one previous cyclic surface is
  remembered and restored when the current one reaches it; the mechanism returns to its
  monotonic surface when the stress reaches it or r^c reaches r_k. Isotropic: a one-sided
  cyclic segment pinned at the reversal point (reduced |p_R|/(d|p_c|), so it scales with p_c),
  flow +-I/3 (swelling on unloading), hardening with c_cyc' = ``ccyc_factor`` * ``ccyc``.
  The isotropic mechanism reverses only when |p|/(d|p_c|) moves against its branch (a
  neutral sub-step, e.g. undrained and elastic, keeps it as it was: code_aster ``hujpot``
  keeps a mechanism whose loading index is >= 0), and its cyclic segment gives way to the
  monotonic surface as soon as the stress crosses that surface (``hujact``), whatever the
  elastic trial (undrained: tr d_eps = 0, |p'| rises by dilatancy alone).
  **ccyc_factor = 2** (code_aster's ``deux*mater(11,2)``) is the default: it is what the T2
  isotropic load-unload-reload reference (LAWYER) requires (tests/materials/test_hujeux_t2.py).

Integration: explicit sub-stepping (psd/GEFDYN style): the number of sub-steps keeps the
elastic-predictor change of p/|p|, |dp|/(d|p_c|) and of each reduced in-plane deviator below
``substep_tol``; per sub-step the consistency system H dlambda = f_trial is solved on the
active set (drop dlambda < 0, add mechanisms violated after coupling through eps_v^p);
then a **drift check** evaluates every active criterion and applies up to three consistent
corrections when |f|/scale > ``drift_tol`` (the psd code has none). Tangent: ``elastic``
(C(p) at the end state) or ``continuum`` (elastoplastic, active set of the last sub-step).

Implicit integration (``integration="implicit"``, ``_hujeux_implicit.py``; the code_aster
scheme, ``nmhuj``/``hujmid``/``hujdp``): backward-Euler sub-steps on (sigma, eps_v^p, active
radii, active dlambda, traction dlambda), as many as the trial mobilisation change needs
(<= 0.25 per sub-step; one at the dam's 1e-5 increments), each a local Newton with the
analytic Jacobian started from the explicit kernel's update of that sub-step, the active-set
loop (drop dlambda < 0, add f > 0, reversal of a mechanism that was plastic and ends the step
elastic, re-solve), K and G at the end pressure (p+ implicit), the exact algorithmic tangent
(J^-1 C(p+), chained through the sub-steps) and d sigma / d sigma_start
(:meth:`Hujeux.update_with_start_sensitivity`, for the finite-strain stress update), both
checked against finite differences in tests/materials/test_hujeux_implicit.py. Within a
global Newton step its discrete decisions are frozen and checked (:meth:`Hujeux.begin_step`,
:meth:`Hujeux.freeze_step`, :meth:`Hujeux.check_step`; docs/hujeux.md §7.1). Same law as
the explicit kernel (start-on-surface activity, isotropic reversal against its branch only,
cyclic isotropic -> monotonic at the end stress): T1 (400 steps), T2, T6 (2200) pass, T5 at
1000 steps (at 200: q at 0.1 % is 5.2 % low, first order). Not the default: at the bench's
1e-5 increments it is ~11 times slower than the explicit kernel (2.8e4 updates/s, ~11 local
Newton iterations per update, 0.6 % of the points sub-stepped, no explicit fallback); near
p' = 0 with 1e-4 increments 4 % of the points still fall back to the explicit kernel.

Tension: when p - ptrac >= -1e-7 |p_ref| the stress is reset to a tiny isotropic compression
(code_aster ``hujela``); planes in tension skip their mechanism.

Fixed axes: the mechanism planes are tied to the global axes (§0). A rigidly rotated stress
(Jaumann) keeps its invariants only while the point stays elastic; at yield a pure rotation
changes the in-plane q_k/p_k and can load a mechanism (plastic flow without strain).

Performance: the point kernel (``_hujeux_kernel.py``) is numba-compiled; the same source run
as plain Python is the slow reference (``backend="reference"``) used by the tests. Measured
with ``python -m dolfinx_meshfree.bench materials`` on one core: ~4e5 updates/s at the
bench's 1e-5 increments (1.5 sub-steps per update), ~7e4/s at 1e-4 (12.5 sub-steps).
"""

from __future__ import annotations

import importlib.util
import logging
import math
import sys
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials import _hujeux_implicit as _I
from dolfinx_meshfree.materials import _hujeux_kernel as _K
from dolfinx_meshfree.materials.hujeux_checks import HUJEUX_KEYS, validate_hujeux

__all__ = [
    "HUJEUX_KEYS",
    "Hujeux",
    "hujeux_data_path",
    "hujeux_radii",
    "load_hujeux_params",
    "reference_implicit_kernel",
    "reference_kernel",
]

Array = npt.NDArray[np.float64]
log = logging.getLogger(__name__)

_META_KEYS = ("name", "source", "notes")


def hujeux_data_path(name: str) -> Path:
    """Path of a shipped parameter set: ``core``, ``filters``, ``rockfill``, ``hostun``."""
    path = Path(__file__).resolve().parent.parent / "data" / "hujeux" / f"{name}.toml"
    if not path.is_file():
        have = sorted(p.stem for p in path.parent.glob("*.toml"))
        raise InputError(f"no Hujeux parameter set {name!r}; shipped sets: {', '.join(have)}")
    return path


def _twin(name: str, path: str):
    """Load the kernel source ``path`` a second time as module ``name`` (no numba)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def reference_kernel():
    """The pure-Python copy of the point kernel (same source, no numba)."""
    return _twin("dolfinx_meshfree.materials._hujeux_kernel_py", _K.__file__)


def reference_implicit_kernel():
    """The pure-Python copy of the implicit point kernel (same source, no numba)."""
    reference_kernel()  # the implicit twin reuses the explicit twin's helpers
    return _twin("dolfinx_meshfree.materials._hujeux_implicit_py", _I.__file__)


# implicit integration: updates per start state in a global step that take the discrete
# decisions (the last one's are replayed by the next updates; Hujeux.begin_step). 2: the
# driver's predictor and its first Newton iterate. Measured on the dam (1.18 s, tol 1e-6):
# 1 -> 46 step halvings, crest settlement 9.8 % off the deciding-anew run; 2 -> 29 halvings,
# 0.8 % off (deciding anew: 191 halvings)
DECIDING_UPDATES = 2
# consistency flags of a replayed update (Hujeux.check_step counts)
_FLAGS = {
    "negative_multiplier": _I.B_DLAM, "violated": _I.B_VIOL, "reversal": _I.B_REV,
    "cyclic_outside": _I.B_CYC, "return_to_monotonic": _I.B_MONO, "substeps": _I.B_NS,
    "replay_failed": _I.B_FAIL,
}


# decision_signature bits: per mechanism k (4) active (ACT = 1), returned to monotonic in
# the update, cyclic surface opened in the update; the explicit fallback, the tension reset;
# the sub-step count (NSUB) above SIG_NSUB
SIG_ACT, SIG_MONO, SIG_REV, SIG_FALLBACK, SIG_TENSION, SIG_NSUB = 0, 4, 8, 12, 13, 16
CHANGE_NAMES = ("active", "monotonic", "reversal", "fallback", "tension", "substeps")
#: columns of Hujeux.step_stats rows
STAT_COLUMNS = ("replay", *(f"changed_{n}" for n in CHANGE_NAMES), "fallback", "substepped",
                "flagged")


def decision_signature(st_n: Array, st: Array) -> npt.NDArray[np.int64]:
    """(nq,) integer code of an update's discrete decisions (the SIG_* bits), from its states.

    st_n, st: the packed state (nq, NS) at the start and the end of the update.
    """
    act = st[:, _K.ACT:_K.ACT + 4] > 0.75
    mode_n = st_n[:, _K.MODE:_K.MODE + 4] > 0.5
    mode = st[:, _K.MODE:_K.MODE + 4] > 0.5
    bits = np.ones(4, np.int64) << np.arange(4)
    nsub = st[:, _K.NSUB]
    return ((act @ bits) << SIG_ACT | ((mode_n & ~mode) @ bits) << SIG_MONO
            | ((~mode_n & mode) @ bits) << SIG_REV
            | (nsub >= 1000).astype(np.int64) << SIG_FALLBACK
            | (st[:, _K.TENS] > 0.75).astype(np.int64) << SIG_TENSION
            | np.abs(nsub).astype(np.int64) % 1000 << SIG_NSUB)


def decision_changes(a: npt.NDArray[np.int64], b: npt.NDArray[np.int64]
                     ) -> npt.NDArray[np.int64]:
    """Points whose decisions differ between two signatures, per CHANGE_NAMES category."""
    d = a ^ b
    masks = (0xF << SIG_ACT, 0xF << SIG_MONO, 0xF << SIG_REV, 1 << SIG_FALLBACK,
             1 << SIG_TENSION, ~((1 << SIG_NSUB) - 1))
    return np.array([np.count_nonzero(d & m) for m in masks], dtype=np.int64)


@dataclass(frozen=True)
class Hujeux:
    """Hujeux law parameters (code_aster keywords, lower case; Pa, degrees) and options.

    Attributes:
        k, g: bulk and shear moduli at p_ref [Pa] (> 0).
        n: elastic exponent [-]. beta: plastic compressibility [-] (> 0).
        d: ICL-CSL distance [-]. b: yield-surface shape, 0 (MC) .. 1 (Cam-clay-like).
        phi, angdil: friction and characteristic angles [deg] (> 0).
        pco, pref: initial critical and reference pressures [Pa] (< 0).
        amon, acyc, cmon, ccyc: hardening parameters [-].
        rd_ela, ri_ela, rd_cyc, ri_cyc, rhys, rmob: domain radii [-];
            need r_el < r_hys < r_mob <= 1.
        xm: exponent of alpha(r). dila: alpha_psi. ptrac: tension shift [Pa].
        xkimin: floor on (1 - r_4)^2.
        ccyc_factor: c_cyc' = ccyc_factor * ccyc in the cyclic isotropic branch (2: code_aster,
            fitted to T2).
        substep_tol: max relative change per sub-step. max_substeps: cap on sub-steps.
        drift_tol: relative yield drift that triggers a correction.
        substep_floor: floor of the pressure scale of the sub-step control, as a fraction of
            |p_ref|: a sub-step is refined when p or an in-plane deviator changes by more than
            4 substep_tol max(|p'|, substep_floor |p_ref|), so near p' = 0 the floor bounds
            the number of sub-steps (the budget is 8 max_substeps; an update that exhausts it
            leaves the rest of its increment unapplied and reports ``nsub < 0``: applying it
            in one explicit sub-step blew the stress up to 1e10 Pa at the dam's crest).
            Default 1e-3 (1 kPa for p_ref = -1 MPa, the dam's construction floor): over 6 s
            of the dam's record it removed the 118 exhausted updates of 1e-5 (and the crest
            acceleration spikes they made, crest PGA 0.57 -> 0.19 g), cut the law's CPU by
            30 % and moved the settlement by 3 %.
        tangent: ``"continuum"`` or ``"elastic"``. backend: ``"numba"`` or ``"reference"``.
        init_pc: where the initial |p| > d |p_c0|: ``"error"`` or ``"harden"`` (eps_v^p set so
            that d |p_c| = |p|, i.e. r_4 = 1, normally consolidated).
        integration: ``"implicit"`` (backward Euler, local Newton, algorithmic tangent:
            ``_hujeux_implicit.py``; ``tangent="continuum"`` then returns the exact
            d sigma / d d_eps of the step) or ``"explicit"`` (sub-stepping, continuum tangent:
            ``_hujeux_kernel.py``; ``substep_tol``, ``substep_floor`` and ``drift_tol`` only
            act there; ``max_substeps`` is shared).
        freeze: implicit, within a global step (:meth:`freeze_step`): ``"all"`` replays
            every recorded decision (active sets included: a smooth map, exact tangent) or
            ``"memory"`` (the default) the sub-step counts, reversals and returns to monotonic
            only (the active set found again at each update: a continuous, piecewise smooth
            map; measured on the dam the more robust of the two, docs/infiernillo.md).
        reversal: implicit: when a plastic mechanism that unloads opens its cyclic surface
            (§5). ``"now"`` (the default): in the update where it unloads, pinned at that
            update's start stress (a decision of the iterate's increment: the global residual
            jumps where it changes). ``"lagged"``: within an update it only leaves the active
            set (elastic unloading); the surface is opened at the update's end stress, after
            its stress and tangent are computed, so the memory is a function of the committed
            state and the residual of a step has no reversal jumps (the reversal point is off
            by one step's elastic unloading; docs/hujeux.md §7.1).
        returns: implicit: when a cyclic mechanism returns to its monotonic surface (§5).
            ``"now"`` (the default): within the update (at its start from the elastic trial
            direction, after a solve whose end stress lies outside the monotonic surface,
            and by the double memory of each sub-step; then re-solved): a decision of the
            iterate's increment. ``"lagged"``: within the update the mechanism stays cyclic;
            at the update's end the double memory is applied and a cyclic mechanism whose
            end stress lies outside its monotonic surface returns to it, its monotonic
            radius raised to the end stress (``_hujeux_implicit.lagged_returns``): one step
            late at most (docs/hujeux.md §7.1).
        substeps: implicit: the accuracy sub-step count (``_hujeux_implicit.accuracy_substeps``)
            taken by every update (``"update"``, the default) or once per global step, by
            its first update (the driver's predictor), and kept by every later update of the
            step (``"step"``): within the step it is then no decision of the iterate.
    """

    k: float
    g: float
    n: float
    beta: float
    d: float
    b: float
    phi: float
    angdil: float
    pco: float
    pref: float
    amon: float
    acyc: float
    cmon: float
    ccyc: float
    rd_ela: float
    ri_ela: float
    rd_cyc: float
    ri_cyc: float
    rhys: float
    rmob: float
    xm: float
    dila: float
    ptrac: float
    xkimin: float
    ccyc_factor: float = 2.0
    substep_tol: float = 0.05
    max_substeps: int = 500
    drift_tol: float = 1e-8
    substep_floor: float = 1e-3
    tangent: str = "continuum"
    backend: str = "numba"
    init_pc: str = "error"
    integration: str = "explicit"
    freeze: str = "memory"
    reversal: str = "now"
    returns: str = "now"
    substeps: str = "update"

    def __post_init__(self) -> None:
        validate_hujeux(self)
        # packed once: Hujeux.update runs thousands of times per run on small batches
        object.__setattr__(self, "_packed", self._pack())
        # implicit: per-step decision records, keyed by the start state array (begin_step)
        object.__setattr__(self, "_records", None)
        # implicit: consistency flags of each update's output state (check_step)
        object.__setattr__(self, "_outputs", {})
        object.__setattr__(self, "_frozen", None)
        # implicit: per-update decision counts of the open step (step_stats)
        object.__setattr__(self, "_stats", None)

    def begin_step(self) -> None:
        """Open a global step: later updates from one start state replay its decisions.

        Implicit integration only. The first ``DECIDING_UPDATES`` updates of each start state
        (``state_n`` array, the same object for every iterate of a step) take the discrete
        decisions of its points (sub-step count, reversals, returns to monotonic, explicit
        fallback) and record them; the following updates from that start state replay the
        last record (``_hujeux_implicit.py``,
        :func:`update_points_dec`), so the global Newton sees a smooth residual. A driver calls
        this at the start of every step attempt (also after a step halving); without it
        every update decides anew.
        """
        object.__setattr__(self, "_records", {})
        object.__setattr__(self, "_outputs", {})
        object.__setattr__(self, "_frozen", None)
        object.__setattr__(self, "_stats", {"last": {}, "updates": []})

    def step_stats(self) -> dict[str, Any]:
        """What the updates of the open step decided, for the driver's failure report.

        Per update (in call order, also the line search's trials): whether it replayed, and
        the points whose discrete decisions differ from those of the previous update from
        the same start state (:func:`decision_changes`: active set, return to monotonic,
        lagged reversal, sub-step count, explicit fallback, tension reset), then the points
        that fell back to the explicit kernel, were sub-stepped, or were flagged (B_*).
        Empty outside a step or with explicit integration.
        """
        stats = self._stats
        if not stats or not stats["updates"]:
            return {}
        rows = np.array(stats["updates"], dtype=np.int64)
        return {"columns": list(STAT_COLUMNS), "updates": rows.tolist()}

    def freeze_step(self, frozen: bool) -> None:
        """Driver control of the open step: replay the last decisions (True) or decide (False).

        Once called in a step it replaces the ``DECIDING_UPDATES`` count: while False every
        update decides anew (and records); from True on, every update from a start state
        replays that state's last record (the decisions taken at the last deciding iterate).
        """
        object.__setattr__(self, "_frozen", bool(frozen))

    def check_step(self, state: dict[str, Array]) -> dict[str, int]:
        """Re-decide the points whose replayed decisions do not hold at ``state``.

        ``state`` is an output of :meth:`update` in the open step (the driver's converged
        iterate). Its points with consistency flags (``_hujeux_implicit.py``, B_*: a negative
        multiplier, a violated inactive mechanism, a missing reversal, a cyclic mechanism
        outside its monotonic surface, a return to monotonic the direction contradicts, too
        few sub-steps, a failed replay) get their record cleared: the next update from the
        same start state decides them anew (at the driver's current iterate) and records that.

        Returns:
            Counts: ``points`` re-decided and, per flag, the points that raised it.
        """
        entry = self._outputs.get(id(state.get("hujeux")))
        if entry is None or entry[0] is not state["hujeux"]:
            return {}
        bad = entry[2]
        hit = bad != 0
        entry[1][hit, _I.D_OK] = 0
        counts = {"points": int(hit.sum())}
        for name, bit in _FLAGS.items():
            counts[name] = int(np.count_nonzero(bad & bit))
        return counts

    @property
    def packed(self) -> Array:
        """Parameters packed for the kernel (indices of ``_hujeux_kernel``); a copy."""
        return self._packed.copy()

    def _pack(self) -> Array:
        P = np.zeros(_K.NP)
        P[_K.K_], P[_K.G_], P[_K.N_], P[_K.BETA] = self.k, self.g, self.n, self.beta
        P[_K.D_], P[_K.B_] = self.d, self.b
        P[_K.SPHI], P[_K.SPSI] = (
            math.sin(math.radians(self.phi)),
            math.sin(math.radians(self.angdil)),
        )
        P[_K.PCO], P[_K.PREF] = self.pco, self.pref
        P[_K.AMON], P[_K.ACYC], P[_K.CMON] = self.amon, self.acyc, self.cmon
        P[_K.CCYC] = self.ccyc_factor * self.ccyc
        P[_K.RDELA], P[_K.RIELA], P[_K.RDCYC], P[_K.RICYC] = (
            self.rd_ela, self.ri_ela, self.rd_cyc, self.ri_cyc)  # fmt: skip
        P[_K.RHYS], P[_K.RMOB], P[_K.XM], P[_K.DILA] = self.rhys, self.rmob, self.xm, self.dila
        P[_K.PTRAC], P[_K.XKIMIN] = self.ptrac, self.xkimin
        P[_K.SUBTOL], P[_K.MAXSUB], P[_K.DRIFTTOL] = (
            self.substep_tol, self.max_substeps, self.drift_tol)  # fmt: skip
        P[_K.SUBFLOOR] = self.substep_floor
        P[_K.REVLAG] = 1.0 if self.reversal == "lagged" else 0.0
        P[_K.MONOLAG] = 1.0 if self.returns == "lagged" else 0.0
        return P

    def initial_state(self, sigma0: Array) -> dict[str, Array]:
        """Internal variables consistent with an existing stress (docs/hujeux.md §6).

        r_k = max(rd_ela, rho_k) (capped at 1), rho_k = q_k / (sin phi |p_k| F_k) at p_c0;
        r_4 = max(ri_ela, |p| / (d |p_c0|)); cyclic radii at rd_cyc / ri_cyc; no memory.
        A mechanism that starts on its surface (rho_k > rd_ela, |p| / (d |p_c0|) > ri_ela)
        starts active, as in code_aster ``nmhuj`` (V24-V27 = 1): a sample consolidated to
        p0 is normally consolidated, and its first unloading (p' falling in an undrained
        test) is a reversal onto the cyclic isotropic segment (swelling), as code_aster
        wtnv133a/wtnv134a require.

        Args:
            sigma0: Initial effective stress (nq, 3, 3) [Pa], compression negative.

        Returns:
            ``{"hujeux": (nq, NS)}`` packed internal variables (see ``hujeux_radii``).

        Raises:
            InputError: A point is in tension, or |p| > d |p_c0| with ``init_pc="error"``.
        """
        sigma0 = np.asarray(sigma0, dtype=np.float64)
        nq = len(sigma0)
        st = np.zeros((nq, _K.NS))
        p = np.trace(sigma0, axis1=1, axis2=2) / 3.0 - self.ptrac
        bad = np.flatnonzero(p >= -1e-7 * abs(self.pref))
        if bad.size:
            raise InputError(
                f"Hujeux initial state: {bad.size} points (first {bad[0]}, p = {p[bad[0]]:.4g} Pa)"
                " are not in compression; give a compressive initial effective stress."
            )
        ratio = np.abs(p) / (self.d * abs(self.pco))
        over = ratio > 1.0
        if np.any(over) and self.init_pc == "error":
            first = np.flatnonzero(over)[0]
            raise InputError(
                f"Hujeux initial state: {over.sum()} points have |p| > d |pco| (first {first}: "
                f"|p| = {abs(p[first]):.4g} Pa > {self.d * abs(self.pco):.4g} Pa); raise |pco| "
                "(key pco of the parameter file) or start below that stress (study material: "
                "--set p0=...); in Python, Hujeux(..., init_pc='harden') starts such points "
                "normally consolidated."
            )
        evp = np.where(over, -np.log(np.maximum(ratio, 1.0)) / self.beta, 0.0)
        pc = self.pco * np.exp(-self.beta * evp)
        st[:, _K.EVP] = evp
        rho4 = np.abs(p) / (self.d * np.abs(pc))
        st[:, _K.R4] = np.maximum(self.ri_ela, np.minimum(rho4, 1.0))
        # a mechanism that starts on its surface (rho > r_el) is marked active, as code_aster
        # nmhuj does (V24-V27 = 1): its first unloading is then a load reversal that opens a
        # cyclic surface. Without it, the isotropic mechanism of a sample consolidated to p0
        # stayed elastic while p' fell (wtnv133a/wtnv134a: no swelling, 5-12x the contraction)
        st[:, _K.ACT + 3] = rho4 > self.ri_ela
        sphi = math.sin(math.radians(self.phi))
        for k in range(3):
            i, j = (k + 1) % 3, (k + 2) % 3
            pk = 0.5 * (sigma0[:, i, i] + sigma0[:, j, j]) - self.ptrac
            qk = np.hypot(0.5 * (sigma0[:, i, i] - sigma0[:, j, j]), sigma0[:, i, j])
            F = 1.0 - self.b * np.log(np.maximum(pk / pc, 1e-300))
            S = sphi * np.abs(pk) * F
            rho = np.where(S > 0, qk / np.where(S > 0, S, 1.0), 1.0)
            st[:, _K.RM + k] = np.clip(rho, self.rd_ela, 1.0)
            st[:, _K.ACT + k] = rho > self.rd_ela
            st[:, _K.RC + k] = self.rd_cyc
        st[:, _K.R4C] = self.ri_cyc
        st[:, _K.S4] = 1.0
        return {"hujeux": st}

    def update(
        self, sigma_n: Array, state_n: dict[str, Array], d_eps: Array
    ) -> tuple[Array, Array, dict[str, Array]]:
        """Update by the chosen ``integration`` (module docstring).

        Args:
            sigma_n: Effective stress at the start (nq, 3, 3) [Pa], already rotated.
            state_n: ``{"hujeux": (nq, NS)}`` from ``initial_state``/``update``; not modified.
            d_eps: Symmetric strain increment (nq, 3, 3), tensor shear.

        Returns:
            sigma (nq, 3, 3), tangent (nq, 3, 3, 3, 3), new state.

        Fixed cost per call (measured, empty batch): ~3.5 us, of which ~2 us here in Python
        (the kernel symmetrises d_eps itself; the parameters are packed once per law), the
        rest numba's dispatch.
        """
        return self.update_with_start_sensitivity(sigma_n, state_n, d_eps)[:3]

    def update_with_start_sensitivity(
        self, sigma_n: Array, state_n: dict[str, Array], d_eps: Array
    ) -> tuple[Array, Array, dict[str, Array], Array | None]:
        """As :meth:`update`, plus S = d sigma / d sigma_n at fixed d_eps, per point.

        The finite-strain stress update rotates the start stress with Grad u, so its
        consistent tangent needs S (``physics/stress_update.py``). Implicit: the exact
        derivative of the converged backward-Euler system(s) (dR_sigma / d sigma_n = -1),
        chained through the sub-steps; the reversal memory pinned at a start stress is held
        fixed, so S is exact except in a step that opens a cyclic surface. Explicit: None
        (the caller uses the identity).

        Returns:
            sigma (nq, 3, 3), tangent (nq, 3, 3, 3, 3), new state, S (nq, 3, 3, 3, 3) or None.
        """
        sig = np.ascontiguousarray(sigma_n, dtype=np.float64)
        st = np.ascontiguousarray(state_n["hujeux"], dtype=np.float64)
        de = np.ascontiguousarray(d_eps, dtype=np.float64)  # symmetrised by the kernel
        if sig.shape != de.shape or sig.shape[1:] != (3, 3) or st.shape != (len(sig), _K.NS):
            raise InputError(
                f"Hujeux.update: shapes sigma {sig.shape}, d_eps {de.shape}, state {st.shape}; "
                f"need (nq, 3, 3), (nq, 3, 3), (nq, {_K.NS})."
            )
        mode = 1 if self.tangent == "continuum" else 0
        S = None
        if self.integration == "implicit":
            kernel = _I if self.backend == "numba" else reference_implicit_kernel()
            dec, mem, frz = self._record(state_n["hujeux"], len(sig))
            level = (1 if self.freeze == "all" else 2) if frz else 0
            sigma, st_new, D, S, _its = kernel.update_points_dec(
                self._packed, sig, st, de, mode, dec, level, mem
            )
            if self._records is not None:  # the flags of this output, for check_step
                self._track(state_n["hujeux"], st_new, dec, frz)
                outputs = self._outputs
                if len(outputs) > 256:  # a driver that never reopens: bounded
                    outputs.clear()
                outputs[id(st_new)] = (st_new, dec, dec[:, _I.D_BAD].copy())
                if log.isEnabledFor(logging.DEBUG):  # per-update counts: where Newton stalls
                    bad = dec[:, _I.D_BAD]
                    log.debug(
                        "update %s (%d points, replay %s): sub-stepped %d (> %d: %d), local "
                        "iterations max %d, explicit fallback %d, tension %d, %s",
                        hex(id(state_n["hujeux"]))[-6:], len(sig), frz,
                        int(np.count_nonzero((st_new[:, _K.NSUB] > 1)
                                             & (st_new[:, _K.NSUB] < 1000))),
                        _I.NACT, int(np.count_nonzero((st_new[:, _K.NSUB] > _I.NACT)
                                                      & (st_new[:, _K.NSUB] < 1000))),
                        int(np.abs(_its).max()) if len(_its) else 0,
                        int(np.count_nonzero(st_new[:, _K.NSUB] >= 1000)),
                        int(np.count_nonzero(st_new[:, _K.TENS] > 0.75)),
                        {n: int(np.count_nonzero(bad & b)) for n, b in _FLAGS.items()
                         if np.any(bad & b)})
        else:
            kernel = _K if self.backend == "numba" else reference_kernel()
            sigma, st_new, D = kernel.update_points(self._packed, sig, st, de, mode)
        return sigma, D, {"hujeux": st_new}, S

    def _track(self, key: Array, st_new: Array, dec: Array, frz: bool) -> None:
        """Append this update's decision counts to the open step's (:meth:`step_stats`)."""
        stats = self._stats
        if stats is None:
            return
        sig = decision_signature(key, st_new)
        prev = stats["last"].get(id(key))
        changed = (decision_changes(prev[1], sig) if prev is not None and prev[0] is key
                   and len(prev[1]) == len(sig) else np.zeros(len(CHANGE_NAMES), np.int64))
        stats["last"][id(key)] = (key, sig)
        nsub = st_new[:, _K.NSUB]
        stats["updates"].append([
            int(frz), *changed.tolist(), int(np.count_nonzero(nsub >= 1000)),
            int(np.count_nonzero((nsub > 1) & (nsub < 1000))),
            int(np.count_nonzero(dec[:, _I.D_BAD])),
        ])

    def _record(self, key: Array, nq: int) -> tuple[Array, Array, bool]:
        """The record of the start state ``key`` in the open step, and whether to replay it.

        The record: decisions (nq, ND) and reversal memory (nq, NMEM) (``_hujeux_implicit``).
        """
        records = self._records
        if records is None:  # no step open: decide anew
            return np.zeros((nq, _I.ND), dtype=np.int64), np.zeros((nq, _I.NMEM)), False
        entry = records.get(id(key))
        if entry is None or entry[0] is not key or len(entry[1]) != nq:
            if len(records) > 64:  # a driver that never reopens: bounded
                records.clear()
            # the key array is held, so its id is not reused while the record lives
            entry = records[id(key)] = [key, np.zeros((nq, _I.ND), dtype=np.int64), 0,
                                        np.zeros((nq, _I.NMEM))]
            # the step's sub-step count: taken by the first update (0) or by every one (-1)
            entry[1][:, _I.D_NSS] = 0 if self.substeps == "step" else -1
        entry[2] += 1
        if self._frozen is not None:  # the driver decides when to freeze (freeze_step)
            return entry[1], entry[3], self._frozen
        return entry[1], entry[3], entry[2] > DECIDING_UPDATES

    def consolidated_pc(self, sigma: Array, target: float = 0.98) -> Array:
        """Per point the smallest |p_c| >= |p_c0| that keeps every mechanism inside at ``sigma``.

        Deviatoric mechanisms (docs/hujeux.md, yield functions): rho_k <= ``target``, i.e.
        F_k >= q_k / (target sin phi |p_k|), i.e. |p_c| >= |p_k| exp(-(1 - q_k / (target
        sin phi |p_k|)) / b) (capped at 50 |p_k|: beyond it the point keeps returning, which
        the caller reports); isotropic mechanism: r_4 <= 1, i.e. |p_c| >= |p| / d. A relative
        margin of 1e-9 keeps the point strictly inside.

        Args:
            sigma: Effective stress (nq, 3, 3) [Pa], compression negative.
            target: Largest deviatoric mobilisation rho_k allowed at the start.

        Returns:
            |p_c| (nq,) [Pa], > 0.
        """
        sigma = np.asarray(sigma, dtype=np.float64)
        p = np.trace(sigma, axis1=1, axis2=2) / 3.0 - self.ptrac
        need = np.maximum(abs(self.pco), np.abs(p) / self.d)
        sphi = np.sin(np.radians(self.phi))
        for k in range(3):  # mechanism planes: a fixed axis
            i, j = (k + 1) % 3, (k + 2) % 3
            pk = np.abs(0.5 * (sigma[:, i, i] + sigma[:, j, j]) - self.ptrac)
            qk = np.hypot(0.5 * (sigma[:, i, i] - sigma[:, j, j]), sigma[:, i, j])
            ratio = qk / (target * sphi * np.maximum(pk, 1e-30))
            if self.b > 0:
                need = np.maximum(need, pk * np.exp(np.minimum(-(1.0 - ratio) / self.b,
                                                               np.log(50.0))))
        return need * (1.0 + 1e-9)

    def consolidated_state(
        self, sigma: Array, target: float = 0.98, ocr: float = 1.0
    ) -> dict[str, Array]:
        """Internal variables at ``sigma`` with a per-point critical pressure (over-consolidated).

        :meth:`initial_state` starts every point at the law's p_c0 (``init_pc="harden"`` raises
        p_c only where |p| > d |p_c0|, to r_4 = 1). For K0-like construction stresses that can
        put a Cam-clay-like surface (b near 1) outside its deviatoric surfaces: at r_4 = 1 the
        surface shrinks to its tip and the first update would return the stress without strain
        (an unbalanced load at t = 0). Here each point gets the p_c of
        :meth:`consolidated_pc`; eps_v^p = -ln(p_c / p_c0) / beta records that hardening
        (p_c = p_c0 exp(-beta eps_v^p), docs/hujeux.md) and the radii are those of
        :meth:`initial_state` at the point's own p_c.

        ``ocr`` > 1 starts the point over-consolidated with an elastic range: the radii r_k,
        r_4 are those of the normally consolidated state above (every mechanism on its
        surface), then |p_c| is raised by the factor ``ocr`` (a further plastic compaction
        eps_v^p -= ln(ocr) / beta, as a past load above today's would have left). At the
        same stress that lowers every mobilisation, rho_k = q_k / (sin phi |p_k| F_k) with
        F_k = 1 - b ln(p_k / p_c) larger by b ln(ocr), and rho_4 = |p| / (d |p_c|) smaller by
        1 / ocr: the stress lies strictly inside every surface and a small load cycle stays
        elastic. ``ocr`` = 1 is the start on the surfaces.

        Args:
            sigma: Effective stress (nq, 3, 3) [Pa], compression negative.
            target: Largest deviatoric mobilisation rho_k allowed at the start.
            ocr: Over-consolidation ratio on p_c, >= 1.

        Returns:
            ``{"hujeux": (nq, NS)}`` internal variables, as :meth:`initial_state`.
        """
        if not (math.isfinite(ocr) and ocr >= 1.0):
            raise InputError(f"ocr={ocr}: need a finite over-consolidation ratio >= 1 [-]")
        sigma = np.asarray(sigma, dtype=np.float64)
        need = self.consolidated_pc(sigma, target)
        rows = [  # once per run, outside any hot loop: the radii at each point's own p_c
            replace(self, pco=-float(c), init_pc="error").initial_state(sigma[q:q + 1])["hujeux"]
            for q, c in enumerate(need)
        ]
        st = np.concatenate(rows) if rows else np.zeros((0, _K.NS))
        st[:, _K.EVP] = -np.log(ocr * need / abs(self.pco)) / self.beta
        if ocr > 1.0:  # strictly inside every surface: no mechanism starts active
            st[:, _K.ACT:_K.ACT + 4] = 0.0
        return {"hujeux": st}


def hujeux_radii(state: dict[str, Array]) -> dict[str, Array]:
    """Named views of the packed Hujeux state.

    Returns r (nq, 4) monotonic r1..r4, rc (nq, 4) cyclic r1c..r4c, eps_v_p (nq,), mode
    (nq, 4) (1 = cyclic), nsub (nq,) sub-steps used, budget_exhausted (nq,) True where the
    sub-step budget ran out (the rest of the increment was not applied), drift
    (nq,) max relative yield drift.
    """
    st = state["hujeux"]
    return {
        "r": st[:, [_K.RM, _K.RM + 1, _K.RM + 2, _K.R4]],
        "rc": st[:, [_K.RC, _K.RC + 1, _K.RC + 2, _K.R4C]],
        "eps_v_p": st[:, _K.EVP],
        "mode": st[:, [_K.MODE, _K.MODE + 1, _K.MODE + 2, _K.MODE4]],
        "nsub": np.abs(st[:, _K.NSUB]),
        "budget_exhausted": st[:, _K.NSUB] < 0,
        "drift": st[:, _K.DRIFT],
    }


def load_hujeux_params(path: str | Path, **options: object) -> Hujeux:
    """Read a TOML parameter file and validate it before any computation.

    Args:
        path: TOML file with exactly the keys ``HUJEUX_KEYS`` (plus optional ``name``,
            ``source``, ``notes`` strings), Pa and degrees, code_aster signs.
        options: Non-TOML options of :class:`Hujeux` (``tangent``, ``substep_tol``, ...).

    Raises:
        InputError: missing file, TOML syntax error, missing or unknown key, non-numeric
            value, wrong sign convention, inconsistent radii (r_el >= r_hys ...).
    """
    from dolfinx_meshfree.io.readers import read_toml

    path = Path(path)
    data = read_toml(path, "Hujeux parameter file")  # missing, binary or bad TOML: one message
    missing = [k for k in HUJEUX_KEYS if k not in data]
    if missing:
        raise InputError(f"{path}: missing keys {', '.join(missing)} (all of {HUJEUX_KEYS}).")
    unknown = sorted(set(data) - set(HUJEUX_KEYS) - set(_META_KEYS))
    if unknown:
        raise InputError(
            f"{path}: unknown keys {', '.join(unknown)}; valid keys: {', '.join(HUJEUX_KEYS)}."
        )
    opt_names = {f.name for f in fields(Hujeux)} - set(HUJEUX_KEYS)
    wrong = sorted(set(options) - opt_names)
    if wrong:
        raise InputError(f"unknown Hujeux options {wrong}; valid: {sorted(opt_names)}.")
    values = {k: data[k] for k in HUJEUX_KEYS}
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(f"{path}: {k} = {v!r} is not a number.")
    try:
        return Hujeux(**{k: float(v) for k, v in values.items()}, **options)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from exc
