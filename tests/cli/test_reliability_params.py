"""Bad values of --set keys: exit 2, one "KEY=VALUE: need RANGE [unit]" message, nothing written.

Every key declares its unit, range and meaning once (dolfinx_meshfree.params.Spec); these
cases are the impossible or absurd values of the bad-input campaign (issue 14, class 1).
"""

from __future__ import annotations

import dataclasses

import pytest

from dolfinx_meshfree.params import check_values
from dolfinx_meshfree.scenes import SCENES, load_scene, meshfree_specs, scene_specs

CASES = [
    ("plate-hole", ["E=0"], "E=0: need (0, 1e13] [Pa]"),
    ("plate-hole", ["E=-5"], "E=-5: need"),
    ("plate-hole", ["nu=0.5"], "nu=0.5: need (-1, 0.5)"),
    ("plate-hole", ["nu=-1.5"], "nu=-1.5: need (-1, 0.5)"),
    ("patch5", ["E=0"], "E=0: need"),
    ("patch5", ["nu=0.7"], "nu=0.7: need"),
    ("patch5", ["E=1e308"], "E=1e+308: need (0, 1e13]"),
    ("patch5", ["E=nan"], "need a finite number"),
    ("patch5", ["interior=0.5"], "interior=0.5: need 2 comma-separated values"),
    ("column-dynamic", ["rho=0"], "rho=0: need (0, 1e5] [kg/m^3]"),
    ("column-consolidation", ["mobility=0"], "mobility=0: need (0, 1] [m^2/(Pa s)]"),
    ("column-consolidation", ["mobility=-1"], "mobility=-1: need"),
    ("column-consolidation", ["n0=1"], "n0=1: need (0, 1)"),
    ("plate-hole", ["quad_degree=100000"], "quad_degree=100000: need 0 or [1, 30]"),
    ("plate-hole", ["quad_degree=-3"], "quad_degree=-3: need 0 or [1, 30]"),
    ("plate-hole", ["mesh_size=0"], "mesh_size=0: need (0, inf) [m]"),
    ("infiernillo", ["lifts=99999999999"], "lifts=99999999999: need [1, 200]"),
    ("infiernillo", ["lifts=" + "9" * 30], "integer too large"),
    ("infiernillo", ["duration=1e308"], "duration=1e+308: need (0, 3600] [s]"),
    ("infiernillo", ["rayleigh=0.1"], "rayleigh=0.1: need 2 comma-separated values"),
    ("column-dynamic", ["dt=0"], "dt=0: need (0, 1e6] [s]"),
    ("column-dynamic", ["t_end=1e7", "dt=1e-3"], "the cap is 1,000,000 steps"),
    ("footing", ["dt=1e-12"], "t_end/dt = 2/1e-12"),
    ("footing", ["phi=95"], "phi=95: need [0, 90) [deg]"),
    ("footing", ["steps=0"], "steps=0: need [1, 1e6]"),
    ("biaxial", ["nodes_per_side=1000000000"], "nodes_per_side=1000000000: need [2, 300]"),
    ("biaxial", ["rate=bogus"], "rate=bogus: choose one of small, jaumann"),
    ("column-consolidation", ["p_method=fem-p9"], "p_method=fem-p9: choose one of"),
    ("patch5", ["support=0"], "support=0: need (0, 100]"),
    ("patch5", ["basis_order=50"], "basis_order=50: need [0, 2]"),
    ("patch5", ["batch_size=0"], "batch_size=0: need [1, 1e7]"),
    ("patch5", ["cpum_ratio=1.5"], "cpum_ratio=1.5: need (0, 1)"),
]


@pytest.mark.parametrize("scene, sets, message", CASES)
def test_impossible_value_exit_2(cli, tmp_path, scene, sets, message):
    out, js = tmp_path / "out", tmp_path / "r.json"
    argv = ["run", scene, "--method", "rkpm" if scene.startswith("patch") else "fem-q1"]
    if scene in ("plate-hole",):
        argv[-1] = "fem-p1"
    for s in sets:
        argv += ["--set", s]
    err = cli(*argv, "--out", out, "--json", js)
    assert message in err
    assert sorted(tmp_path.iterdir()) == []  # checked before anything is created


def test_every_key_declares_unit_range_and_meaning():
    # one place per key: a key without a spec would be neither checked nor listed
    for name in SCENES:
        scene = load_scene(name)
        specs = scene_specs(scene)
        fields = [f.name for f in dataclasses.fields(scene.Parameters)]
        missing = [f for f in fields if f not in specs or not specs[f].meaning]
        assert not missing, (name, missing)
        check_values(scene.Parameters(), specs)  # the defaults are admissible
    from dolfinx_meshfree.meshfree import MeshfreeSettings

    mf = meshfree_specs()
    missing = [f.name for f in dataclasses.fields(MeshfreeSettings)
               if f.name != "method" and (f.name not in mf or not mf[f.name].meaning)]
    assert not missing


def test_list_scene_prints_every_key(cli):
    out = cli("list", "footing", status=0)
    for field in dataclasses.fields(load_scene("footing").Parameters):
        assert f"  {field.name} " in out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("phi "))
    assert "33" in line and "[deg]" in line and "[0, 90)" in line and "friction" in line
    assert "meshfree keys" in out and "support" in out


def test_run_scene_help_lists_the_keys(cli):
    with pytest.raises(SystemExit) as exc:  # argparse's own --help exits 0
        cli("run", "--help", status=0)
    assert exc.value.code == 0
    out = cli("run", "plate-hole", "--help", status=0)
    assert "--overwrite" in out and "hole_radius" in out and "(0, 1e5] " in out


def test_default_method_follows_the_cell_type(cli, tmp_path):
    # column-dynamic is a quadrilateral scene: its default method is fem-q1, not fem-p1
    out = cli("run", "column-dynamic", "--set", "t_end=0.02", "--set", "dt=0.01", status=0)
    assert "column-dynamic / fem-q1" in out
