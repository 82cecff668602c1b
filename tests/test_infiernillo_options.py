"""The dam's drainage=coupled and base=compliant options, and the per-point material fields.

Short runs (a few tenths of a second of shaking, each test < ~60 s on the shared machine);
the measured longer runs are in docs/infiernillo.md.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.meshfree import MeshfreeSettings
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.quadrature import cell_quadrature
from dolfinx_meshfree.scenes import _column
from dolfinx_meshfree.scenes import infiernillo as S
from dolfinx_meshfree.solvers.boundary import Pressure
from dolfinx_meshfree.solvers.dynamic import Model, Options, setup, simulate
from dolfinx_meshfree.spaces import make_space

G = (0.0, -9.81)


def _settings(method: str) -> MeshfreeSettings:
    kernel = "wendland-c2" if method == "rpim" else "quartic"
    return MeshfreeSettings(kernel=kernel, interpolating=method != "rpim", support=2.0)


# ## Per-point fields in the u-p driver (small column)


@pytest.fixture(scope="module")
def column():
    return build(builders.column, height=10.0, width=2.0, mesh_size=1.0, cell="quadrilateral")


def _column_run(tm, params, method="fem-q1", backend="custom", steps=8):
    su, spp = make_space(method, tm.mesh), make_space(method, tm.mesh)
    model = Model(
        tm, su, Hooke(3e7, 0.3), params, p_space=spp,
        displacements=_column.oedometric_supports(), tractions=[_column.surface_load(1e5)],
        pressures=[Pressure("top", lambda x, t: np.zeros(len(x)))],
    )
    o = Options(mode="dynamic", quad_degree=2 if method == "fem-q1" else 4,
                stabilization="projection", backend=backend, quiet=True)
    return simulate(model, o, 0.01 * np.arange(1, steps + 1)).state


def _scalar_and_arrays(nq):
    values = dict(rho=2000.0, n0=0.3, beta_w=4.5e-10, mobility=1e-8, rho_w=1000.0)
    scalar = BiotParameters(gravity=G, **values)
    arrays = BiotParameters(gravity=G, **{k: np.full(nq, v) for k, v in values.items()})
    return scalar, arrays


@pytest.mark.parametrize("method", ["fem-q1", "rkpm"])
def test_point_fields_equal_scalars_when_constant(column, method):
    """Constant (nq,) arrays give the scalar run: bit for bit with strong pressure conditions
    (FE), to round-off with the per-point pressure Nitsche terms (RKPM, not interpolating)."""
    nq = cell_quadrature(column.mesh, 2 if method == "fem-q1" else 4).size
    scalar, arrays = _scalar_and_arrays(nq)
    a, b = _column_run(column, scalar, method), _column_run(column, arrays, method)
    tol = 0.0 if method == "fem-q1" else 1e-12
    assert np.abs(a.U).max() > 0 and np.abs(a.P).max() > 0
    assert np.abs(a.U - b.U).max() <= tol * np.abs(a.U).max()
    assert np.abs(a.P - b.P).max() <= tol * np.abs(a.P).max()


def test_point_fields_dolfinx_backend_equals_custom(column):
    """Varying fields (density, porosity and a 100x mobility contrast along the column): the
    UFL forms with quadrature functions give the custom assembler's trajectory."""
    y = cell_quadrature(column.mesh, 2).x[:, 1]
    params = BiotParameters(rho=2000.0 + 10.0 * y, gravity=G, n0=0.2 + 0.02 * y,
                            beta_w=4.5e-10, mobility=1e-9 * 10.0 ** (y / 5.0), rho_w=1000.0)
    a = _column_run(column, params)
    b = _column_run(column, params, backend="dolfinx")
    scalar, _ = _scalar_and_arrays(y.size)
    c = _column_run(column, scalar)
    assert np.abs(a.U - b.U).max() <= 1e-10 * np.abs(a.U).max()
    assert np.abs(a.P - b.P).max() <= 1e-10 * np.abs(a.P).max()
    assert np.abs(a.U - c.U).max() > 0.1 * np.abs(c.U).max()  # the fields do matter


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(rho=np.ones((3, 2))), "shape"),
        (dict(rho=np.array([1.0, np.nan])), "non-finite"),
        (dict(mobility=np.array([1e-9, -1e-9])), "mobility"),
        (dict(n0=np.array([0.3, 1.0])), "n0"),
        (dict(n0=1.2), "out of range"),
        (dict(rho=np.ones(3), mobility=np.ones(4)), "different lengths"),
        (dict(beta_w="water"), "not a number"),
    ],
)
def test_point_fields_bad_input(kwargs, message):
    args = dict(rho=2000.0, gravity=G) | kwargs
    with pytest.raises(InputError, match=message):
        BiotParameters(**args)


def test_point_fields_must_match_the_quadrature(column):
    su = make_space("fem-q1", column.mesh)
    params = BiotParameters(rho=np.full(7, 2000.0), gravity=G)
    with pytest.raises(InputError, match="quad_degree=2"):
        setup(Model(column, su, Hooke(3e7, 0.3), params), Options(quad_degree=2))


# ## The dam: drainage=coupled


@pytest.fixture(scope="module")
def tm():
    return S.mesh(S.Parameters())


@pytest.fixture(scope="module")
def drained(tm):
    return S.run_method(S.Parameters(duration=0.4), "fem-q1", _settings("fem-q1"), None, tm)


def test_coupled_high_permeability_reproduces_drained(tm, drained):
    """Every conductivity x 1e9 (core 1 m/s): the pore pressure stays at p0 = 0 and the
    coupled run is the drained one (measured: 4e-4 of the crest displacement)."""
    p = S.Parameters(duration=0.4, drainage="coupled", permeability_factor=1e9)
    r = S.run_method(p, "fem-q1", _settings("fem-q1"), None, tm)
    h, ref = r["history"], drained["history"]
    for key in ("cc_ux", "cc_uy", "dm_ux"):
        assert np.abs(h[key] - ref[key]).max() <= 5e-3 * np.abs(ref[key]).max(), key
    assert r["metrics"]["core_excess_pore_pressure_max"] < 500.0  # [Pa]
    assert r["dofs"] == 3 * 379  # Q1/Q1


def test_coupled_core_pore_pressure_builds_up(tm, drained):
    """With the toml's conductivities the core (1e-9 m/s) is undrained over the shaking and
    Hujeux's contractancy builds excess pore pressure there: measured over 0.8 s, +130 kPa at
    the most, +34 kPa on average over the core's pressure nodes (+163 kPa after 2 s), against
    < 0.1 kPa with every conductivity x 1e9; the response differs from the drained run."""
    p = S.Parameters(duration=0.8, drainage="coupled")
    r = S.run_method(p, "fem-q1", _settings("fem-q1"), None, tm)
    m = r["metrics"]
    assert m["finite"] and m["steps"] == 40
    assert m["core_excess_pore_pressure_max"] > 5e4  # [Pa]
    assert m["core_excess_pore_pressure_mean_max"] > 2e4
    assert m["core_excess_pore_pressure_final_mean"] > 1e4  # built up, not oscillating about 0
    h, ref = r["history"], drained["history"]
    n = len(ref["t"])
    assert np.allclose(h["t"][:n], ref["t"])
    assert np.abs(h["cc_uy"][:n] - ref["cc_uy"]).max() > 0.05 * np.abs(ref["cc_uy"]).max()


def test_coupled_reservoir_starts_in_equilibrium(tm):
    """Full reservoir: p0 hydrostatic below the phreatic surface, the effective construction
    stress in equilibrium with it (construction residual), and a short run is finite."""
    p = S.Parameters(duration=0.1, drainage="coupled", reservoir=True, law="elastic")
    r = S.run_method(p, "fem-q1", _settings("fem-q1"), None, tm)
    m = r["metrics"]
    assert m["construction_residual"] < 1e-12 and m["finite"]
    P0 = r["p0"]
    assert np.isclose(P0.max(), 1000.0 * S.G_STD * 134.0, rtol=1e-6)  # upstream heel
    X = r["p_space"].node_coordinates()
    assert np.abs(P0[X[:, 0] > 40.0]).max() < 1e-6  # no water downstream of the core [Pa]


def test_coupled_meshfree_short_run(tm):
    p = S.Parameters(duration=0.06, drainage="coupled", law="elastic")
    r = S.run_method(p, "rkpm", _settings("rkpm"), None, tm)
    assert r["metrics"]["finite"] and r["metrics"]["steps"] == 3
    assert np.all(np.isfinite(r["state"].P)) and np.abs(r["state"].U).max() > 0


# ## The dam: base=compliant


def test_compliant_base_at_rest_without_input(tm):
    """No seismic input: the static base reaction (= the weight) as a constant load keeps the
    dam on its dashpots at rest; 1 s of the record moves it by millimetres."""
    rest = S.run_method(S.Parameters(duration=1.0, base="compliant", record_scale=0.0),
                        "fem-q1", _settings("fem-q1"), None, tm)
    m = rest["metrics"]
    weight = m["density"] * S.G_STD * 0.5 * (561.0 + 10.0) * 145.0  # rho g area [N/m]
    assert np.isclose(m["base_reaction_vertical"], weight, rtol=2e-3)
    assert m["static_residual_interior"] < 1e-12 * weight
    shake = S.run_method(S.Parameters(duration=1.0, base="compliant"), "fem-q1",
                         _settings("fem-q1"), None, tm)
    u_rest = np.abs(rest["state"].U).max()
    u_shake = np.abs(shake["state"].U).max()
    assert u_shake > 1e-4  # [m]
    assert u_rest <= 1e-9 * u_shake


def test_compliant_base_short_run_is_sane(tm, drained):
    p = S.Parameters(duration=0.4, base="compliant")
    r = S.run_method(p, "fem-q1", _settings("fem-q1"), None, tm)
    m = r["metrics"]
    assert m["finite"]
    # the base moves with (about) the outcrop motion, the dam deforms relative to it
    assert 0.3 < m["base_node_pga"] / m["base_pga"] < 1.5
    assert np.abs(r["history"]["base_uy"]).max() > 0
    rel, ref = m["crest_settlement"], drained["metrics"]["crest_settlement"]
    assert 0.2 < rel / ref < 2.0


# ## The dam: mass=lumped


def test_lumped_mass_short_run_close_to_consistent(tm, drained):
    """mass=lumped (row sum for Q1, solvers.mass): the dam's frequencies move by < 2 %
    (docs/performance.md), so 0.4 s of shaking stays close to the consistent-mass run, but it
    is a different run (the mass matrix is diagonal)."""
    r = S.run_method(S.Parameters(duration=0.4, mass="lumped"), "fem-q1", _settings("fem-q1"),
                     None, tm)
    assert r["metrics"]["finite"]
    h, ref = r["history"], drained["history"]
    gap = np.abs(h["cc_ux"] - ref["cc_ux"]).max() / np.abs(ref["cc_ux"]).max()
    assert 1e-6 < gap < 0.2, gap


def test_lumped_mass_refused_where_row_sums_are_not_positive(tm):
    """RPIM's row sums are <= 0 at 42 of the dam's 379 nodes: refused, HRZ named as the fix."""
    with pytest.raises(InputError, match="lumped-hrz"):
        S.run_method(S.Parameters(duration=0.04, mass="lumped"), "rpim", _settings("rpim"),
                     None, tm)


# ## Bad input: one message, exit 2, no result file


@pytest.mark.parametrize(
    "sets",
    [
        ["drainage=partial"],
        ["base=elastic"],
        ["drainage=coupled", "permeability_factor=-1"],
        ["drainage=coupled", "fluid_compressibility=nan"],
        ["base=compliant", "rock_vp=1000"],
        ["record_scale=-1"],
        ["mass=diagonal"],
        ["drainage=coupled", "reservoir=true", "reservoir_level=200"],
    ],
)
def test_bad_option_input_exits_2(tmp_path, sets):
    args = [sys.executable, "-m", "dolfinx_meshfree", "run", "infiernillo", "--method", "fem-q1",
            "--json", str(tmp_path / "r.json"), "--set", "duration=0.04"]
    for s in sets:
        args += ["--set", s]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "error" in proc.stderr and proc.stderr.strip().count("\n") == 0
    assert not (tmp_path / "r.json").exists()


def test_restart_coupled_compliant(tmp_path, tm):
    """Checkpoint / restart carries P, Pd and rebuilds the static base reaction: the restarted
    run ends where the uninterrupted one does."""
    kw = dict(duration=0.2, checkpoint=0.1, drainage="coupled", base="compliant")
    full = S.run_method(S.Parameters(**kw), "fem-q1", _settings("fem-q1"), tmp_path / "a", tm)
    S.run_method(S.Parameters(**kw, stop=0.1), "fem-q1", _settings("fem-q1"), tmp_path / "b", tm)
    again = S.run_method(
        S.Parameters(**kw, restart=str(tmp_path / "b" / "checkpoint_fem-q1.npz")), "fem-q1",
        _settings("fem-q1"), None, tm,
    )
    for name in ("U", "P", "sigma"):
        a, b = getattr(full["state"], name), getattr(again["state"], name)
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max(), name
    assert len(again["history"]["t"]) == len(full["history"]["t"]) == 11


def test_hujeux_decision_keys_reach_the_zone_laws():
    """hujeux_reversal / hujeux_returns / hujeux_substeps are passed to every Hujeux zone."""
    from dolfinx_meshfree.scenes.infiernillo.case import Parameters, zone_laws

    p = dataclasses.replace(Parameters(), law_integration="implicit", hujeux_reversal="lagged",
                            hujeux_returns="lagged", hujeux_substeps="step")
    laws = zone_laws(p)
    assert laws and all((law.reversal, law.returns, law.substeps) == ("lagged", "lagged", "step")
                        for law in laws.values())
    default = zone_laws(Parameters())
    assert all((law.returns, law.substeps) == ("now", "update") for law in default.values())
