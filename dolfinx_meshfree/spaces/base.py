"""The approximation-space interface: operators from DOFs to values and gradients at points.

Every space (finite elements, meshfree families, coupled) yields the same
:class:`PointOperators` at a :class:`~dolfinx_meshfree.quadrature.Quadrature`, and the one
assembler of :mod:`dolfinx_meshfree.assembly` consumes them.

Storage is *padded neighbour form*: for each point q, the indices of the m basis functions
that do not vanish there and their values and gradients. It is the natural output of both
FE tabulation (m = DOFs per cell) and meshfree evaluation (m = neighbours in the support),
and lets the assembler scatter without sparse-matrix products. ``phi`` and ``dphi`` give the
same data as scipy CSR matrices (nq, N), the form DESIGN.md describes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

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
        """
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


def from_csr(
    phi: sp.csr_array, dphi: tuple[sp.csr_array, ...], w: Array
) -> PointOperators:
    """Padded operators from CSR values (nq, N) and gradients (same sparsity pattern as phi)."""
    phi = sp.csr_array(phi)
    phi.sort_indices()
    nq, n = phi.shape
    counts = np.diff(phi.indptr)
    m = int(counts.max(initial=0))
    rows = np.repeat(np.arange(nq), counts)
    slot = np.arange(phi.nnz) - phi.indptr[rows]
    index = np.full((nq, m), -1, dtype=np.int64)
    index[rows, slot] = phi.indices
    values = np.zeros((nq, m, 1 + len(dphi)))
    values[rows, slot, 0] = phi.data
    for k, d in enumerate(dphi):
        # align each gradient with phi's pattern (gradients may have extra or fewer zeros)
        values[rows, slot, 1 + k] = sp.csr_array(d)[rows, phi.indices]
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
