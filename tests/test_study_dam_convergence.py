"""``study dam-convergence``: the checks and the chatter indicator, then a short real run."""

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.studies import dam_convergence as dc


def _row(settlement=0.3, pga=0.2, newton=2.0, hf=0.01):
    return {"crest_settlement": settlement, "dm_horizontal": 0.1, "crest_pga": pga,
            "crest_peak_frequency": 1.8, "newton_mean": newton, "cc_hf_x": hf, "cc_hf_y": hf,
            "base_hf_x": 0.02, "base_hf_y": 0.02}


def _verdicts(rows):
    return {name: ok for name, _, _, ok in dc.compare(rows)}


def test_checks_pass_and_fail_at_their_limits():
    rows = {"base": _row(), "half-dt": _row(settlement=0.3 * 1.029, pga=0.2 * 1.09),
            "tight-tol": _row(settlement=0.3 * 1.004), "repeat": _row(),
            "weak": _row(settlement=9e-4)}
    assert all(_verdicts(rows).values()), dc.compare(rows)
    rows["half-dt"] = _row(settlement=0.3 * 1.04, newton=3.5, hf=0.5)
    rows["repeat"] = _row(pga=0.2 + 1e-12)
    rows["weak"] = _row(settlement=-2e-3)
    v = _verdicts(rows)
    failed = {k for k, ok in v.items() if not ok}
    assert failed == {"settlement vs dt/2", "repeat identical", "weak record: |settlement| [m]",
                      "Newton mean it/step (half-dt)", "chatter: crest power > 10 Hz (half-dt)"}


def test_chatter_sees_step_to_step_alternation(tmp_path):
    t = np.arange(0.0, 8.0, 0.02)
    smooth = np.sin(2 * np.pi * 1.8 * t)
    names = "t,ab_x,ab_y,cc_ux,cc_uy,dm_ux,dm_uy,cc_ax,cc_ay,dm_ax,dm_ay"
    for label, crest in (("smooth", smooth), ("chatter", smooth + (-1.0) ** np.arange(t.size))):
        data = np.c_[t, smooth, smooth, 0 * t, 0 * t, 0 * t, 0 * t, crest, smooth, 0 * t, 0 * t]
        path = tmp_path / f"{label}.csv"
        np.savetxt(path, data, delimiter=",", header=f"columns: {names}")
        hf = dc.chatter(path)
        assert hf["base_hf_x"] < 0.01  # leakage of a non-integer number of periods
        assert (hf["cc_hf_x"] > 0.5) == (label == "chatter"), hf


def test_runs_must_include_base(tmp_path):
    with pytest.raises(InputError, match="give 'base'"):
        dc.main(["--runs", "half-dt", "--out", str(tmp_path)])


def test_short_real_run(tmp_path):
    """0.1 s of record: the repeat is identical."""
    assert dc.main(["--duration", "0.1", "--runs", "base,repeat", "--out",
                    str(tmp_path)]) == 0
    text = (tmp_path / "dam_convergence.md").read_text()
    assert "| repeat identical | 0 | 0 | PASS |" in text
    assert (tmp_path / "dam_convergence.csv").exists()
    assert (tmp_path / "base" / "histories_fem-q1.csv").exists()


def test_a_diverging_variant_is_a_failed_check(tmp_path, monkeypatch):
    """tight-tol diverges: the study reports it and goes on with the other runs."""
    from dolfinx_meshfree import scenes
    from dolfinx_meshfree.errors import NewtonDivergence

    real = scenes.run_scene

    def fake(name, method, overrides, out):
        if float(overrides.get("tol", 1.0)) < 1e-3:
            raise NewtonDivergence("Newton did not converge at t = 0.04 s (details)")
        return real(name, method, overrides, out)

    monkeypatch.setattr(scenes, "run_scene", fake)
    assert dc.main(["--duration", "0.06", "--runs", "base,tight-tol", "--out",
                    str(tmp_path)]) == 0
    text = (tmp_path / "dam_convergence.md").read_text()
    assert "| tight-tol run completes | 1 | 0 | FAIL |" in text
    assert "* tight-tol: Newton did not converge at t = 0.04 s" in text
