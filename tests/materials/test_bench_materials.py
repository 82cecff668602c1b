import json

from dolfinx_meshfree.bench.materials import main


def test_bench_runs_and_writes_json(tmp_path):
    out = tmp_path / "b.json"
    assert main(["--points", "200", "--repeat", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["hujeux_updates_per_s"] > 0 and data["drucker_prager_updates_per_s"] > 0
    assert data["hujeux_mean_substeps"] >= 1
