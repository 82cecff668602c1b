"""Lumped (diagonal) mass matrices: row sum for linear FE and meshfree, HRZ for quadratic FE.

The consistent mass M_ab = int rho phi_a phi_b dOmega_0 (blocked: the same for every
displacement component) is replaced by a diagonal one (``Options.mass = "lumped"``, as
OpenSees's ``-lMass`` for its elements):

* **row sum** m_a = sum_b M_ab = int rho phi_a (partition of unity) -- P1/Q1 elements and
  every meshfree space (Hughes, *The Finite Element Method*, 1987, §7.3.2);
* **HRZ** (Hinton, Rock & Zienkiewicz, Earthquake Eng. Struct. Dyn. 4, 1976) for quadratic
  elements, whose row sums are zero or negative at the vertices (P2): per cell c, the
  diagonal D_ca = int_c rho phi_a^2 scaled to the cell's mass, m_a = sum_c m_c D_ca / sum_b D_cb,
  m_c = int_c rho (positive by construction).

Both keep the total mass of each component (sum_a m_a = int rho). A non-positive lumped mass
(row sums of shape functions that are not positive: measured on the El Infiernillo section,
2 of 379 nodes for RKPM and EFGM, 42 for RPIM) is refused; ``mass=lumped-hrz`` applies HRZ
to any space (positive by construction).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.errors import InputError

__all__ = ["MASSES", "blocked_diagonal", "lumped_mass", "lumping_rule"]

Array = npt.NDArray[np.float64]
MASSES = ("consistent", "lumped", "lumped-hrz")


def lumping_rule(space: Any, mass: str = "lumped") -> str:
    """``hrz`` for ``lumped-hrz`` and FE spaces of degree >= 2, else ``row-sum`` (docstring)."""
    if mass == "lumped-hrz":
        return "hrz"
    degree = getattr(space, "degree", None)
    if getattr(space, "V", None) is not None and degree is not None and int(degree) >= 2:
        return "hrz"
    return "row-sum"


def lumped_mass(op: Any, cell: npt.NDArray[np.integer], rho: Array | float, rule: str
                ) -> Array:
    """Diagonal of the lumped mass, one value per scalar basis function, (N,) [kg].

    Args:
        op: PointOperators of the displacement space at the cell quadrature.
        cell: Cell of each quadrature point, (nq,).
        rho: Density per point (nq,) or a scalar [kg/m^3].
        rule: ``row-sum`` or ``hrz``.

    Raises:
        InputError: a lumped mass is not positive (use mass=consistent).
    """
    nq, m = op.index.shape
    wr = op.w * np.broadcast_to(np.asarray(rho, dtype=np.float64), (nq,))
    q, slot = np.nonzero(op.index >= 0)
    node = op.index[q, slot]
    phi = op.values[q, slot, 0]
    if rule == "row-sum":  # sum_b M_ab = int rho phi_a sum_b phi_b
        total = np.zeros(nq)
        np.add.at(total, q, phi)
        lumped = np.bincount(node, wr[q] * phi * total[q], minlength=op.n)
    elif rule == "hrz":
        ncell = int(cell.max()) + 1 if nq else 0
        D = sp.csr_array((wr[q] * phi**2, (cell[q], node)), shape=(ncell, op.n))  # sums pairs
        m_c = np.bincount(cell, wr, minlength=ncell)
        d_c = np.asarray(D.sum(axis=1)).ravel()
        scale = np.divide(m_c, d_c, out=np.zeros(ncell), where=d_c > 0)
        lumped = D.T @ scale
    else:
        raise ValueError(f"lumping rule {rule!r}: row-sum or hrz")
    bad = lumped <= 1e-10 * np.max(np.abs(lumped), initial=0.0)  # zero up to round-off too
    if np.any(bad):
        raise InputError(
            f"mass=lumped: {int(np.sum(bad))} of {op.n} lumped masses are not positive "
            f"({rule}) for this space; use mass=lumped-hrz or mass=consistent"
        )
    return lumped


def blocked_diagonal(lumped: Array, d: int) -> sp.csr_array:
    """The (N d, N d) diagonal mass of d displacement components (blocked numbering)."""
    return sp.csr_array(sp.diags_array(np.repeat(lumped, d)))
