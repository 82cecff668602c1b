"""El Infiernillo scene: construction, short seismic runs, restart, JSON and bad input.

The default suite uses short runs (a few tenths of a second of shaking); the full 20 s run of
the four methods is behind ``@pytest.mark.validate``.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dolfinx_meshfree.meshfree import MeshfreeSettings
from dolfinx_meshfree.scenes import infiernillo as S
from dolfinx_meshfree.scenes import run_scene

KEYS = ("crest_settlement", "dm_horizontal", "crest_peak_frequency", "crest_pga", "cpu_time")


def _settings(method: str) -> MeshfreeSettings:
    kernel = "wendland-c2" if method == "rpim" else "quartic"
    return MeshfreeSettings(kernel=kernel, interpolating=method != "rpim", support=2.0)


@pytest.fixture(scope="module")
def tm():
    return S.mesh(S.Parameters())


@pytest.fixture(scope="module")
def fem_q1(tm):
    """(space, quad, op, zone of each point) of FEM Q1 with 2x2 Gauss on the default mesh."""
    from dolfinx_meshfree.quadrature import cell_quadrature
    from dolfinx_meshfree.spaces import make_space

    space = make_space("fem-q1", tm.mesh)
    quad = cell_quadrature(tm.mesh, 2)
    return space, quad, space.operators(quad), S.zone_of_points(tm, quad.cell)


def test_construction_in_equilibrium_and_compressive(tm, fem_q1):
    p = S.Parameters()
    space, quad, op, zq = fem_q1
    sigma, info = S.construct(p, tm, space, quad, op, S.zone_laws(p), zq, 2000.0)
    assert info["construction_residual"] < 1e-10
    # base vertical stress of the order of the overburden rho g H = 2.8 MPa (arching in core)
    assert -6e6 < info["base_sigma_yy_min"] < -2e6
    tens = S.tension_points(sigma)
    assert tens.mean() < 0.1  # only near the crest
    assert np.mean(quad.x[tens, 1] > 100.0) > 0.9  # mostly near the crest (one at the toe)


def test_consolidated_hujeux_start_is_consistent(tm, fem_q1):
    """One update with a zero strain increment leaves the construction stress unchanged."""
    from dolfinx_meshfree.materials.zoned import Zoned

    p = S.Parameters()
    space, quad, op, zq = fem_q1
    zq = zq.copy()
    laws = S.zone_laws(p)
    sigma, _ = S.construct(p, tm, space, quad, op, laws, zq, 2000.0)
    zq[S.tension_points(sigma)] = len(S.ZONES)
    laws["tension-cap"] = S.zone_laws(S.Parameters(law="elastic"))["rockfill"]
    _, info = S.initial_law_state(Zoned(laws, zq), sigma)
    assert info["initial_return"] < 1e-6 * np.abs(sigma).max()


def test_short_hujeux_run_is_sane(tm):
    p = S.Parameters(duration=2.0, component="both")
    r = S.run_method(p, "fem-q1", _settings("fem-q1"), None, tm)
    m = r["metrics"]
    assert m["finite"]
    assert m["steps"] == 100
    assert m["crest_settlement"] > 0  # downward
    assert m["crest_amplification"] > 1.0
    assert np.all(np.isfinite(r["state"].U))


@pytest.mark.parametrize("method", ["rpim", "rkpm", "efgm"])
def test_short_meshfree_elastic_run_is_finite(tm, method):
    p = S.Parameters(duration=0.06, law="elastic")
    r = S.run_method(p, method, _settings(method), None, tm)
    assert r["metrics"]["finite"] and r["metrics"]["steps"] == 3
    assert np.all(np.isfinite(r["state"].U)) and np.abs(r["state"].U).max() > 0


def test_short_meshfree_hujeux_run_agrees_with_fem(tm):
    """1 s of record with Hujeux: RPIM against FEM Q1 on the same mesh (level 0).

    Measured (defaults): DM horizontal -1.612 cm (FEM) / -1.607 cm (RPIM), crest settlement
    2.67 / 1.99 cm (level-0 meshfree settlements are smaller, docs/infiernillo.md: a
    discretisation error that shrinks with the level); bands: measured difference + margin.
    """
    p = S.Parameters(duration=1.0)
    fem = S.run_method(p, "fem-q1", _settings("fem-q1"), None, tm)["metrics"]
    mf = S.run_method(p, "rpim", _settings("rpim"), None, tm)["metrics"]
    assert fem["finite"] and mf["finite"] and mf["steps"] == fem["steps"] == 50
    assert mf["dm_horizontal"] == pytest.approx(fem["dm_horizontal"], rel=0.03)
    assert 0.6 < mf["crest_settlement"] / fem["crest_settlement"] < 0.9
    assert mf["crest_pga"] == pytest.approx(fem["crest_pga"], rel=0.4)


def test_restart_gives_the_same_final_state(tmp_path, tm):
    """Stopped at the checkpoint and restarted = the run that wrote the checkpoint (1e-10)."""
    p = S.Parameters(duration=0.2, checkpoint=0.1, law="hujeux")
    full = S.run_method(p, "fem-q1", _settings("fem-q1"), tmp_path, tm)
    ckpt = tmp_path / "checkpoint_fem-q1.npz"
    assert ckpt.is_file()
    stopped = S.run_method(S.Parameters(duration=0.2, checkpoint=0.1, stop=0.1), "fem-q1",
                           _settings("fem-q1"), tmp_path / "stopped", tm)
    assert abs(stopped["state"].t - 0.1) < 1e-12
    again = S.run_method(
        S.Parameters(duration=0.2, checkpoint=0.1, restart=str(tmp_path / "stopped" /
                                                               "checkpoint_fem-q1.npz")),
        "fem-q1", _settings("fem-q1"), None, tm,
    )
    scale = np.abs(full["state"].U).max()
    assert np.abs(again["state"].U - full["state"].U).max() <= 1e-10 * scale
    assert np.abs(again["state"].sigma - full["state"].sigma).max() <= 1e-10 * np.abs(
        full["state"].sigma).max()
    assert len(again["history"]["t"]) == len(full["history"]["t"]) == 11


def test_json_keys_and_outputs(tmp_path):
    res = run_scene("infiernillo", "fem-q1", {"duration": "0.1", "law": "elastic"}, tmp_path)
    assert set(KEYS) <= set(res["metrics"])
    assert res["errors"] is None
    assert res["dofs"] == 2 * 379
    for name in ("histories_fem-q1.csv", "spectra_fem-q1.csv", "spectra.png",
                 "displacement_fem-q1.png", "displacement_fem-q1.xdmf", "cpu_times.md",
                 "table43.md", "final_state_fem-q1.npz"):
        assert (tmp_path / name).is_file(), name
    json.dumps(res, allow_nan=False)


@pytest.mark.parametrize(
    "sets",
    [["component=sideways"], ["drainage=undrained"], ["restart=/nonexistent.npz"],
     ["methods=fem-p1"], ["dt=-1"]],
)
def test_bad_input_exits_2(tmp_path, sets):
    args = [sys.executable, "-m", "dolfinx_meshfree", "run", "infiernillo", "--method", "fem-q1",
            "--json", str(tmp_path / "r.json")]
    for s in sets:
        args += ["--set", s]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "error" in proc.stderr
    assert not (tmp_path / "r.json").exists()


@pytest.fixture(scope="module")
def four_methods(tmp_path_factory):
    out = tmp_path_factory.mktemp("four")
    return run_scene("infiernillo", "fem-q1", {"methods": "fem-q1,rkpm,efgm,rpim"}, out)


@pytest.mark.validate
def test_full_record_four_methods(four_methods):
    """Acceptance: the four methods run the full 20 s record on the default mesh (Hujeux;
    docs/infiernillo.md); FEM, RKPM and EFGM peak below the elastic 2.09 Hz mode."""
    for m, v in four_methods["metrics"]["per_method"].items():
        assert v["finite"], m
        assert v["steps"] == 1000, m
        assert v["crest_settlement"] > 0, m
        assert v["crest_amplification"] > 1, m
        if m != "rpim":
            assert 1.0 < v["crest_peak_frequency"] < 2.5, m  # softened below the 2.09 Hz mode


@pytest.mark.validate
@pytest.mark.xfail(strict=True, reason="issue 11: the default dam is not converged; RPIM's "
                   "crest peak frequency is the step-to-step chatter's (2.96 Hz at 42a3cd1, "
                   "3.20 Hz at main, measured 2026-12-24 in the same environment)")
def test_full_record_rpim_peaks_below_the_elastic_mode(four_methods):
    """Strict: passes again (and so fails here) once RPIM's crest PSA peak is the dam's."""
    assert 1.0 < four_methods["metrics"]["per_method"]["rpim"]["crest_peak_frequency"] < 2.5


def test_study_writes_tables(tmp_path):
    from dolfinx_meshfree.cli import main

    assert main(["study", "infiernillo", "--methods", "fem-q1", "--levels", "0", "--duration",
                 "0.04", "--law", "elastic", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "infiernillo_study.md").read_text()
    assert "fem-q1" in text and (tmp_path / "infiernillo_study.csv").is_file()


@pytest.mark.validate
def test_full_record_four_methods_elastic(tmp_path):
    """The four methods run the full 20 s record with the elastic zones (measured: passes)."""
    res = run_scene("infiernillo", "fem-q1", {"methods": "fem-q1,rkpm,efgm,rpim", "law": "elastic",
                                               "rayleigh": "0,0"}, tmp_path)
    for m, v in res["metrics"]["per_method"].items():
        assert abs(v["crest_peak_frequency"] - 2.08) < 0.05, m  # the first mode (dam-modes)
        assert v["crest_amplification"] > 1, m


def test_at_rest_without_input(tm):
    """No seismic input: the built dam stays at rest (the construction is in equilibrium, so
    every step's predictor is the solution to the round-off of the body load)."""
    p = S.Parameters(duration=0.2, record_scale=0.0)
    r = S.run_method(p, "fem-q1", _settings("fem-q1"), None, tm)
    assert r["metrics"]["newton_iterations"] == 0
    assert np.abs(r["state"].U).max() < 1e-12
