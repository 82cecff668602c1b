"""Lagrange multipliers for essential boundary data: the saddle-point system of a static solve.

**Lagrange multipliers** [BEL 95]: for meshfree spaces lambda is piecewise constant on the
Dirichlet facets (one value per facet and constrained component), so lambda = -sigma n may
jump at corners (a continuous P1 lambda fails the patch test there); for P1 / Q1 spaces
lambda is continuous on the boundary vertices (P0 would be unstable: the trace of P1 on an
even boundary loop has an alternating mode that no facet mean sees); the saddle-point system is
[[K, G^T], [G, 0]] [d; lambda] = [f; q], G = int_Gamma_u N_K phi_I, q = int_Gamma_u N_K g.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector
from dolfinx_meshfree.spaces.coupled import vertex_space

__all__ = ["lagrange_system", "solve_saddle"]

Array = npt.NDArray[np.float64]


def lagrange_system(
    K: sp.csr_array,
    b: Array,
    tm: Any,
    space: Any,
    dirichlet: Sequence[Any],
    c: int,
    boundary_rule: Any,
) -> tuple[sp.csr_array, Array, int]:
    """Saddle-point system of the Lagrange-multiplier technique (module docstring).

    ``boundary_rule(facets)`` gives the facet quadrature (facet-major point order).

    Returns:
        (A, rhs, n_multipliers); the unknowns are [coefficients (N c); multipliers].
    """
    from dolfinx_meshfree.spaces import FESpace

    blocks, rhs = [], []
    if isinstance(space, FESpace) and space.degree == 1:
        # P1 / Q1: continuous multipliers on the boundary vertices (P0 per facet would leave the
        # alternating mode of an even boundary loop in the null space of G; the trace is fully
        # constrained, so lambda's corner jump does not matter)
        lam, _ = vertex_space(tm.mesh)
        G = sp.csr_array((lam.n * c, space.n * c))
        q = np.zeros(lam.n * c)
        for bc in dirichlet:
            fq = boundary_rule(tm.facets(bc.group))
            fop, lop = space.operators(fq), lam.operators(fq)
            a = np.zeros((fq.size, c, 1 + fop.gdim, c, 1 + fop.gdim))
            f = np.zeros((fq.size, c, 1 + fop.gdim))
            g = bc.value(fq.x, 0.0)
            for i in bc.components:
                a[:, i, 0, i, 0] = 1.0
                f[:, i, 0] = g[:, i]
            G = G + assemble_matrix(lop, fop, a)
            q += assemble_vector(lop, f)
        G = sp.csr_array(G)
        rowsum = np.abs(G).sum(axis=1)  # hats of off-facet vertices are ~1e-17 on the facet
        keep = np.flatnonzero(rowsum > 1e-10 * rowsum.max())
        blocks, rhs = [sp.csr_array(G[keep])], [q[keep]]
    for bc in dirichlet if not blocks else ():
        fq = boundary_rule(tm.facets(bc.group))
        nf = len(tm.facets(bc.group))
        nr = fq.size // max(nf, 1)
        facet = np.repeat(np.arange(nf), nr)  # facet_quadrature is facet-major
        Pf = sp.csr_array((fq.w, (facet, np.arange(fq.size))), shape=(nf, fq.size))
        Gs = sp.csr_array(Pf @ space.operators(fq).phi)  # int_f phi_I (nf, N)
        g = Pf @ bc.value(fq.x, 0.0)  # int_f g (nf, c)
        for i in bc.components:
            E = sp.csr_array(
                (np.ones(space.n), (np.arange(space.n), np.arange(space.n) * c + i)),
                shape=(space.n, space.n * c),
            )
            blocks.append(sp.csr_array(Gs @ E))
            rhs.append(g[:, i])
    G = sp.csr_array(sp.vstack(blocks, format="csr"))
    q = np.concatenate(rhs)
    rows = np.arange(G.shape[0])
    A = sp.block_array([[K, G.T], [G, None]], format="csr")
    return sp.csr_array(A), np.concatenate([b, q]), len(rows)


def solve_saddle(A: Any, b: Array) -> Array:
    """Sparse LU with partial pivoting (SuperLU via scipy) of a saddle-point system.

    PETSc/MUMPS as configured in linear.solve (null-pivot detection) flags false null pivots in
    the zero block on some layouts (regular patch36 with meshfree spaces), MUMPS without it
    stops as singular, and SuperLU_dist's static pivoting is inaccurate; scipy's SuperLU with
    partial pivoting solves them to round-off. Serial only (like the rest of this module).
    """
    import scipy.sparse.linalg as sla

    x = sla.spsolve(sp.csc_array(A), b)
    if not np.all(np.isfinite(x)):
        raise RuntimeError(
            "Lagrange-multiplier system is singular: too many multipliers for "
            "the boundary trace of the space (inf-sup); use dirichlet=nitsche"
        )
    return x
