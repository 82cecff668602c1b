import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.studies.shapes import main


def test_shapes_study_writes_three_pngs(tmp_path):
    assert (
        main(
            ["--method", "efgm", "--kernel", "quartic", "--support", "2.5", "--out", str(tmp_path)]
        )
        == 0
    )
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == [f"shapes_efgm_quartic_{s}.png" for s in ("1d", "2d", "kernel")]
    assert all(p.stat().st_size > 1000 for p in tmp_path.glob("*.png"))


def test_shapes_study_rejects_unknown_method(tmp_path):
    with pytest.raises(InputError, match="method"):
        main(["--method", "bogus", "--out", str(tmp_path)])
