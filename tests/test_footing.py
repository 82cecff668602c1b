"""Footing scene: Prandtl bearing capacity (FEM P2), dynamic runs for FEM and meshfree."""

import json

import numpy as np
import pytest

from dolfinx_meshfree.cli import main
from dolfinx_meshfree.scenes.footing import prandtl_capacity


def run_json(tmp_path, *argv):
    path = tmp_path / "r.json"
    assert main(["run", "footing", *argv, "--json", str(path), "--quiet"]) == 0
    return json.loads(path.read_text())["metrics"]


def test_prandtl_factors():
    # N_c(20 deg) = 14.83, N_c(30 deg) = 30.14; phi -> 0 gives 2 + pi
    assert prandtl_capacity(1.0, 20.0) == pytest.approx(14.835, rel=1e-3)
    assert prandtl_capacity(1.0, 30.0) == pytest.approx(30.140, rel=1e-3)
    assert prandtl_capacity(1.0, 1e-6) == pytest.approx(2 + np.pi, rel=1e-5)


def test_bearing_capacity_within_10_percent_of_prandtl(tmp_path):
    m = run_json(tmp_path, "--method", "fem-p2", "--set", "analysis=bearing", "--set", "c=10e3",
                 "--set", "phi=20", "--set", "E=10e6", "--set", "footing_width=2",
                 "--set", "width=10", "--set", "depth=5", "--set", "mesh_size=0.25",
                 "--set", "cell=triangle", "--set", "settlement=0.1", "--set", "steps=10")
    assert m["bearing_error"] < 0.10
    assert m["bearing_capacity"] > m["prandtl_capacity"]  # displacement FEM is an upper bound


@pytest.mark.parametrize("method", ["fem-q1", "efgm", "rkpm", "rpim"])
def test_dynamic_footing_settles(tmp_path, method):
    m = run_json(tmp_path, "--method", method, "--set", "t_end=0.5")
    assert m["steps"] == 10
    assert m["uA_y_min"] < m["uB_y_min"] < 0  # settles, most under the centre
    numbers = [v for v in m.values() if isinstance(v, int | float)]  # not the failure records
    assert len(numbers) > 5 and np.isfinite(numbers).all()


def test_plastic_settles_more_than_elastic(tmp_path):
    dp = run_json(tmp_path, "--method", "fem-q1", "--set", "t_end=0.5")
    el = run_json(tmp_path, "--method", "fem-q1", "--set", "t_end=0.5", "--set", "law=elastic")
    assert dp["uA_y_min"] < 1.2 * el["uA_y_min"]


def test_finite_strain_runs(tmp_path):
    m = run_json(tmp_path, "--method", "fem-q1", "--set", "t_end=0.3", "--set", "strain=finite")
    assert m["uA_y_min"] < 0


@pytest.mark.parametrize("argv, message", [
    (["--set", "analysis=bearing"], "cohesion"),
    (["--method", "rkpm", "--set", "analysis=bearing", "--set", "c=1e4"], "fem-p1"),
])
def test_bad_input(capsys, argv, message):
    assert main(["run", "footing", *argv]) == 2
    assert message in capsys.readouterr().err


def test_sensitivity_study_one_kernel(tmp_path):
    assert main(["study", "footing", "--methods", "rpim", "--set", "t_end=0.2",
                 "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "footing_sensitivity.json").read_text())
    assert {"fem-q1", "rpim-wendland-c2", "rpim-wendland-c4"} <= set(rows)


@pytest.mark.validate
def test_full_kernel_sweep(tmp_path):
    assert main(["study", "footing", "--out", str(tmp_path)]) == 0
