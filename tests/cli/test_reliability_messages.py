"""Every fix an error message suggests exists and works (issue 14, class 5).

Each test triggers the message, applies the suggested fix exactly as printed, and checks that
the run then passes (or fails differently).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.scenes import prepare_run

HOSTUN = "dolfinx_meshfree/data/hujeux/hostun.toml"


def _suggested(err, key):
    """The value the message suggests for ``--set key=VALUE``."""
    m = re.search(rf"--set {key}=([^\s,;)]+)", err)
    assert m, err
    return m[1]


@pytest.mark.parametrize("remedy", ["rpim", "perturb", "mta"])
def test_pim_on_a_regular_grid_is_told_its_own_remedies(cli, remedy):
    err = cli("run", "patch36", "--method", "pim")
    assert "pim_remedy=rpim (or perturb, mta" in err
    assert "auto_enlarge" not in err  # enlarging does not cure aligned nodes (it fails alike)
    out = cli("run", "patch36", "--method", "pim", "--set", f"pim_remedy={remedy}", status=0)
    assert "patch36 / pim" in out


def test_pim_or_rpim_method(cli):
    cli("run", "patch36", "--method", "rpim", status=0)  # the "or --method rpim" of the message


def test_small_support_is_told_a_support_that_works(cli):
    err = cli("run", "patch36", "--method", "rkpm", "--set", "support=0.8")
    support = _suggested(err, "support")
    assert float(support) == 1.6
    cli("run", "patch36", "--method", "rkpm", "--set", f"support={support}", status=0)
    assert "--set auto_enlarge=true" in err
    cli("run", "patch36", "--method", "rkpm", "--set", "support=0.8", "--set",
        "auto_enlarge=true", status=0)


def test_hujeux_overconsolidation_names_keys_that_exist(cli, tmp_path):
    args = ["study", "material", "triaxial-drained", "--law", "hujeux", "--params", HOSTUN,
            "--set", "steps=5", "--quiet"]
    err = cli(*args, "--set", "p0=5e7", "--out", tmp_path / "a")
    assert "key pco of the parameter file" in err and "--set p0=" in err
    assert "pass init_pc" not in err  # init_pc is not a key of any file or command
    cli(*args, "--set", "p0=1e5", "--out", tmp_path / "b", status=0)  # below d |pco|


def test_record_in_cm_per_s2_declared_as_g(cli, tmp_path):
    t = np.arange(0.0, 1.0, 0.02)
    path = tmp_path / "gal.csv"
    np.savetxt(path, np.c_[t, 98.0 * np.sin(2 * np.pi * t)], delimiter=",")  # 0.1 g in cm/s^2
    err = cli("run", "infiernillo", "--set", f"record={path}", "--set", "law=elastic")
    assert "97.8 g" in err and "more than any recorded earthquake" in err
    unit, scale = _suggested(err, "record_unit"), _suggested(err, "record_scale")
    assert (unit, scale) == ("m/s2", "0.01")
    pr = prepare_run("infiernillo", "fem-q1", {"record": str(path), "law": "elastic",
                                               "record_unit": unit, "record_scale": scale})
    assert pr.params.record_unit == "m/s2"  # accepted: PGA 0.1 g


def test_mesh_size_guard_names_a_size_that_passes(cli, monkeypatch):
    from dolfinx_meshfree.meshing import builders
    from dolfinx_meshfree.meshing.builders import check_node_count

    monkeypatch.setattr(builders, "node_cap", lambda: 500_000)  # free memory moves meanwhile

    err = cli("mesh", "plate-hole", "--set", "mesh_size=1e-4", "-o", "/tmp/never.msh")
    size = float(re.search(r"use mesh_size >= ([0-9.e-]+) m", err)[1])
    length, a = 5.0, 1.0
    area = length**2 - np.pi * a**2 / 4 + 8 * (np.pi * (3 * a) ** 2 / 4 - np.pi * a**2 / 4)
    with pytest.raises(InputError):
        check_node_count(area, 1e-4)
    check_node_count(area, size)  # the suggested size is admitted


def test_step_cap_names_a_dt_that_passes(cli):
    err = cli("run", "footing", "--set", "dt=1e-12")
    dt = float(re.search(r"use dt >= ([0-9.e-]+) s", err)[1])
    prepare_run("footing", "fem-q1", {"dt": str(dt * 1.001)})


def test_non_empty_out_is_told_overwrite(cli, tmp_path):
    (tmp_path / "res").mkdir()
    (tmp_path / "res" / "old").write_text("x")
    assert "add --overwrite" in cli("run", "patch5", "--out", tmp_path / "res")
    cli("run", "patch5", "--out", tmp_path / "res", "--overwrite", "--quiet", status=0)


def test_checkpoint_without_out_is_told_out():
    with pytest.raises(InputError, match="give --out DIR"):
        prepare_run("infiernillo", "fem-q1", {"checkpoint": "0.02"}, has_out=False)
    prepare_run("infiernillo", "fem-q1", {"checkpoint": "0.02"}, has_out=True)


def test_hooke_with_infinite_modulus_is_told_the_range(cli, tmp_path):
    path = tmp_path / "h.toml"
    path.write_text("E = inf\nnu = 0.3\n")
    args = ["study", "material", "triaxial-drained", "--law", "hooke", "--quiet"]
    err = cli(*args, "--params", path, "--out", tmp_path / "a")
    assert "E=inf: need (0, 1e13] [Pa]" in err and "more --set steps" not in err
    path.write_text("E = 1e9\nnu = 0.3\n")
    cli(*args, "--params", path, "--out", tmp_path / "b", status=0)

