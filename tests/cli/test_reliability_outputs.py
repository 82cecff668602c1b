"""Output targets checked before computing; results committed all-or-nothing; one writer.

Issue 14, classes 2, 3 and 8: each case asserts the exit status, one message without a
traceback, and the state of the output location afterwards (unchanged, no hidden staging or
lock files).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PATCH = ["run", "patch5", "--method", "fem-p1", "--quiet"]


@pytest.fixture
def place(tmp_path):
    """A file, a non-empty folder and an empty folder inside tmp_path."""
    (tmp_path / "afile").write_text("keep me\n")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "old.txt").write_text("old\n")
    (tmp_path / "x.msh").mkdir()
    return tmp_path


BAD_TARGETS = [
    (["--out", "afile/sub"], "is not a folder (it is a file)"),
    (["--json", "afile/r.json"], "is not a folder (it is a file)"),
    (["--out", "afile"], "is an existing file"),
    (["--out", "full"], "is not empty; add --overwrite"),
    (["--json", "full"], "is a folder; give a file path"),
    (["--out", "new", "--json", "new/r.json"], "lies inside --out"),
]


@pytest.mark.parametrize("args, message", BAD_TARGETS)
def test_bad_output_target_refused_before_computing(
    cli, listing, place, monkeypatch, args, message
):
    monkeypatch.chdir(place)
    before = listing(place)
    err = cli(*PATCH, *args)
    assert message in err
    assert listing(place) == before  # nothing created, nothing left half-written
    assert (place / "afile").read_text() == "keep me\n"


@pytest.mark.parametrize("target", ["/dev/null/r.json", "/dev/null"])
def test_json_on_a_device_refused(cli, target):
    err = cli(*PATCH, "--json", target)
    assert "device" in err


def test_mesh_output_targets(cli, listing, place, monkeypatch):
    monkeypatch.chdir(place)
    before = listing(place)
    assert "is a folder" in cli("mesh", "patch5", "-o", "x.msh")
    assert "is not a folder (it is a file)" in cli("mesh", "patch5", "-o", "afile/p.msh")
    assert "must end in .msh" in cli("mesh", "patch5", "-o", "full")
    assert listing(place) == before
    out = cli("mesh", "patch5", "-o", "sub/p.msh", status=0)
    assert f"wrote {place / 'sub' / 'p.msh'}" in out  # the path written is the path reported
    assert listing(place / "sub") == ["p.msh"]


def test_json_failure_leaves_no_committed_folder(cli, listing, tmp_path, monkeypatch):
    # before: --out was moved into place, then the JSON failed -> a folder and exit 1
    import dolfinx_meshfree.io.output as output

    def boom(path, obj):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(output, "write_json_to", boom)
    err = cli(*PATCH, "--out", tmp_path / "res", "--json", tmp_path / "r.json", status=1)
    assert "No space left on device" in err and "nothing was committed" in err
    assert listing(tmp_path) == []  # neither the folder, nor the JSON, nor staging/lock files


def test_overwrite_replaces_the_folder_and_rerun_is_refused(cli, listing, place):
    res = place / "res"
    cli(*PATCH, "--out", res, "--json", place / "r.json", status=0)
    first = listing(res)
    assert {"patch5_fem-p1.xdmf", "patch5_fem-p1.png"} <= set(first)
    assert "is not empty" in cli(*PATCH, "--out", res)  # a repeated run does not mix files
    assert listing(res) == first
    (res / "stray.txt").write_text("x")
    cli(*PATCH, "--out", res, "--overwrite", status=0)
    assert listing(res) == first  # replaced as a whole, the stray file is gone
    assert not [p for p in os.listdir(place) if p.startswith(".")]  # no staging/lock left


def test_concurrent_run_into_one_folder_refused(cli, listing, tmp_path):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:  # a live run holds the lock of tmp/res
        (tmp_path / ".res.dolfinx-meshfree.lock").write_text(str(sleeper.pid))
        err = cli(*PATCH, "--out", tmp_path / "res")
        assert f"being written by another run (pid {sleeper.pid})" in err
        assert listing(tmp_path) == [".res.dolfinx-meshfree.lock"]
    finally:
        sleeper.kill()
        sleeper.wait()
    cli(*PATCH, "--out", tmp_path / "res", status=0)  # the lock of a dead run is stale
    assert listing(tmp_path)[0] == "res" and not (tmp_path / ".res.dolfinx-meshfree.lock").exists()


def test_checkpoint_without_out_refused(cli, listing, tmp_path):
    err = cli("run", "infiernillo", "--set", "checkpoint=0.02", "--json", tmp_path / "r.json")
    assert "checkpoint=0.02" in err and "give --out DIR" in err
    assert listing(tmp_path) == []


def test_rejected_study_creates_no_folder(cli, listing, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert "unknown scene" in cli("study", "convergence", "nosuchscene")
    assert "unknown method" in cli("study", "cost", "patch36", "--methods", "rkpm,nosuch")
    assert listing(tmp_path) == []


@pytest.mark.parametrize("study", [
    ["study", "shapes", "--method", "rkpm"],
    ["study", "material", "triaxial-drained", "--law", "hooke", "--params", "p.toml"],
    ["study", "dam-modes"],
    ["study", "footing"],
    ["study", "infiernillo"],
    ["study", "convergence", "patch36"],
])
def test_study_out_on_a_file_refused_before_computing(cli, listing, place, monkeypatch, study):
    monkeypatch.chdir(place)
    (place / "p.toml").write_text("E = 1e6\nnu = 0.3\n")
    before = listing(place)
    assert "is an existing file" in cli(*study, "--out", "afile")
    assert "is not a folder (it is a file)" in cli(*study, "--out", "afile/sub")
    assert listing(place) == before
