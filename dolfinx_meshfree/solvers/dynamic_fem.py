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

Per-point material fields (``BiotParameters`` arrays (nq,) of rho, n0, beta_w, mobility,
rho_w) enter as scalar basix quadrature-element functions of the same degree, filled in the
driver's point order (cell by cell, basix points: the order :meth:`UPForms.fill_stress`
uses); scalar fields stay UFL literals, so the forms of scalar runs are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree._host import basix, dolfinx, ufl
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.physics.stress_update import update_stress

__all__ = ["DolfinxCells", "UPForms", "up_forms"]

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
        constants: ``c_mass, c_damping, c_storage`` and the momentum ``gravity`` (Constants).
    """

    V: Any
    Q: Any
    fields: dict[str, Any]
    P: Any
    A: Any
    residual: dict[str, Any]
    tangent: dict[str, Any]
    degree: int
    constants: dict[str, Any]
    expressions: dict[str, Any] = field(default_factory=dict)

    def fill_stress(self, sigma_n: Array, state_n: dict, law: Any, rate: str):
        """Run update_stress at the quadrature points from the current u, u_n; fill P and A.

        Returns the :class:`~dolfinx_meshfree.physics.stress_update.StressUpdate`.
        """
        mesh = self.V.mesh
        d = mesh.geometry.dim
        Xr, _ = basix.make_quadrature(mesh.basix_cell(), self.degree)
        cells = np.arange(mesh.topology.index_map(mesh.topology.dim).size_local, dtype=np.int32)

        def grad_at_points(name):
            if name not in self.expressions:  # compiled once per run
                self.expressions[name] = dolfinx.fem.Expression(ufl.grad(self.fields[name]), Xr)
            return self.expressions[name].eval(mesh, cells).reshape(-1, d, d)

        st = update_stress(
            grad_at_points("u_n"), grad_at_points("u"), sigma_n,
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
    consts = {
        name: dolfinx.fem.Constant(mesh, float(v))
        for name, v in zip(("c_mass", "c_damping", "c_storage"), coefficients, strict=True)
    }
    consts["gravity"] = dolfinx.fem.Constant(mesh, np.asarray(params.gravity, dtype=float))
    c_mass, c_damp, c_store = consts["c_mass"], consts["c_damping"], consts["c_storage"]
    params.check_points(
        _n_points(mesh, degree), f"the dolfinx quadrature (degree {degree}) has"
    )
    rho, n0, beta_w, K, rho_w = (
        _material(mesh, degree, getattr(params, k), k)
        for k in ("rho", "n0", "beta_w", "mobility", "rho_w")
    )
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
    g_m = consts["gravity"]  # momentum body acceleration (gravity minus base acceleration)
    Ru = ufl.inner(P - p * J * Fi.T, ufl.grad(w)) * dx - rho * ufl.dot(g_m, w) * dx
    if inertia:
        Ru += rho * ufl.dot(acc, w) * dx
    Rp = (
        ufl.inner(J * Fi.T, ufl.grad(vel)) * q
        + (J - 1.0 + n0) * beta_w * pdot * q
        + ufl.inner(J * K * (Ci * ufl.grad(p) - rho_w * Fi * g), ufl.grad(q))
    ) * dx
    i, j, k, m = ufl.indices(4)
    A_du = ufl.as_tensor(A[i, j, k, m] * ufl.grad(du)[k, m], (i, j))
    tangent = {
        "uu": ufl.derivative(Ru, u, du) + ufl.inner(A_du, ufl.grad(w)) * dx,
        "up": ufl.derivative(Ru, p, dp),
        "pu": ufl.derivative(Rp, u, du),
        "pp": ufl.derivative(Rp, p, dp),
    }
    return UPForms(V, Q, fields, P, A, {"u": Ru, "p": Rp}, tangent, degree, consts)


def _n_points(mesh: Any, degree: int) -> int:
    """Number of cell quadrature points of degree ``degree`` on the owned cells."""
    Xr, _ = basix.make_quadrature(mesh.basix_cell(), degree)
    return len(Xr) * mesh.topology.index_map(mesh.topology.dim).size_local


def _material(mesh: Any, degree: int, value: Any, name: str) -> Any:
    """A scalar unchanged (UFL literal), a per-point array as a quadrature function."""
    if np.ndim(value) == 0:
        return value
    cell = mesh.basix_cell()
    Q = dolfinx.fem.functionspace(
        mesh, basix.ufl.quadrature_element(cell, value_shape=(), degree=degree)
    )
    f = dolfinx.fem.Function(Q, name=name)
    cells = np.arange(mesh.topology.index_map(mesh.topology.dim).size_local, dtype=np.int32)
    f.x.array[Q.dofmap.list[cells].ravel()] = np.asarray(value, dtype=np.float64)
    f.x.scatter_forward()
    return f


def _csr(A: Any) -> Any:
    import scipy.sparse as sp

    A.assemble()
    ai, aj, av = A.getValuesCSR()
    out = sp.csr_array((av.copy(), aj.copy(), ai.copy()), shape=A.getSize())
    A.destroy()
    return out


class DolfinxCells:
    """Cell integrals of the driver through dolfinx (``Options(backend="dolfinx")``, FE only).

    Same signature as the driver's one-assembler cell terms: the state and the Newton iterate
    are copied into the UFL coefficient functions, update_stress fills P' and A, and dolfinx
    assembles R_u, R_p and the four blocks. Boundary, damping, Nitsche and stabilisation terms
    stay the driver's.
    """

    def __init__(self, s: Any) -> None:
        from dolfinx_meshfree.spaces import FESpace

        m, o = s.model, s.options
        if not isinstance(m.u_space, FESpace) or (
            m.p_space is not None and not isinstance(m.p_space, FESpace)
        ):
            raise ValueError("backend='dolfinx' needs FE spaces for u and p")
        mesh = m.tm.mesh
        if m.p_space is not None:
            Q = m.p_space.V
        else:
            Q = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
        self.coupled = m.p_space is not None
        self.forms = up_forms(
            mesh, m.u_space.degree, Q, m.params, (0.0, 0.0, 0.0), o.quad_degree,
            finite=o.finite, inertia=o.mode == "dynamic",
        )
        self.R = {k: dolfinx.fem.form(v) for k, v in self.forms.residual.items()}
        keys = ("uu", "up", "pu", "pp") if self.coupled else ("uu",)
        self.K = {k: dolfinx.fem.form(self.forms.tangent[k]) for k in keys}

    def __call__(self, s, state, fields, predictor, coefficients, params_m, tangent):
        """(R_u, R_p, blocks, stress update, Grad u) at the iterate."""
        U, V, A, P, Pd = fields
        f, c = self.forms.fields, self.forms.constants
        o = s.options
        f["u"].x.array[:] = U.ravel()
        f["u_n"].x.array[:] = state.U.ravel()
        # the driver's effective bases (dynamic.evaluate): a = An + c_mass (u - Ut),
        # v = Vt + c_damping (u - Ut), pdot = Pdn + c_storage (p - Pt)
        f["a_n"].x.array[:] = predictor["An"].ravel()
        f["u_tilde"].x.array[:] = predictor["Ut"].ravel()
        f["v_tilde"].x.array[:] = predictor["Vt"].ravel()
        if self.coupled:
            f["p"].x.array[:] = P
            f["p_tilde"].x.array[:] = predictor["Pt"]
            f["pdot_n"].x.array[:] = predictor["Pdn"]
        for name, value in zip(("c_mass", "c_damping", "c_storage"), coefficients, strict=True):
            c[name].value = value
        c["gravity"].value[:] = params_m.gravity
        st = self.forms.fill_stress(state.sigma, state.law_state, s.model.law, o.rate)
        vec = dolfinx.fem.petsc.assemble_vector(self.R["u"])
        Ru = vec.array.copy()
        vec.destroy()
        Rp = None
        if self.coupled:
            vec = dolfinx.fem.petsc.assemble_vector(self.R["p"])
            Rp = vec.array.copy()
            vec.destroy()
        blocks = None
        if tangent:
            blocks = {k: _csr(dolfinx.fem.petsc.assemble_matrix(a)) for k, a in self.K.items()}
        gu = s.opu.gradient(U)
        return Ru, Rp, blocks, st, gu
