"""FE spaces: the custom-assembled u-p residual and tangent equal the dolfinx (UFL) forms'.

A non-trivial state: large rotation + stretch of Omega_0, a different start-of-step motion
(stress history: the stress update runs from a non-zero sigma_n), non-zero pressure, pressure
rate, velocity and acceleration, gravity. The driver's :func:`evaluate` is compared block by
block with :mod:`dolfinx_meshfree.solvers.dynamic_fem` (same update_stress through quadrature
functions), and its tangent with a finite-difference Jacobian.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from dolfinx_meshfree._host import dolfinx
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.solvers import dynamic as dyn
from dolfinx_meshfree.solvers.dynamic_fem import DolfinxCells, up_forms
from dolfinx_meshfree.solvers.newmark import Newmark, generalized_alpha, hht, tangent_coefficients
from dolfinx_meshfree.spaces import make_space

E, NU = 2.0e6, 0.3
PARAMS = BiotParameters(
    rho=2000.0, gravity=(0.3, -9.81), n0=0.3, beta_w=4.5e-8, mobility=1e-7, rho_w=1000.0
)


def _petsc_csr(A):
    A.assemble()
    ai, aj, av = A.getValuesCSR()
    return sp.csr_array((av, aj, ai), shape=A.getSize())


def _motion(x, th, s):
    X, Y = x[0], x[1]
    c, n = np.cos(th), np.sin(th)
    xs = (1 + s * Y) * X + 0.05 * X * Y
    ys = (1 - 0.5 * s * X) * Y + 0.03 * X**2
    return np.stack([c * xs - n * ys - X, n * xs + c * ys - Y])


def _state(cell, pair, mode, rate, scheme=None):
    tm = build(builders.column, height=2.0, width=1.0, mesh_size=0.5, cell=cell)
    x = tm.mesh.geometry.x
    x[:, 0] += 0.04 * np.sin(3.0 * x[:, 1]) * (1 + x[:, 0])  # distorted cells
    mu, mp = pair
    su, spp = make_space(mu, tm.mesh), make_space(mp, tm.mesh)
    degree = 2 * su.degree
    model = dyn.Model(tm, su, Hooke(E, NU), PARAMS, p_space=spp)
    scheme = scheme or Newmark(0.3, 0.6, 0.7)
    opt = dyn.Options(mode=mode, rate=rate, scheme=scheme, quad_degree=degree)
    s = dyn.setup(model, opt)
    dt = 0.01
    co = tangent_coefficients(dt, opt.scheme)
    c_damp = co.damping if mode == "dynamic" else co.storage
    forms = up_forms(
        tm.mesh, su.degree, spp.V, PARAMS, (co.mass, c_damp, co.storage), degree,
        finite=rate != "small", inertia=mode == "dynamic",
    )
    f = forms.fields
    f["u"].interpolate(lambda x: _motion(x, 0.9, 0.15))  # ~52 degrees + stretch
    f["u_n"].interpolate(lambda x: _motion(x, 0.7, 0.1))
    f["u_tilde"].interpolate(lambda x: _motion(x, 0.8, 0.12))
    f["v_tilde"].interpolate(lambda x: np.stack([0.2 * x[1], -0.1 * x[0] * x[1]]))
    f["a_n"].interpolate(lambda x: np.stack([0.5 + x[0], -0.2 * x[1] ** 2]))
    f["p"].interpolate(lambda x: 1e4 * (1 + x[0] * x[1] + 0.3 * x[1] ** 2))
    f["p_tilde"].interpolate(lambda x: 1e4 * (1 + 0.8 * x[0] * x[1]))
    f["pdot_n"].interpolate(lambda x: 1e3 * (x[0] - x[1]))
    nq = s.quad.size
    rng = np.random.default_rng(1)
    sym = rng.normal(size=(nq, 3, 3)) * 1e4
    sigma_n = 0.5 * (sym + np.swapaxes(sym, 1, 2)) - 3e4 * np.eye(3)
    sigma_n[:, :2, 2] = sigma_n[:, 2, :2] = 0.0
    d = 2
    U = f["u"].x.array.reshape(-1, d).copy()
    _, gun = s.opu.interpolate(f["u_n"].x.array.reshape(-1, d))
    state = dyn.State(
        0.0, f["u_n"].x.array.reshape(-1, d).copy(), f["v_tilde"].x.array.reshape(-1, d).copy(),
        f["a_n"].x.array.reshape(-1, d).copy(), np.zeros(spp.n),
        f["pdot_n"].x.array.copy(), sigma_n, {}, gun,
    )
    Ut = f["u_tilde"].x.array.reshape(-1, d).copy()
    if mode == "dynamic":
        # the driver's GN22 corrector: v = v~ + gamma/(beta dt)(u - u~), a = a_n + (u - u~)/...
        predictor = {"Ut": Ut, "Vt": state.V.copy(), "Pt": f["p_tilde"].x.array.copy()}
    else:
        # GN11 on u: v = v_n + (u - u~)/(theta dt); the UFL v~ plays v_n
        predictor = {"Ut": Ut, "Vt": None, "Pt": f["p_tilde"].x.array.copy()}
    return s, state, predictor, forms, U, f["p"].x.array.copy(), sigma_n, dt


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


CASES = [
    ("quadrilateral", ("fem-q2", "fem-q1"), "dynamic", "jaumann"),
    ("triangle", ("fem-p2", "fem-p1"), "quasi-static", "hughes-winget"),
    ("triangle", ("fem-p1", "fem-p1"), "dynamic", "green-naghdi"),
    ("quadrilateral", ("fem-q1", "fem-q1"), "quasi-static", "small"),
]


@pytest.mark.parametrize("cell, pair, mode, rate", CASES)
def test_residual_and_tangent_equal_dolfinx(cell, pair, mode, rate):
    s, state, predictor, forms, U, P, sigma_n, dt = _state(cell, pair, mode, rate)
    ev = dyn.evaluate(s, state, U, P, dt, dt, predictor)
    st = forms.fill_stress(sigma_n, {}, s.model.law, rate)
    assert np.allclose(st.P, ev.stress.P, rtol=0, atol=1e-9 * np.abs(st.P).max())
    nu = s.nu_dofs
    Ru = dolfinx.fem.petsc.assemble_vector(dolfinx.fem.form(forms.residual["u"])).array
    Rp = dolfinx.fem.petsc.assemble_vector(dolfinx.fem.form(forms.residual["p"])).array
    assert _rel(ev.R[:nu], Ru) <= 1e-12
    assert _rel(ev.R[nu:], Rp) <= 1e-12
    K = ev.K
    blocks = {"uu": (slice(0, nu), slice(0, nu)), "up": (slice(0, nu), slice(nu, None)),
              "pu": (slice(nu, None), slice(0, nu)), "pp": (slice(nu, None), slice(nu, None))}
    for key, (r, c) in blocks.items():
        ref = _petsc_csr(dolfinx.fem.petsc.assemble_matrix(dolfinx.fem.form(forms.tangent[key])))
        ours = sp.csr_array(K[r][:, c])
        assert abs(ours - ref).max() <= 1e-12 * abs(ref).max(), key


@pytest.mark.parametrize("cell, pair, mode, rate", CASES[:3])
def test_tangent_matches_finite_differences(cell, pair, mode, rate):
    s, state, predictor, _, U, P, _, dt = _state(cell, pair, mode, rate)
    ev = dyn.evaluate(s, state, U, P, dt, dt, predictor)
    x = np.concatenate([U.ravel(), P])
    rng = np.random.default_rng(3)
    dx = rng.normal(size=x.size)
    dx[: s.nu_dofs] *= 1e-3 / np.abs(dx[: s.nu_dofs]).max()
    dx[s.nu_dofs :] *= 1e2 / np.abs(dx[s.nu_dofs :]).max()
    errs = []
    for h in (1e-2, 1e-3):
        xp, xm = x + h * dx, x - h * dx
        Rp = dyn.evaluate(s, state, xp[: s.nu_dofs].reshape(-1, 2), xp[s.nu_dofs :], dt, dt,
                          predictor, tangent=False).R
        Rm = dyn.evaluate(s, state, xm[: s.nu_dofs].reshape(-1, 2), xm[s.nu_dofs :], dt, dt,
                          predictor, tangent=False).R
        fd = (Rp - Rm) / (2 * h)
        lin = ev.K @ dx
        errs.append(np.linalg.norm(fd - lin) / np.linalg.norm(lin))
    assert errs[1] < 1e-6
    assert errs[1] < errs[0] / 50 or errs[1] < 1e-9  # central differences: O(h^2)


ALPHA = [
    ("quadrilateral", ("fem-q2", "fem-q1"), "dynamic", "jaumann", generalized_alpha(0.8)),
    ("triangle", ("fem-p1", "fem-p1"), "quasi-static", "hughes-winget", generalized_alpha(0.0)),
    ("quadrilateral", ("fem-q1", "fem-q1"), "dynamic", "small", hht(0.7)),
]


def _alpha_case(cell, pair, mode, rate, scheme):
    s, state, predictor, _, U, P, _, dt = _state(cell, pair, mode, rate, scheme)
    state.Pd = state.Pd + 0.5e3  # a pressure rate in both schemes' base values
    state.V = state.V + 0.01
    state.forces = dyn.committed_forces(s, state)
    return s, state, predictor, U, P, dt


@pytest.mark.parametrize("cell, pair, mode, rate, scheme", ALPHA)
def test_alpha_point_residual_and_tangent_equal_dolfinx(cell, pair, mode, rate, scheme):
    """The generalised-trapezoidal residual at the alpha points: our cells == UFL cells."""
    s, state, predictor, U, P, dt = _alpha_case(cell, pair, mode, rate, scheme)
    ev = dyn.evaluate(s, state, U, P, dt, dt, predictor)
    s_ufl = dyn.setup(s.model, s.options)
    s_ufl.cells = DolfinxCells(s_ufl)
    forces = dyn.committed_forces(s_ufl, state)
    assert _rel(forces, state.forces) <= 1e-12
    ev_ufl = dyn.evaluate(s_ufl, state, U, P, dt, dt, predictor)
    assert _rel(ev.R, ev_ufl.R) <= 1e-12
    assert abs(ev.K - ev_ufl.K).max() <= 1e-12 * abs(ev_ufl.K).max()


@pytest.mark.parametrize("cell, pair, mode, rate, scheme", ALPHA)
def test_alpha_point_tangent_matches_finite_differences(cell, pair, mode, rate, scheme):
    """K_eff is the exact derivative w.r.t. the end-of-step unknowns (chain rule included)."""
    s, state, predictor, U, P, dt = _alpha_case(cell, pair, mode, rate, scheme)
    ev = dyn.evaluate(s, state, U, P, dt, dt, predictor)
    x = np.concatenate([U.ravel(), P])
    rng = np.random.default_rng(4)
    dx = rng.normal(size=x.size)
    dx[: s.nu_dofs] *= 1e-3 / np.abs(dx[: s.nu_dofs]).max()
    dx[s.nu_dofs :] *= 1e2 / np.abs(dx[s.nu_dofs :]).max()
    h = 1e-3
    Rs = [
        dyn.evaluate(s, state, xx[: s.nu_dofs].reshape(-1, 2), xx[s.nu_dofs :], dt, dt,
                     predictor, tangent=False).R
        for xx in (x + h * dx, x - h * dx)
    ]
    fd = (Rs[0] - Rs[1]) / (2 * h)
    lin = ev.K @ dx
    assert np.linalg.norm(fd - lin) / np.linalg.norm(lin) < 1e-6


def test_rho_inf_one_momentum_residual_is_the_mean_of_newmarks_at_n_and_n_plus_1():
    """rho_inf = 1 (balance at n + 1/2): R = (R_{n+1} + R_n)/2, so R_n = 0 gives Newmark's."""
    case = ("quadrilateral", ("fem-q1", "fem-q1"), "dynamic", "jaumann")
    s, state, predictor, _, U, P, _, dt = _state(*case, Newmark(0.25, 0.5, 0.5))
    ev_nm = dyn.evaluate(s, state, U, P, dt, dt, predictor)
    s_ga, *_ = _state(*case, generalized_alpha(1.0))
    state.forces = dyn.committed_forces(s_ga, state)
    ev_ga = dyn.evaluate(s_ga, state, U, P, dt, dt, predictor)
    half = 0.5 * state.forces
    half[: s.nu_dofs] += 0.5 * (s.mass @ state.A.ravel())  # (G(x_n) + M a_n) / 2 = R_n / 2
    nu = s.nu_dofs
    assert _rel(ev_ga.R[:nu], 0.5 * ev_nm.R[:nu] + half[:nu]) <= 1e-12
    assert abs(ev_ga.K - 0.5 * ev_nm.K).max() <= 1e-12 * abs(ev_nm.K).max()
