"""The dolfinx (UFL) path of the u-p physics: the reference the custom assembler is checked against.

Same model as :mod:`dolfinx_meshfree.solvers.dynamic`, written as UFL forms on a vector
Lagrange space V (u) and a scalar space Q (p). The effective-stress part is not rewritten in
UFL: Grad u at the quadrature points is evaluated by ``dolfinx.fem.Expression``, the SAME
:func:`~dolfinx_meshfree.physics.stress_update.update_stress` runs on it, and its P' and
A = dP'/dGrad u fill basix quadrature-element functions that enter the forms
(``inner(P', grad w)`` and ``inner(A : grad du, grad w)``). The pressure coupling, storage and
Darcy terms (3.115), (3.117) are plain UFL, their tangents come from ``ufl.derivative``; the
Newmark relations enter as

    a = a_n + c_mass (u - u~),   v = v~ + c_damping (u - u~),   pdot = pdot_n + c_storage (p - p~)

so the derivatives are the total ones of the driver (GN22 in ``dynamic``; GN11 with
v~ = v_n in ``quasi-static``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree._host import basix, dolfinx, ufl
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.physics.stress_update import update_stress

__all__ = ["UPForms", "up_forms"]

Array = npt.NDArray[np.float64]


@dataclass
class UPForms:
    """UFL forms and the coefficient functions they depend on.

    Attributes:
        V, Q: Vector (u) and scalar (p) spaces.
        fields: Functions ``u, u_tilde, v_tilde, a_n, p, p_tilde, pdot_n, u_n`` (set them).
        P, A: Quadrature functions of P' (d, d) and dP'/dGrad u (d, d, d, d).
        residual: ``{"u": Ru, "p": Rp}`` linear forms.
        tangent: ``{"uu", "up", "pu", "pp"}`` bilinear forms.
        degree: Quadrature degree.
    """

    V: Any
    Q: Any
    fields: dict[str, Any]
    P: Any
    A: Any
    residual: dict[str, Any]
    tangent: dict[str, Any]
    degree: int

    def fill_stress(self, sigma_n: Array, state_n: dict, law: Any, rate: str):
        """Run update_stress at the quadrature points from the current u, u_n; fill P and A.

        Returns the :class:`~dolfinx_meshfree.physics.stress_update.StressUpdate`.
        """
        mesh = self.V.mesh
        d = mesh.geometry.dim
        Xr, _ = basix.make_quadrature(mesh.basix_cell(), self.degree)
        cells = np.arange(mesh.topology.index_map(mesh.topology.dim).size_local, dtype=np.int32)

        def grad_at_points(f):
            expr = dolfinx.fem.Expression(ufl.grad(f), Xr)
            return expr.eval(mesh, cells).reshape(-1, d, d)

        st = update_stress(
            grad_at_points(self.fields["u_n"]), grad_at_points(self.fields["u"]), sigma_n,
            state_n, law, rate,
        )
        for fun, values in ((self.P, st.P[:, :d, :d]), (self.A, st.A[:, :d, :d, :d, :d])):
            dm = fun.function_space.dofmap
            bs = dm.bs
            arr = fun.x.array.reshape(-1, bs)
            arr[dm.list[cells].ravel()] = values.reshape(-1, bs)
            fun.x.scatter_forward()
        return st


def up_forms(
    mesh: Any,
    u_degree: int,
    Q: Any,
    params: BiotParameters,
    coefficients: tuple[float, float, float],
    degree: int,
    finite: bool = True,
    inertia: bool = True,
) -> UPForms:
    """Build the u-p residual and tangent forms (3.115), (3.117) on Omega_0.

    Args:
        mesh: dolfinx mesh.
        u_degree: Lagrange degree of u.
        Q: Scalar pressure space (dolfinx).
        params: Material data.
        coefficients: (c_mass, c_damping, c_storage) of the time scheme for this step.
        degree: Quadrature degree (the driver's ``quad_degree``).
        finite: Finite-strain geometric factors (False: small-strain model).
        inertia: Include rho a (dynamic mode).
    """
    d = mesh.geometry.dim
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", u_degree, (d,)))
    names_v = ("u", "u_tilde", "v_tilde", "a_n", "u_n")
    fields = {k: dolfinx.fem.Function(V, name=k) for k in names_v}
    fields.update({k: dolfinx.fem.Function(Q, name=k) for k in ("p", "p_tilde", "pdot_n")})
    cell = mesh.basix_cell()
    Pq = dolfinx.fem.functionspace(
        mesh, basix.ufl.quadrature_element(cell, value_shape=(d, d), degree=degree)
    )
    Aq = dolfinx.fem.functionspace(
        mesh, basix.ufl.quadrature_element(cell, value_shape=(d, d, d, d), degree=degree)
    )
    P, A = dolfinx.fem.Function(Pq, name="P"), dolfinx.fem.Function(Aq, name="A")
    dx = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": degree})
    c_mass, c_damp, c_store = coefficients
    u, p = fields["u"], fields["p"]
    acc = fields["a_n"] + c_mass * (u - fields["u_tilde"])
    vel = fields["v_tilde"] + c_damp * (u - fields["u_tilde"])
    pdot = fields["pdot_n"] + c_store * (p - fields["p_tilde"])
    g = ufl.as_vector(params.gravity)
    w, q = ufl.TestFunction(V), ufl.TestFunction(Q)
    du, dp = ufl.TrialFunction(V), ufl.TrialFunction(Q)
    Id = ufl.Identity(d)
    if finite:
        F = Id + ufl.grad(u)
        J = ufl.det(F)
        Fi = ufl.inv(F)
    else:
        F, J, Fi = Id, 1.0, Id
    Ci = Fi * Fi.T
    K = params.mobility
    Ru = ufl.inner(P - p * J * Fi.T, ufl.grad(w)) * dx - params.rho * ufl.dot(g, w) * dx
    if inertia:
        Ru += params.rho * ufl.dot(acc, w) * dx
    Rp = (
        ufl.inner(J * Fi.T, ufl.grad(vel)) * q
        + (J - 1.0 + params.n0) * params.beta_w * pdot * q
        + ufl.inner(J * K * (Ci * ufl.grad(p) - params.rho_w * Fi * g), ufl.grad(q))
    ) * dx
    i, j, k, m = ufl.indices(4)
    A_du = ufl.as_tensor(A[i, j, k, m] * ufl.grad(du)[k, m], (i, j))
    tangent = {
        "uu": ufl.derivative(Ru, u, du) + ufl.inner(A_du, ufl.grad(w)) * dx,
        "up": ufl.derivative(Ru, p, dp),
        "pu": ufl.derivative(Rp, u, du),
        "pp": ufl.derivative(Rp, p, dp),
    }
    return UPForms(V, Q, fields, P, A, {"u": Ru, "p": Rp}, tangent, degree)
