"""The benchmarks run and report consistent numbers (no timing is asserted: ratios are for notes).

``bench materials`` has its own test (tests/materials/test_bench_materials.py).
"""

import json
import math
from pathlib import Path

from dolfinx_meshfree.bench import assembly, dam, dynamic, shapes, stress


def _finite_positive(*values):
    return all(math.isfinite(v) and v > 0 for v in values)


def test_bench_assembly(tmp_path):
    out = tmp_path / "a.json"
    assert assembly.main(["--n", "10", "--repeat", "1", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["dofs"] == 2 * 11 * 11  # P1 vector field on a 10 x 10 square
    assert _finite_positive(
        d["matrix_ratio_custom_over_dolfinx"], d["vector_ratio_custom_over_dolfinx"]
    )
    assert d["custom_vector_scatter_only_s"] <= d["custom_vector_s"]


def test_bench_shapes(tmp_path):
    out = tmp_path / "s.json"
    assert shapes.main(["--points", "100", "--loop-points", "10", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["points"] == 100 and set(d["methods"]) >= {"efgm", "rkpm", "rpim"}
    for m in d["methods"].values():
        assert _finite_positive(m["evals_per_s"], m["loop_evals_per_s"], m["neighbors_mean"])
    r = d["methods"]["rpim"]  # compiled RPIM against its numpy path and the 1.5e6 target
    assert _finite_positive(r["numpy_evals_per_s"], r["speedup_vs_numpy"], r["ratio_to_target"])
    assert r["target_evals_per_s"] == 1.5e6
    assert math.isclose(r["ratio_to_target"] * 1.5e6, r["evals_per_s"], rel_tol=1e-12)


def test_bench_dynamic(tmp_path):
    out = tmp_path / "d.json"
    assert dynamic.main(["--mesh-size", "2.0", "--repeat", "1", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    fem, ufl = d["fem-custom"], d["fem-dolfinx"]
    assert fem["dofs"] == ufl["dofs"] and fem["nnz"] == ufl["nnz"]  # the same problem twice
    assert ufl["assembly_ratio"] == 1.0 and _finite_positive(d["rpim"]["assembly_ratio"])


def test_bench_stress(tmp_path):
    out = tmp_path / "st.json"
    assert stress.main(["--points", "20", "--repeat", "1", "--json", str(out)]) == 0
    runs = json.loads(out.read_text())["runs"]
    assert {(r["law"], r["rate"]) for r in runs} >= {("hooke", "jaumann"), ("hujeux", "jaumann")}
    assert all(_finite_positive(r["ratio"], r["numba_s"], r["numpy_s"]) for r in runs)


def test_bench_dam_against_the_same_tree(tmp_path):
    """Two steps of the dam, the tree against itself: equal metrics, finite ratios."""
    out = tmp_path / "dam.json"
    tree = str(Path(dam.__file__).resolve().parents[2])
    assert dam.main(["--methods", "fem-q1", "--laws", "elastic", "--duration", "0.04",
                     "--no-warm", "--baseline", tree, "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    row = d["cases"]["fem-q1/elastic"]
    assert row["new"]["newton_iterations"] >= 2 and row["new"]["metrics"]
    assert row["metrics_max_rel_diff"] == 0.0  # the same code: the same bits
    assert _finite_positive(row["cpu_ratio"], row["new"]["peak_mb"], row["new"]["run_cpu_s"])


def test_max_relative_difference():
    assert dam.max_relative_difference({"a": 1.0, "b": 0.0}, {"a": 1.0, "b": 0.0}) == 0.0
    assert math.isclose(dam.max_relative_difference({"a": 2.0, "c": 5.0}, {"a": 1.0}), 0.5)
