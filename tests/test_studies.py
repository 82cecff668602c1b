"""Studies: convergence, cost and stability write reproducible CSV + PNG; issue-4 rates.

The short checks run in the default suite; the full studies (the charts of docs/methods.md)
and the plate-hole rate acceptance are ``@pytest.mark.validate`` (``make validate``), which
writes them to ``out_validate/`` at the repository root.
"""

from pathlib import Path

import pytest

from dolfinx_meshfree.cli import main
from dolfinx_meshfree.studies.stability import zero_energy_modes

VALIDATE = Path(__file__).resolve().parents[1] / "out_validate"


def test_convergence_study_small(tmp_path, capsys):
    argv = [
        "study",
        "convergence",
        "plate-hole",
        "--methods",
        "fem-p1,rkpm",
        "--sizes",
        "1.0,0.5",
        "--out",
    ]
    assert main([*argv, str(tmp_path / "a")]) == 0
    assert "rate e_u" in capsys.readouterr().out
    assert main([*argv, str(tmp_path / "b")]) == 0
    for name in ("convergence.csv", "convergence-rates.csv"):  # bit-for-bit reproducible
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert (tmp_path / "a" / "convergence-h.png").stat().st_size > 1000
    assert (tmp_path / "a" / "convergence-dofs.png").exists()
    assert "t_total" in (tmp_path / "a" / "convergence-timings.csv").read_text()
    assert "t_total" not in (tmp_path / "a" / "convergence.csv").read_text()


def test_cost_study_marks_failures(tmp_path):
    assert (
        main(
            [
                "study",
                "cost",
                "plate-hole",
                "--methods",
                "fem-p1,pim",
                "--sizes",
                "0.5",
                "--repeat",
                "1",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    text = (tmp_path / "cost.csv").read_text()
    assert "fem-p1" in text and "failed: SingularMomentError" in text  # PIM: singular P
    assert (tmp_path / "cost.png").exists()


def test_study_bad_input_exits_2(tmp_path):
    assert main(["study", "convergence", "patch36", "--out", str(tmp_path)]) == 2  # no mesh_size


@pytest.mark.parametrize("integration", ["gauss", "nodal", "scni"])
def test_zero_energy_modes_counted(integration):
    n, soft = zero_energy_modes("rkpm", integration)
    assert n == 0 and 0 < soft < 1


# --- long runs: make validate


def _rates(tmp, methods, sizes, *sets):
    args = [a for s in sets for a in ("--set", s)]
    assert (
        main(
            [
                "study",
                "convergence",
                "plate-hole",
                "--methods",
                methods,
                "--sizes",
                sizes,
                *args,
                "--out",
                str(tmp),
            ]
        )
        == 0
    )
    rows = (tmp / "convergence-rates.csv").read_text().splitlines()[1:]
    return {r.split(",")[0]: (float(r.split(",")[1]), float(r.split(",")[2])) for r in rows}


@pytest.mark.validate
def test_plate_hole_rates_linear():
    out = VALIDATE / "convergence-linear"
    r = _rates(out, "fem-p1,efgm,rkpm", "1.0,0.5,0.25,0.125")
    r.update(
        _rates(VALIDATE / "convergence-rpim-vci", "rpim", "1.0,0.5,0.25,0.125", "integration=vci")
    )
    for m in ("fem-p1", "efgm", "rkpm", "rpim"):
        l2, energy = r[m]
        assert l2 >= 1.8 and energy >= 0.8, (m, r[m])


@pytest.mark.validate
def test_plate_hole_quadratic_raises_energy_rate():
    lin = _rates(VALIDATE / "convergence-lin3", "fem-p1,efgm", "1.0,0.5,0.25")
    quad = _rates(VALIDATE / "convergence-quadratic", "fem-p2", "1.0,0.5,0.25")
    quad.update(
        _rates(
            VALIDATE / "convergence-quadratic-mf",
            "efgm",
            "1.0,0.5,0.25",
            "basis_order=2",
            "support=3.0",
        )
    )
    assert quad["fem-p2"][1] >= lin["fem-p1"][1] + 0.8
    # linear EFGM is pre-asymptotically superconvergent in energy here (1.8 over 1 -> 0.25,
    # step rates 2.0, 1.6, then 1.1 at 0.125): the quadratic basis gives 2.5
    assert quad["efgm"][1] >= 2.3 and quad["efgm"][1] >= lin["efgm"][1] + 0.5
    # the polygonal hole (affine geometry) caps the L2 rate near 2 for every method
    assert quad["fem-p2"][0] >= 1.8 and quad["efgm"][0] >= 1.8


@pytest.mark.validate
def test_cost_study_full():
    out = VALIDATE / "cost"
    assert (
        main(["study", "cost", "plate-hole", "--sizes", "1.0,0.5,0.25,0.125", "--out", str(out)])
        == 0
    )
    assert (out / "cost.png").exists()
    first = (out / "cost.csv").read_bytes()
    assert first.count(b"\n") == 1 + 9 * 4


@pytest.mark.validate
def test_stability_study_full_reproducible(tmp_path):
    out = VALIDATE / "stability"
    argv = [
        "study",
        "stability",
        "patch36",
        "--set",
        "layout=irregular",
        "--set",
        "dirichlet=nitsche",
    ]
    assert main([*argv, "--out", str(out)]) == 0
    assert main([*argv, "--out", str(tmp_path)]) == 0
    for name in ("support", "quadrature", "irregularity", "modes"):
        assert (out / f"stability-{name}.csv").read_bytes() == (
            tmp_path / f"stability-{name}.csv"
        ).read_bytes()
        assert (out / f"stability-{name}.png").exists()
    assert b"failed: SingularMomentError" in (out / "stability-support.csv").read_bytes()
