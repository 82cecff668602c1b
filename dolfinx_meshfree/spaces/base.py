"""The approximation-space interface: operators from DOFs to values and gradients at points.

Every space (finite elements, meshfree families, coupled) yields the same
:class:`PointOperators` at a :class:`~dolfinx_meshfree.quadrature.Quadrature`, and the one
assembler of :mod:`dolfinx_meshfree.assembly` consumes them.

Storage is *padded neighbour form*: for each point q, the indices of the m basis functions
that do not vanish there and their values and gradients. It is the natural output of both
FE tabulation (m = DOFs per cell) and meshfree evaluation (m = neighbours in the support),
and lets the assembler scatter without sparse-matrix products. ``phi`` and ``dphi`` give the
same data as scipy CSR matrices (nq, N), the form of the data flow in docs/architecture.md.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

__all__ = ["PointOperators", "Space", "from_csr"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PointOperators:
    """Scalar basis functions of one space at the quadrature points (built once per run).

    Attributes:
        index: Basis-function indices, shape (nq, m), int64; -1 in padded slots.
        values: Values and gradients, shape (nq, m, 1 + gdim): ``[..., 0]`` = phi,
            ``[..., 1 + k]`` = d phi / d X_k (reference configuration Omega_0); zero in padding.
        w: Quadrature weight times |det J|, shape (nq,).
        n: Number of scalar basis functions N of the space on this process.
    """

    index: npt.NDArray[np.int64]
    values: Array
    w: Array
    n: int

    @property
    def gdim(self) -> int:
        """Geometric dimension d."""
        return self.values.shape[2] - 1

    def _csr(self, k: int) -> sp.csr_array:
        nq, m = self.index.shape
        mask = self.index >= 0
        rows = np.broadcast_to(np.arange(nq)[:, None], (nq, m))[mask]
        return sp.csr_array(
            (self.values[..., k][mask], (rows, self.index[mask])), shape=(nq, self.n)
        )

    @property
    def phi(self) -> sp.csr_array:
        """Values as CSR (nq, N)."""
        return self._csr(0)

    @property
    def dphi(self) -> tuple[sp.csr_array, ...]:
        """Gradients as d CSR matrices (nq, N): d/dX_k."""
        return tuple(self._csr(1 + k) for k in range(self.gdim))

    def interpolate(self, coefficients: Array) -> tuple[Array, Array]:
        """Field values (nq, c) and gradients (nq, c, d) from nodal coefficients (N, c).

        For non-interpolating (meshfree) spaces, ``coefficients`` are not nodal values.
        Compiled (:meth:`value` and :meth:`gradient` give one of the two alone);
        :meth:`interpolate_reference` is the numpy twin the tests compare with.
        """
        coef, squeeze = self._coefficients(coefficients)
        out = _gather(self, coef, 0, 1 + self.gdim)
        u, grad = out[:, :, 0], out[:, :, 1:]
        if squeeze:
            return u[:, 0], grad[:, 0, :]
        return u, grad

    def value(self, coefficients: Array) -> Array:
        """Field values (nq, c) (or (nq,) from (N,)) only: no gradient is computed."""
        coef, squeeze = self._coefficients(coefficients)
        u = _gather(self, coef, 0, 1)[:, :, 0]
        return u[:, 0] if squeeze else u

    def gradient(self, coefficients: Array) -> Array:
        """Field gradients (nq, c, d) (or (nq, d) from (N,)) only: no value is computed."""
        coef, squeeze = self._coefficients(coefficients)
        g = _gather(self, coef, 1, 1 + self.gdim)
        return g[:, 0, :] if squeeze else g

    def _coefficients(self, coefficients: Array) -> tuple[Array, bool]:
        coef = np.asarray(coefficients, dtype=np.float64)
        squeeze = coef.ndim == 1
        return np.ascontiguousarray(coef.reshape(self.n, -1)), squeeze

    def interpolate_reference(self, coefficients: Array) -> tuple[Array, Array]:
        """Pure numpy version of :meth:`interpolate` (gather + einsum), for tests."""
        coef = np.asarray(coefficients, dtype=float)
        squeeze = coef.ndim == 1
        coef = coef.reshape(self.n, -1)
        padded = np.concatenate([coef, np.zeros((1, coef.shape[1]))])  # index -1 -> zero row
        local = padded[self.index]  # (nq, m, c)
        u = np.einsum("qm,qmc->qc", self.values[..., 0], local)
        grad = np.einsum("qmk,qmc->qck", self.values[..., 1:], local)
        if squeeze:
            return u[:, 0], grad[:, 0, :]
        return u, grad


def _gather(op: PointOperators, coef: Array, k0: int, k1: int) -> Array:
    """(nq, c, k1 - k0): slots k0..k1-1 (0 value, 1 + k d/dX_k) of the field ``coef`` (N, c)."""
    out = np.empty((len(op.w), coef.shape[1], k1 - k0))
    _gather_kernel(coef.shape[1], k1 - k0)(op.index, op.values, coef, k0, out)
    return out


@functools.cache
def _gather_kernel(c: int, nk: int):
    """The compiled gather for ``c`` components and ``nk`` slots.

    The counts are compile-time constants, so the small loops unroll, as in the assembler's
    kernels; numba caches each on disk.
    """

    @numba.njit(cache=True)
    def gather(index, values, coef, k0, out):  # noqa: ANN001, ANN202
        # out (nq, c, nk) is written: the sum over the point's basis functions, in slot order
        nq, m = index.shape
        acc = np.zeros((c, nk))
        for q in range(nq):
            acc[:] = 0.0
            for a in range(m):
                node = index[q, a]
                if node < 0:
                    continue
                for i in range(c):
                    ci = coef[node, i]
                    for k in range(nk):
                        acc[i, k] += values[q, a, k0 + k] * ci
            for i in range(c):
                for k in range(nk):
                    out[q, i, k] = acc[i, k]

    return gather


def from_csr(
    phi: sp.csr_array, dphi: tuple[sp.csr_array, ...], w: Array
) -> PointOperators:
    """Padded operators from CSR values and gradients (nq, N) at the same points.

    The pattern is the union of the patterns of ``phi`` and ``dphi``: smoothed or corrected
    gradients (SCNI, VCI) can be non-zero where phi vanishes (e.g. phi_J(x_I) = delta_IJ).
    """
    mats = [sp.csr_array(m) for m in (phi, *dphi)]
    ones = [sp.csr_array((np.ones(m.nnz), m.indices, m.indptr), shape=m.shape) for m in mats]
    pattern = sum(ones[1:], ones[0]).tocsr()
    pattern.sort_indices()
    nq, n = pattern.shape
    counts = np.diff(pattern.indptr)
    m = int(counts.max(initial=0))
    rows = np.repeat(np.arange(nq), counts)
    slot = np.arange(pattern.nnz) - pattern.indptr[rows]
    index = np.full((nq, m), -1, dtype=np.int64)
    index[rows, slot] = pattern.indices
    values = np.zeros((nq, m, len(mats)))
    for k, mat in enumerate(mats):  # value + d gradients: a small fixed axis
        values[rows, slot, k] = np.asarray(mat[rows, pattern.indices]).ravel()
    return PointOperators(index=index, values=values, w=np.asarray(w, dtype=float), n=n)


class Space(Protocol):
    """What the assembler needs from an approximation space (FE or meshfree)."""

    @property
    def n(self) -> int:
        """Number of scalar basis functions on this process."""
        ...

    def operators(self, quadrature) -> PointOperators:  # noqa: ANN001
        """Values and gradients of all basis functions at the quadrature points."""
        ...

    def nodal_matrix(self) -> sp.csr_array:
        """Matrix mapping coefficients (N,) to field values at the space's nodes (post-process)."""
        ...

    def node_coordinates(self) -> Array:
        """Coordinates (N_nodes, gdim) where :meth:`nodal_matrix` evaluates the field."""
        ...
