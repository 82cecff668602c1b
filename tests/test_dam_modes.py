"""The dam eigenfrequency study that decides the Table 4.1 stiffness unit."""

import json

import pytest

from dolfinx_meshfree.cli import main


def test_dam_modes_unit_decision(tmp_path):
    assert main(["study", "dam-modes", "--methods", "fem-q1,rkpm", "--units", "1e6,1e8",
                 "--modes", "2", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "dam_modes.json").read_text())
    f = {(r["method"], r["unit_Pa"]): r["f1_Hz"] for r in rows}
    for m in ("fem-q1", "rkpm"):
        assert f[(m, 1e8)] / f[(m, 1e6)] == pytest.approx(10.0, rel=1e-6)  # f ~ sqrt(G)
        assert f[(m, 1e6)] < 0.3 < 1.3 < f[(m, 1e8)] < 3.0  # MPa reading far below the record
    assert f[("rkpm", 1e8)] == pytest.approx(f[("fem-q1", 1e8)], rel=0.02)
    assert (tmp_path / "dam_modes.png").stat().st_size > 0


def test_dam_modes_rejects_triangle_methods(capsys):
    assert main(["study", "dam-modes", "--methods", "fem-p1"]) == 2
    assert "quadrilateral" in capsys.readouterr().err
