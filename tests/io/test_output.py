"""Result files of io/output.py: the study tables (write_rows) and atomic JSON."""

import json
import math

import pytest

from dolfinx_meshfree.io.output import write_json_atomic, write_rows


def test_rows_csv_and_json_agree(tmp_path):
    rows = [{"method": "fem-q1", "f": 1.78, "n": 758}, {"method": "rpim", "f": math.nan, "n": 758}]
    write_rows(tmp_path / "sub" / "table", rows)
    lines = (tmp_path / "sub" / "table.csv").read_text().splitlines()
    assert lines == ["method,f,n", "fem-q1,1.78,758", "rpim,,758"]  # NaN: empty cell
    data = json.loads((tmp_path / "sub" / "table.json").read_text())
    assert data == [{"method": "fem-q1", "f": 1.78, "n": 758}, {"method": "rpim", "f": None,
                                                                 "n": 758}]
    assert not list((tmp_path / "sub").glob(".*.tmp"))  # no temporary left behind


def test_json_refuses_nan_without_a_half_file(tmp_path):
    with pytest.raises(ValueError):
        write_json_atomic(tmp_path / "x.json", {"a": math.nan})
    assert not list(tmp_path.iterdir())
