"""Nitsche and penalty terms of essential boundary data, for the static and dynamic solvers.

Symmetric Nitsche on a facet quadrature, for a flux tensor D (c, d, c, d) (elasticity: the
elastic tensor; Darcy: the mobility times the identity) and the projection Pr onto the
constrained components:

    -<Pr flux(u) n, v> - <Pr flux(v) n, u - g> + beta <Pr (u - g), v>,

beta = alpha * stiffness / h; ``penalty`` keeps the last term alone. :func:`nitsche_terms`
gives the pointwise integrands for the one assembler; :class:`NitscheEntry` is a displacement
group of the dynamic driver (constant tangent, data at t by :func:`nitsche_rhs`);
:class:`PressureNitsche` the prescribed pressure with its per-step penalty.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector
from dolfinx_meshfree.spaces.base import PointOperators

__all__ = ["NitscheEntry", "PointPenalty", "PressureNitsche", "nitsche_rhs", "nitsche_terms"]

Array = npt.NDArray[np.float64]


def nitsche_terms(
    op: PointOperators,
    normal: Array,
    D: Array,
    comps: Sequence[int],
    g: Array,
    beta: float,
    penalty_only: bool,
) -> tuple[Array, Array]:
    """Pointwise tangent (nq, c, 1+d, c, 1+d) and right-hand side (nq, c, 1+d) of Nitsche.

    The terms of the module docstring for the flux tensor ``D`` (c, d, c, d) on facet points
    with outward ``normal`` (nq, d), data ``g`` (nq, c) on the components ``comps``;
    ``penalty_only`` keeps the beta term alone.
    """
    nq, d = normal.shape
    c = D.shape[0]
    Pr = np.zeros(c)
    Pr[list(comps)] = 1.0
    Cn = np.einsum("ikjl,qk->qijl", D, normal)  # (flux(u) n)_i per u_j,l
    a = np.zeros((nq, c, 1 + d, c, 1 + d))
    f = np.zeros((nq, c, 1 + d))
    a[:, :, 0, :, 0] = beta * np.diag(Pr)
    f[:, :, 0] = beta * Pr * g
    if not penalty_only:
        a[:, :, 0, :, 1:] -= Pr[None, :, None, None] * Cn  # -v . Pr sigma(u) n
        # -(sigma(v) n) . Pr u: test component i, slot 1+l; trial component j, value slot
        a[:, :, 1:, :, 0] -= np.einsum("qjil,j->qilj", Cn, Pr)
        f[:, :, 1:] -= np.einsum("qjil,j,qj->qil", Cn, Pr, g)
    return a, f


@dataclass(frozen=True)
class PointPenalty:
    """Per-point pressure penalty of a step: beta_q = darcy_q + storage_q * rate."""

    rate: float
    values: Array  # (nf,)


@dataclass(frozen=True)
class PressureNitsche:
    """Nitsche / penalty terms of a prescribed pressure on a facet group (non-interpolating p).

    The mass equation's pressure scale is K^/h (Darcy) in the drained limit but h S / (theta dt)
    (storage S = n0 beta_w + 1/M, the drained skeleton counting as storage through the
    coupling) in the undrained limit, so the penalty is beta = alpha (K^/h + h S/(theta dt)),
    re-evaluated per step; with beta = alpha K^/h alone the drained boundary would fade as
    K^ dt -> 0. The consistency terms are those of :mod:`dolfinx_meshfree.solvers.static`.

    Per-point fields (``mobility`` and ``storage`` arrays at the facet points): the consistency
    terms use K^ point by point and the penalty is per point, beta_q = alpha (K^_q/h +
    h S_q/(theta dt)) (:class:`PointPenalty`); scalars keep one beta for the group.
    """

    fop: Any
    fq: Any
    bc: Any
    D: Array
    consistency: sp.csr_array  # -<K grad p . n, q> - <K grad q . n, p>
    boundary_mass: sp.csr_array  # <p, q> on the group (per point: <alpha K^/h p, q>)
    penalty_only: bool
    darcy: float | Array  # alpha K^ / h (per facet point when the fields are)
    storage: float | Array  # alpha h S
    storage_mass: sp.csr_array | None = None  # per point: <alpha h S p, q>
    kq: Array | None = None  # per point: K^ at the facet points (consistency scale)

    @staticmethod
    def build(fop, fq, bc, mobility, penalty_only, alpha, h, storage) -> PressureNitsche:
        """Assemble the constant parts (``mobility``, ``storage``: scalars or per point)."""
        d = fq.normal.shape[1]
        zero = np.zeros((fq.size, 1))
        if np.ndim(mobility) == 0 and np.ndim(storage) == 0:
            D = mobility * np.eye(d)[None, :, None, :]
            a_cons, _ = nitsche_terms(fop, fq.normal, D, (0,), zero, 0.0, False)
            a_pen, _ = nitsche_terms(fop, fq.normal, D, (0,), zero, 1.0, True)
            cons = assemble_matrix(fop, fop, a_cons)
            if penalty_only:
                cons = sp.csr_array(cons.shape)
            return PressureNitsche(fop, fq, bc, D, cons, assemble_matrix(fop, fop, a_pen),
                                    penalty_only, alpha * mobility / h, alpha * h * storage)
        kq = np.broadcast_to(np.asarray(mobility, float), (fq.size,)).copy()
        sq = np.broadcast_to(np.asarray(storage, float), (fq.size,)).copy()
        D = np.eye(d)[None, :, None, :]  # unit mobility: the terms are linear in K^
        a_cons, _ = nitsche_terms(fop, fq.normal, D, (0,), zero, 0.0, False)
        a_pen, _ = nitsche_terms(fop, fq.normal, D, (0,), zero, 1.0, True)
        cons = assemble_matrix(fop, fop, kq[:, None, None, None, None] * a_cons)
        if penalty_only:
            cons = sp.csr_array(cons.shape)
        darcy, stor = alpha * kq / h, alpha * h * sq
        return PressureNitsche(
            fop, fq, bc, D, cons,
            assemble_matrix(fop, fop, darcy[:, None, None, None, None] * a_pen), penalty_only,
            darcy, stor, assemble_matrix(fop, fop, stor[:, None, None, None, None] * a_pen), kq,
        )

    def beta(self, rate: float) -> float | PointPenalty:
        """Penalty for a step whose d pdot / d p is ``rate`` = 1/(theta dt) (0: static)."""
        if self.kq is None:
            return self.darcy + self.storage * rate
        return PointPenalty(rate, self.darcy + self.storage * rate)

    def matrix(self, beta: float | PointPenalty) -> sp.csr_array:
        """Tangent (and residual operator) of the terms."""
        if isinstance(beta, PointPenalty):
            return sp.csr_array(self.consistency + self.boundary_mass
                                + beta.rate * self.storage_mass)
        return sp.csr_array(self.consistency + beta * self.boundary_mass)

    def rhs(self, t: float, beta: float | PointPenalty) -> Array:
        """Right-hand side for the prescribed p(X, t)."""
        g = np.asarray(self.bc.value(self.fq.x, t), float).reshape(self.fq.size, 1)
        _, f_pen = nitsche_terms(self.fop, self.fq.normal, self.D, (0,), g, 1.0, True)
        if isinstance(beta, PointPenalty):
            b = assemble_vector(self.fop, beta.values[:, None, None] * f_pen)
        else:
            b = beta * assemble_vector(self.fop, f_pen)
        if not self.penalty_only:
            _, f_cons = nitsche_terms(self.fop, self.fq.normal, self.D, (0,), g, 0.0, False)
            if self.kq is not None:
                f_cons = self.kq[:, None, None] * f_cons
            b += assemble_vector(self.fop, f_cons)
        return b


@dataclass(frozen=True)
class NitscheEntry:
    """Nitsche / penalty terms of a prescribed displacement on one facet group.

    Attributes:
        fop: Operators of the space at the facet points ``fq``.
        fq: Facet quadrature of the group (points, weights, outward normals).
        bc: The boundary datum (``group``, ``components``, ``value(X, t)``).
        D: Flux tensor (c, d, c, d) of the consistency terms.
        beta: Penalty parameter alpha * E / h.
        matrix: Assembled tangent of the terms (constant: linearised about Omega_0).
        penalty_only: The beta term alone (``dirichlet=penalty``).
    """

    fop: Any
    fq: Any
    bc: Any
    D: Array
    beta: float
    matrix: sp.csr_array
    penalty_only: bool


def nitsche_rhs(entries: Sequence[NitscheEntry], t: float, c: int) -> Array | None:
    """Right-hand side of the Nitsche / penalty terms of ``entries`` for the data at t.

    ``c`` is the number of field components (1: pressure, every component constrained).
    None if there are no entries.
    """
    out = None
    for e in entries:
        if c == 1:
            g = np.asarray(e.bc.value(e.fq.x, t), float).reshape(e.fq.size, 1)
            comps = (0,)
        else:
            g = np.asarray(e.bc.value(e.fq.x, t), float).reshape(e.fq.size, c)
            comps = e.bc.components
        _, f = nitsche_terms(e.fop, e.fq.normal, e.D, comps, g, e.beta, e.penalty_only)
        b = assemble_vector(e.fop, f)
        out = b if out is None else out + b
    return out
