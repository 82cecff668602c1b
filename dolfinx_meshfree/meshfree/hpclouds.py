"""h-p clouds (Duarte-Oden): MLS functions times a secondary basis, thesis (1.19)-(1.20).

u^h(x) = sum_I phi_I(x) [d_I + sum_k L_Ik(x) d_Ik], with phi_I the EFGM function of order
``basis_order`` and L_I the monomials of total degree basis_order+1 .. ``hp_order`` (so that
m_I = (hp_order+1)(hp_order+2)/2 - m in 2D, (1.20)).

L_Ik are the global monomials of Fig. 1.5 written in a centred, scaled frame,
((x - x_c)/H)^alpha with x_c the centre and H the half-extent of the node set's bounding box
(for conditioning).  The shift only adds terms of degree <= basis_order, which the primary
DOFs d_I reproduce, so the enriched space contains every polynomial of degree <= hp_order.
(Node-centred monomials ((x - x_I)/h_I)^alpha would not: the dropped low-degree terms then
have node-dependent coefficients.)  As the
literature warns (and the thesis does not discuss), PU times polynomials can be linearly
dependent, so a stiffness matrix built on these DOFs may be singular.

DOF layout: node I owns DOFs I * p + k, k = 0 for d_I and k = 1.. for d_Ik, p = 1 + m_I.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.meshfree.mls import basis, efgm, exponents
from dolfinx_meshfree.meshfree.neighbors import Neighbors

if TYPE_CHECKING:
    from dolfinx_meshfree.meshfree.settings import MeshfreeSettings

__all__ = ["METHODS", "hpclouds", "secondary_exponents", "secondary_frame"]

Array = npt.NDArray[np.float64]


def secondary_exponents(order: int, hp_order: int, d: int) -> npt.NDArray[np.int64]:
    """Exponents of the secondary basis L_I: degrees order+1 .. hp_order, shape (m_I, d)."""
    return exponents(hp_order, d)[exponents(order, d).shape[0] :]


def secondary_frame(nodes: Array) -> tuple[Array, float]:
    """Centre x_c (d,) and half-extent H of the nodes' bounding box for L_I."""
    lo, hi = nodes.min(axis=0), nodes.max(axis=0)
    return 0.5 * (lo + hi), float(max(0.5 * np.max(hi - lo), np.finfo(float).tiny))


def hpclouds(
    points: Array, nodes: Array, nbr: Neighbors, radii: Array, settings: MeshfreeSettings
) -> tuple[Array, Array, Array]:
    """h-p cloud functions phi_I * {1, L_I1, ..., L_Im_I}, (1.19).

    Returns:
        phi (nb, m, p), dphi (nb, m, p, d) with p = 1 + m_I, and the MLS condition (nb,).
    """
    phi, dphi, cond = efgm(points, nodes, nbr, radii, settings)
    centre, half = secondary_frame(nodes)
    L, dLy = basis((points - centre) / half, settings.hp_order)  # (nb, k), (nb, k, d)
    k0 = exponents(settings.basis_order, points.shape[1]).shape[0]
    shape = phi.shape + (L.shape[1] - k0,)
    L = np.broadcast_to(L[:, None, k0:], shape)
    dL = np.broadcast_to((dLy[:, None, k0:, :] / half), shape + (points.shape[1],))
    one = np.ones(phi.shape + (1,))
    Lfull = np.concatenate([one, L], axis=-1)  # (nb, m, p)
    dLfull = np.concatenate([np.zeros(dphi.shape[:2] + (1, dphi.shape[2])), dL], axis=2)
    vals = phi[..., None] * Lfull
    grads = dphi[:, :, None, :] * Lfull[..., None] + phi[..., None, None] * dLfull
    return vals, grads, cond


METHODS = {"hpclouds": hpclouds}
