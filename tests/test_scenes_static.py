"""Static scenes end to end through the CLI: patch tests with FE and meshfree spaces."""

import json

import pytest

from dolfinx_meshfree.cli import main


def run_json(tmp_path, *argv):
    path = tmp_path / "r.json"
    assert main(["run", *argv, "--json", str(path), "--quiet"]) == 0
    return json.loads(path.read_text())


@pytest.mark.parametrize("field", ["elasticity", "poisson"])
@pytest.mark.parametrize("layout", ["regular", "irregular"])
@pytest.mark.parametrize("method", ["fem-p1", "fem-p2"])
def test_fem_passes_patch36(tmp_path, method, layout, field):
    r = run_json(
        tmp_path,
        "patch36",
        "--method",
        method,
        "--set",
        f"layout={layout}",
        "--set",
        f"field={field}",
    )
    assert max(r["errors"].values()) < 1e-10


# e_u [%] measured on the irregular layout with Gauss quadrature (EFGM = RKPM: linear basis)
PATCH36_GAUSS_E_U = {
    ("elasticity", "efgm"): 0.07610, ("elasticity", "rkpm"): 0.07610,
    ("elasticity", "rpim"): 1.0234, ("poisson", "efgm"): 0.02691,
    ("poisson", "rkpm"): 0.02691, ("poisson", "rpim"): 0.3691,
}  # fmt: skip


@pytest.mark.parametrize("field", ["elasticity", "poisson"])
@pytest.mark.parametrize("method", ["efgm", "rkpm", "rpim"])
def test_meshfree_patch36_end_to_end(tmp_path, method, field):
    r = run_json(
        tmp_path,
        "patch36",
        "--method",
        method,
        "--set",
        f"field={field}",
        "--set",
        "layout=irregular",
    )
    assert r["dofs"] == (72 if field == "elasticity" else 36)
    # Gauss quadrature of rational shape functions: small but non-zero patch-test error
    # (integration=vci removes it: tests/test_patch_every_method.py); measured values, 5 %
    assert r["errors"]["e_u"] == pytest.approx(PATCH36_GAUSS_E_U[field, method], rel=0.05)
    assert r["parameters"]["kernel"] == ("wendland-c2" if method == "rpim" else "spline2")


def test_efgm_equals_rkpm_for_complete_basis(tmp_path):
    a = run_json(tmp_path, "plate-hole", "--method", "efgm", "--set", "mesh_size=1.0")
    b = run_json(tmp_path, "plate-hole", "--method", "rkpm", "--set", "mesh_size=1.0")
    assert a["errors"]["e_u"] == pytest.approx(b["errors"]["e_u"], rel=1e-8)


def test_patch5_symmetric_node_passes(tmp_path):
    r = run_json(
        tmp_path,
        "patch5",
        "--method",
        "rkpm",
        "--set",
        "interior=0.5,0.5",
        "--set",
        "interpolating=true",
        "--set",
        "quad_degree=2",
    )
    assert r["errors"]["e_u"] < 1e-8
    r = run_json(
        tmp_path,
        "patch5",
        "--method",
        "rkpm",
        "--set",
        "interior=0.5,0.6",
        "--set",
        "interpolating=true",
        "--set",
        "quad_degree=2",
    )
    assert r["errors"]["e_ux"] < 1e-8 < r["errors"]["e_uy"]  # symmetry keeps u_x exact


@pytest.mark.parametrize("scene", ["patch15", "cantilever"])
def test_new_static_scenes_json(tmp_path, scene):
    r = run_json(
        tmp_path,
        scene,
        "--method",
        "rkpm",
        "--set",
        "dirichlet=nitsche",
        "--set",
        "integration=vci",
    )
    assert set(r["errors"]) == {"e_u", "e_ux", "e_uy", "e_dux", "e_duy", "e_energy"}
    assert set(r["timings"]) >= {"mesh", "shape_functions", "assembly", "solve", "total"}
    assert r["parameters"]["integration"] == "vci" and r["parameters"]["dirichlet"] == "nitsche"
    if scene == "patch15":
        assert r["dofs"] == 30 and max(r["errors"].values()) < 1e-8
        assert r["parameters"]["kernel"] == "sinusoidal"  # thesis setting (MESHFREE_DEFAULTS)
    else:
        assert r["metrics"]["tip_error"] < 0.5


def test_bad_technique_exits_2(tmp_path):
    assert main(["run", "patch36", "--method", "rkpm", "--set", "dirichlet=magic", "--quiet"]) == 2
    assert (
        main(["run", "patch36", "--method", "rkpm", "--set", "integration=magic", "--quiet"]) == 2
    )
