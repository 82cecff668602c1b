"""Parameter files: the shipped sets load; bad files fail before any computation."""

from pathlib import Path

import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.materials.hujeux import (
    HUJEUX_KEYS,
    Hujeux,
    hujeux_data_path,
    load_hujeux_params,
)


@pytest.mark.parametrize("name", ["core", "filters", "rockfill", "hostun"])
def test_shipped_sets_load(name):
    law = load_hujeux_params(hujeux_data_path(name))
    assert isinstance(law, Hujeux) and law.pco < 0 and law.pref < 0


def _write(tmp_path: Path, **changes) -> Path:
    text = hujeux_data_path("hostun").read_text().splitlines()
    out = []
    for line in text:
        key = line.split("=")[0].strip()
        if key in changes:
            if changes[key] is None:
                continue
            line = f"{key} = {changes[key]}"
        out.append(line)
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(out) + "\n")
    return path


@pytest.mark.parametrize(
    "changes, pattern",
    [
        ({"rmob": None}, "missing keys rmob"),
        ({"phi": -33.0}, "psd sign convention"),
        ({"beta": -24.0}, "psd sign convention"),
        ({"pco": 1.0e6}, "code_aster signs"),
        ({"rd_ela": 0.05}, "rd_ela = 0.05 >= rhys"),
        ({"rd_cyc": 0.06}, "rd_cyc = 0.06 >= rhys"),
        ({"rhys": 0.95}, "r_hys < r_mob"),
        ({"k": 516.2}, "look like MPa"),
        ({"b": '"x"'}, "b = 'x' is not a number"),
        ({"acyc": 0.1}, "acyc"),
    ],
)
def test_bad_files(tmp_path, changes, pattern):
    with pytest.raises(InputError, match=pattern):
        load_hujeux_params(_write(tmp_path, **changes))


def test_unknown_key_and_syntax(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text(hujeux_data_path("hostun").read_text() + "alpha = 1.0\n")
    with pytest.raises(InputError, match="unknown keys alpha"):
        load_hujeux_params(p)
    p.write_text("k = = 1\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_hujeux_params(p)
    with pytest.raises(InputError, match="not found"):
        load_hujeux_params(tmp_path / "nope.toml")
    with pytest.raises(InputError, match="no Hujeux parameter set"):
        hujeux_data_path("clay")


def test_keys_are_the_code_aster_keywords():
    assert HUJEUX_KEYS == tuple(
        "k g n beta d b phi angdil pco pref amon acyc cmon ccyc rd_ela ri_ela rd_cyc ri_cyc "
        "rhys rmob xm dila ptrac xkimin".split()
    )
