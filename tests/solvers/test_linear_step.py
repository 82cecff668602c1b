"""Linear models solved linearly (solvers/linear_step.py): the same answer as Newton, cheaper."""

from dataclasses import replace

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials.drucker_prager import DruckerPrager
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.materials.zoned import Zoned
from dolfinx_meshfree.scenes import column_consolidation as cons
from dolfinx_meshfree.scenes import column_dynamic as dyn
from dolfinx_meshfree.scenes import split_overrides
from dolfinx_meshfree.solvers.dynamic import Options, initial_state, setup
from dolfinx_meshfree.solvers.dynamic_model import Model
from dolfinx_meshfree.solvers.linear_step import LinearCells, is_linear, uses_linear
from dolfinx_meshfree.solvers.residual import cell_backend


def _solve(module, method, **sets):
    params, settings = split_overrides(module, {k: str(v) for k, v in sets.items()})
    if method == "rpim":
        settings = replace(settings, kernel="wendland-c2")
    return module.solve(params, method, settings if not method.startswith("fem") else None)


@pytest.mark.parametrize("method", ["fem-q1", "rpim"])
def test_consolidation_linear_equals_newton(method):
    """The u-p column (generalised-alpha, growing steps, Rannacher start): round-off equal."""
    sets = dict(mesh_size=1.5, t_end=1.0)
    r_n, h_n = _solve(cons, method, solver="newton", **sets)
    r_l, h_l = _solve(cons, method, solver="linear", **sets)
    assert h_l["p"].shape == h_n["p"].shape
    assert np.abs(h_l["p"] - h_n["p"]).max() <= 1e-10 * np.abs(h_n["p"]).max()
    assert np.abs(h_l["u_top"] - h_n["u_top"]).max() <= 1e-10 * np.abs(h_n["u_top"]).max()
    s_n, s_l = h_n["state"].sigma, h_l["state"].sigma
    assert np.abs(s_l - s_n).max() <= 1e-10 * np.abs(s_n).max()
    m = r_l["metrics"]
    assert m["newton_iterations"] == m["steps"]  # one solve per step
    assert m["worst_relative_residual"] < 1e-10


@pytest.mark.parametrize("integrator", ["newmark", "generalized-alpha"])
def test_dynamic_column_linear_equals_newton(integrator):
    sets = dict(t_end=0.4, integrator=integrator, rho_inf=0.8, rayleigh_alpha=0.1)
    r_n, _ = _solve(dyn, "fem-q1", solver="newton", **sets)
    r_l, _ = _solve(dyn, "fem-q1", solver="linear", **sets)
    for key in ("arrival_error",):
        assert r_l["metrics"][key] == pytest.approx(r_n["metrics"][key], rel=1e-9)


def _column_model(law, method="fem-q1"):
    params, _ = split_overrides(cons, {"mesh_size": "3.0"})
    from dolfinx_meshfree.physics.biot import BiotParameters
    from dolfinx_meshfree.scenes import _column

    tm = _column.mesh(params)
    su, sp_ = _column.spaces(tm, method, None)
    prm = BiotParameters(rho=2000.0, gravity=(0.0, -9.81), n0=0.3, beta_w=4.5e-10,
                         mobility=1e-6, rho_w=1000.0)
    return Model(tm, su, law, prm, p_space=sp_, displacements=_column.oedometric_supports(),
                 tractions=[_column.surface_load(1e5)])


@pytest.mark.parametrize("mode", ["quasi-static", "dynamic"])
def test_linear_cells_reproduce_the_cell_backend(mode):
    """Residual and tangent of the constant matrices = the assembler's, at random fields."""
    model = _column_model(Hooke(30e6, 0.2))
    o = Options(mode=mode, base_acceleration=lambda t: np.array([0.5 * t, 0.0]))
    s = setup(model, o)
    base = cell_backend(s)
    lin = LinearCells(s, base)
    rng = np.random.default_rng(0)
    state = initial_state(s)
    U, V, A = (rng.standard_normal(state.U.shape) * 1e-3 for _ in range(3))
    P, Pd = (rng.standard_normal(s.np_dofs) * 1e4 for _ in range(2))
    pm = replace(model.params, gravity=(-0.3, -9.81))
    pred = {"Ut": U, "Pt": P, "An": A, "Vt": V, "Pdn": Pd}
    coeffs = (3.0e4, 20.0, 15.0)
    want = base(s, state, (U, V, A, P, Pd), pred, coeffs, pm, True)
    got = lin(s, state, (U, V, A, P, Pd), pred, coeffs, pm, True)
    for a, b in zip(got[:2], want[:2], strict=True):
        assert np.abs(a - b).max() <= 1e-10 * np.abs(b).max()
    for k, Kb in want[2].items():
        diff = abs(got[2][k] - Kb).max()
        assert diff <= 1e-10 * max(abs(Kb).max(), 1e-300), k
    assert np.allclose(lin.gradient(U, 2), want[4], rtol=1e-12, atol=1e-16)


def test_linear_detection_and_the_solver_key():
    hooke, dp = Hooke(30e6, 0.2), DruckerPrager(E=30e6, nu=0.2, phi=30.0, c=1e4)
    o = Options(mode="quasi-static")
    assert is_linear(_column_model(hooke), o)
    assert not is_linear(_column_model(hooke), replace(o, rate="jaumann"))
    zoned = Zoned({"a": hooke, "b": Hooke(10e6, 0.3)}, np.zeros(4, dtype=np.int64))
    assert is_linear(replace(_column_model(hooke), law=zoned), o)
    nonlinear = replace(_column_model(hooke), law=dp)
    assert not uses_linear(nonlinear, o)  # auto: Newton
    assert not uses_linear(_column_model(hooke), replace(o, solver="newton"))
    with pytest.raises(InputError, match="solver=linear needs"):
        uses_linear(nonlinear, replace(o, solver="linear"))
    with pytest.raises(InputError, match="solver="):
        Options(solver="direct")


def test_effective_matrix_fit_in_one_over_dt_is_exact():
    """K(dt) = A + B/dt + C/dt^2 (Nitsche pressure penalty included): the fit from three
    probes equals the assembled matrix at a step 50x longer, to round-off."""
    from dolfinx_meshfree.solvers.boundary import Pressure
    from dolfinx_meshfree.solvers.dynamic import committed_forces, evaluate, strong_values
    from dolfinx_meshfree.solvers.linear_step import LinearFactor
    from dolfinx_meshfree.solvers.newmark import make_scheme
    from dolfinx_meshfree.solvers.newton import restrict

    model = replace(_column_model(Hooke(30e6, 0.2)),
                    pressures=[Pressure("top", lambda x, t: np.zeros(len(x)))])
    o = Options(mode="quasi-static", scheme=make_scheme("generalized-alpha", 0.5),
                dirichlet="nitsche", rayleigh=(0.2, 1e-3))
    s = setup(model, o)
    s = replace(s, cells=LinearCells(s, cell_backend(s)))
    assert s.nitsche_p and s.damping is not None
    state = initial_state(s)
    state.forces = committed_forces(s, state)
    store = LinearFactor()
    fixed, _ = strong_values(s, 0.0)
    store.free = np.setdiff1d(np.arange(s.nu_dofs + s.np_dofs), fixed)
    pred = {"Ut": state.U, "Vt": None, "Pt": state.P}

    def probe(h):
        return evaluate(s, state, state.U, state.P, h, h, pred, tangent=True).K

    store.effective(1e-3, o, probe)  # first step size: direct
    store.effective(2e-3, o, probe)  # second: the fit (probes 2, 4, 8 ms)
    for dt in (0.1, 3e-3):
        want = restrict(probe(dt), store.free)
        got = store.effective(dt, o, probe)
        assert abs(got - want).max() <= 1e-12 * abs(want).max(), dt


def test_petsc_lu_needs_no_pivoting_and_mumps_takes_over():
    """PETSc's own LU (the linear path's first choice) refuses a matrix that needs pivoting."""
    import scipy.sparse as sp

    from dolfinx_meshfree.errors import NewtonDivergence
    from dolfinx_meshfree.solvers.newton import Factor, factorise

    K = sp.csr_array(np.array([[0.0, 2.0], [1.0, 0.0]]))
    f = Factor(K, "petsc")
    with pytest.raises(NewtonDivergence):
        f.solve(np.array([2.0, 1.0]))
    f = factorise(f, K, "mumps")  # another solver: a new factorisation
    assert f.solver == "mumps"
    assert np.allclose(f.solve(np.array([2.0, 1.0])), [1.0, 1.0])
    f.destroy()
