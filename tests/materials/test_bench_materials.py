import json

from dolfinx_meshfree.bench.materials import main


def test_bench_runs_and_writes_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert main(["--points", "200", "--repeat", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["hujeux_updates_per_s"] > 0 and data["drucker_prager_updates_per_s"] > 0
    assert data["hujeux_mean_substeps"] >= 1
    assert data["hujeux_ratio_to_target"] > 0 and data["hujeux_ratio_to_target_elastic_tangent"] > 0
    cases = data["hujeux_cases"]  # --increment and --large-increment, one run
    assert [c["increment"] for c in cases] == [1e-5, 1e-4]
    assert cases[1]["mean_substeps"] > cases[0]["mean_substeps"] >= 1  # sub-stepping active
    assert data["hujeux_call_us"] > data["hujeux_call_fixed_us"] > 0
    imp = data["hujeux_implicit"]  # the implicit integration on the same batch
    assert imp["increment_updates_per_s"] > 0 and imp["mean_newton_iterations"] >= 1
    assert abs(sum(imp["newton_iteration_histogram"].values()) - 1.0) < 1e-9
    mixed = imp["partly_elastic"]  # half the points fresh with 1/100 of the increment
    assert mixed["updates_per_s"] > 0
    assert mixed["elastic_step_fraction"] > imp["elastic_step_fraction"]
    assert mixed["mean_newton_iterations"] < imp["mean_newton_iterations"]
    assert abs(sum(mixed["newton_iteration_histogram"].values()) - 1.0) < 1e-9
    text = capsys.readouterr().out
    assert "continuum" in text and "elastic" in text and "/ 2e5" in text
