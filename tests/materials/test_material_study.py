"""The T3-T6 paths (and the others) run through ``study material`` and write their outputs."""

import csv

import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.studies.material import COLUMNS, main

HOSTUN = "dolfinx_meshfree/data/hujeux/hostun.toml"


def _read(out):
    with open(out / "history.csv") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == COLUMNS
    return np.array(rows[1:], dtype=float)


@pytest.mark.parametrize(
    "path, sets, nrows",
    [
        ("simple-shear-cyclic", ["amplitude=2e-3"], 1001),  # T3
        ("simple-shear-cyclic", ["amplitude=2e-5", "steps=200"], 201),  # T3, small A
        ("triaxial-undrained", ["p0=50e3", "eps_max=0.02"], 1001),  # T5
        ("triaxial-undrained-cyclic", [], 4401),  # T6
        ("isotropic-cycle", ["steps=50"], 151),  # T2 path
        ("triaxial-drained", ["steps=200"], 201),  # T1 path
    ],
)
def test_hujeux_paths_write_histories(tmp_path, path, sets, nrows):
    argv = [path, "--law", "hujeux", "--params", HOSTUN, "--out", str(tmp_path), "--quiet"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    a = _read(tmp_path)
    assert a.shape == (nrows, len(COLUMNS)) and np.all(np.isfinite(a))
    for png in ("q_eps.png", "epsv_eps.png", "tau_gamma.png", "p_q.png"):
        assert (tmp_path / png).stat().st_size > 1000
    c = {k: a[:, i] for i, k in enumerate(COLUMNS)}
    assert np.all(c["p"] < 0)  # compression negative
    assert np.allclose(c["eps_v"], c["eps_xx"] + c["eps_yy"] + c["eps_zz"])
    if path == "simple-shear-cyclic":
        amp = float(sets[0].split("=")[1])
        assert np.isclose(c["eps_xy"].min(), -amp) and np.isclose(c["eps_xy"].max(), amp)
        assert np.allclose(c["p"], -50e3, rtol=1e-4)  # constant normal stresses
        assert np.all(np.diff(c["r3"]) >= -1e-15)  # radii never decrease
    if path.startswith("triaxial-undrained"):
        assert np.allclose(c["eps_v"], 0.0, atol=1e-14)
    if path == "triaxial-undrained-cyclic":
        q_signed = c["sig_xx"] - c["sig_zz"]  # extension first (wtnv134a)
        assert abs(q_signed.max() - 15e3) < 30 and abs(q_signed.min() + 15e3) < 30
        assert q_signed[np.argmin(np.abs(c["t"] - 10.0))] < -14.9e3
        assert c["p"][-1] > -20e3  # pore pressure builds up: p' falls from 30 kPa


def test_biaxial_plane_strain_t4(tmp_path):
    t4 = tmp_path / "t4.toml"
    text = open(HOSTUN).read()
    for key, value in {"k": "148e6", "g": "68e6", "n": "0.0", "beta": "30.0", "pco": "-0.4e6",
                       "amon": "0.017", "cmon": "0.08", "ccyc": "0.04", "rd_ela": "0.01",
                       "rd_cyc": "0.01", "ri_ela": "1e-4", "ri_cyc": "1e-4"}.items():  # fmt: skip
        lines = [ln if ln.split("=")[0].strip() != key else f"{key} = {value}"
                 for ln in text.splitlines()]  # fmt: skip
        text = "\n".join(lines) + "\n"
    t4.write_text(text)
    out = tmp_path / "out"
    assert main(["biaxial-plane-strain", "--params", str(t4), "--out", str(out), "--quiet",
                 "--set", "steps=500"]) == 0  # fmt: skip
    c = {k: v for k, v in zip(COLUMNS, _read(out).T, strict=True)}
    assert np.allclose(c["eps_zz"], 0.0) and np.allclose(c["sig_xx"], -100e3, rtol=1e-4)
    assert np.isclose(c["eps_yy"][-1], -0.2)


DP_TOML = "E = 30e6\nnu = 0.3\nphi = 33.0\nc = 1e3\n"


HOOKE_TOML = "E = 30e6\nnu = 0.3\n"


@pytest.mark.parametrize("law, toml", [("drucker-prager", DP_TOML), ("hooke", HOOKE_TOML)])
def test_other_laws(tmp_path, law, toml):
    f = tmp_path / "p.toml"
    f.write_text(toml)
    out = tmp_path / "o"
    assert main(["triaxial-drained", "--law", law, "--params", str(f), "--out", str(out),
                 "--quiet", "--set", "steps=100", "--set", "eps_max=0.02"]) == 0  # fmt: skip
    c = {k: v for k, v in zip(COLUMNS, _read(out).T, strict=True)}
    assert np.all(np.isnan(c["r1"]))
    if law == "drucker-prager":
        assert c["eps_v_p"][-1] > 0  # associated: plastic dilation


@pytest.mark.parametrize(
    "argv, pattern",
    [
        (["triax"], "choose one of biaxial-plane-strain"),
        (["triaxial-drained", "--set", "nope=1"], "valid keys"),
        (["triaxial-drained", "--set", "p0=abc"], "not a valid float"),
        (["triaxial-drained", "--set", "p0=-5"], "must be > 0"),
        (["triaxial-drained", "--law", "cam-clay"], "unknown --law"),
        (["triaxial-drained", "--law", "hujeux"], "needs --params"),
    ],
)
def test_bad_input(tmp_path, argv, pattern):
    if "--law" in argv and "cam-clay" not in argv and "hujeux" not in argv:
        argv = argv + ["--params", HOSTUN]
    if argv[0] != "triax" and "--law" not in argv:
        argv = argv + ["--params", HOSTUN]
    with pytest.raises(InputError, match=pattern):
        main(argv + ["--out", str(tmp_path / "x")])
    assert not (tmp_path / "x").exists()  # nothing written
