"""Absurd physics is refused, not reported with exit 0 (issue 14, class 6).

A displacement larger than the body is a mechanism (the message names the load to lower);
a record whose peak acceleration is above a few g is a unit mistake; a mesh_size whose
node count exceeds the memory is refused before gmsh starts.
"""

from __future__ import annotations

import time

import numpy as np


def test_footing_mechanism_names_the_load(cli, tmp_path, listing):
    # 5 MPa on a c = 0 sand: the footing sinks deeper than the 12 m layer within 0.3 s
    args = ["run", "footing", "--set", "t_end=0.3", "--set", "dt=0.05"]
    err = cli(*args, "--set", "load=5000", "--out", tmp_path / "res", "--json",
              tmp_path / "r.json")
    assert "exceeds the size of the body (12 m): a mechanism" in err
    assert "lower load=5000 kPa" in err
    assert listing(tmp_path) == []  # no result committed
    cli(*args, "--set", "load=200", "--quiet", status=0)  # the lowered load passes


def test_plate_traction_beyond_the_plate(cli):
    err = cli("run", "plate-hole", "--set", "mesh_size=2", "--set", "traction=1e9")
    assert "exceeds the size of the body (5 m)" in err and "lower traction=1e+09 Pa" in err
    cli("run", "plate-hole", "--set", "mesh_size=2", "--set", "traction=1e2", "--quiet",
        status=0)


def test_record_peak_above_a_few_g(cli, tmp_path):
    t = np.arange(0.0, 1.0, 0.02)
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.c_[t, 6.0 * np.sin(2 * np.pi * t)])  # 6 g: no earthquake did that
    err = cli("run", "infiernillo", "--set", f"record={path}", "--set", "law=elastic")
    assert "peak acceleration 5.99 g" in err and "above 4 g" in err and "record_scale=" in err
    err = cli("run", "infiernillo", "--set", "record_scale=50")  # the shipped 0.1 g record
    assert "peak acceleration" in err and "above 4 g" in err


def test_tiny_mesh_size_refused_before_gmsh(cli, tmp_path):
    t0 = time.process_time()
    for scene in ("plate-hole", "footing", "column-dynamic", "infiernillo"):
        err = cli("mesh", scene, "--set", "mesh_size=1e-3", "-o", tmp_path / f"{scene}.msh")
        assert "would make about" in err and "use mesh_size >=" in err, (scene, err)
    err = cli("mesh", "infiernillo", "--set", "level=6", "-o", tmp_path / "dam.msh")
    assert "would make about" in err
    assert time.process_time() - t0 < 5  # no meshing happened
    assert list(tmp_path.iterdir()) == []


def test_non_finite_error_indicator_is_a_failure(cli, tmp_path, listing, monkeypatch):
    # before: exit 0 and "e_energy=nan%"; a NaN metric (not measurable) is written as null
    import json

    import dolfinx_meshfree.scenes as scenes

    real = scenes.run_scene

    def nan_run(*args, **kw):
        r = real(*args, **kw)
        r["metrics"] = {"peak": float("nan")}
        return r

    monkeypatch.setattr(scenes, "run_scene", nan_run)
    cli("run", "patch5", "--json", tmp_path / "ok.json", "--quiet", status=0)
    assert json.loads((tmp_path / "ok.json").read_text())["metrics"] == {"peak": None}

    def nan_errors(*args, **kw):
        r = real(*args, **kw)
        r["errors"]["e_energy"] = float("nan")
        return r

    monkeypatch.setattr(scenes, "run_scene", nan_errors)
    err = cli("run", "patch5", "--out", tmp_path / "res", "--json", tmp_path / "r.json")
    assert "the solution is not finite (e_energy=nan)" in err
    assert listing(tmp_path) == ["ok.json"]
