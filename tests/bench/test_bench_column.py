"""``bench column`` runs and reports the scene's metric per grid (no timing is asserted)."""

import json
import math

from dolfinx_meshfree.bench import column


def test_bench_column(tmp_path):
    out = tmp_path / "c.json"
    args = ["--mesh-size", "3.0", "--methods", "fem-q1", "--grids", "default", "adaptive",
            "--json", str(out)]
    assert column.main(args) == 0
    rows = json.loads(out.read_text())
    assert [r["grid"] for r in rows] == ["default", "adaptive"]
    default, adaptive = rows
    assert default["steps"] == 198 and adaptive["steps"] < default["steps"]
    for r in rows:
        assert math.isfinite(r["cpu_s"]) and r["cpu_s"] > 0 and 0 < r["terzaghi_error"] < 0.05
