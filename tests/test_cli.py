"""CLI contract: list, mesh, run --json, and bad input -> one message, exit 2, no file."""

import json
import subprocess
import sys

import pytest

from dolfinx_meshfree.cli import main


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for word in ("plate-hole", "patch36", "fem-p2", "rkpm", "wendland-c2"):
        assert word in out


def test_run_plate_hole_json(tmp_path):
    path = tmp_path / "r.json"
    assert main(["run", "plate-hole", "--method", "fem-p2", "--json", str(path), "--quiet"]) == 0
    r = json.loads(path.read_text())
    assert r["scene"] == "plate-hole" and r["method"] == "fem-p2"
    assert set(r["errors"]) == {"e_u", "e_ux", "e_uy", "e_dux", "e_duy", "e_energy"}
    assert 0 < r["errors"]["e_u"] < 1.0  # percent
    assert set(r["timings"]) == {
        "mesh", "neighbors", "shape_functions", "assembly", "solve", "total"
    }
    assert r["versions"]["dolfinx"].startswith("0.11")
    assert r["dofs"] > 0


def test_run_writes_outputs(tmp_path):
    out = tmp_path / "res"
    assert main(["run", "patch36", "--method", "rkpm", "--out", str(out), "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"patch36_rkpm.xdmf", "patch36_rkpm.h5", "patch36_rkpm.png"} <= names


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "no-such-scene"], "unknown scene"),
        (["run", "plate-hole", "--method", "femp2"], "unknown method"),
        (["run", "plate-hole", "--set", "mesh_size=abc"], "not a valid float"),
        (["run", "plate-hole", "--set", "mesh_size"], "malformed --set"),
        (["run", "plate-hole", "--set", "meshsize=0.3"], "unknown parameter"),
        (["run", "plate-hole", "--set", "mesh_size=-1"], "mesh_size"),
        (["run", "plate-hole", "--set", "mesh_file=/nonexistent/x.msh"], "not found"),
        (["run", "patch36", "--method", "rkpm", "--set", "support=0.3"], "singular"),
    ],
)
def test_bad_input_exit_2(tmp_path, capsys, argv, message):
    path = tmp_path / "r.json"
    assert main([*argv, "--json", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1  # one clear message
    assert not path.exists()  # no partial result


def test_mesh_lacking_group_exit_2(tmp_path, capsys):
    # a patch mesh has no 'hole' group: running plate-hole on it must say which group is missing
    msh = tmp_path / "patch.msh"
    assert main(["mesh", "patch36", "-o", str(msh)]) == 0
    assert main(["run", "plate-hole", "--set", f"mesh_file={msh}"]) == 2
    assert "hole" in capsys.readouterr().err


def test_module_entry_point_exit_status():
    r = subprocess.run(
        [sys.executable, "-m", "dolfinx_meshfree", "run", "nope"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "unknown scene" in r.stderr
