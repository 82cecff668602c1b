"""A study's --out folder is written all-or-nothing (io/targets.py ``study_outputs``).

A study rewrites its own files in place and leaves other files of the folder alone; a study
that fails or is interrupted part-way (after some runs wrote their outputs) leaves the folder
exactly as it was.
"""

from __future__ import annotations

import pytest

from dolfinx_meshfree.io.targets import study_outputs


def _tree(folder):
    return {p.relative_to(folder).as_posix(): p.read_text() for p in folder.rglob("*")
            if p.is_file()}


@pytest.fixture
def previous(tmp_path):
    out = tmp_path / "study"
    (out / "run1").mkdir(parents=True)
    (out / "run1" / "old.csv").write_text("old run1")
    (out / "table.md").write_text("old table")
    (out / "notes.txt").write_text("the user's")
    return out


def test_success_replaces_the_study_files_and_keeps_the_others(previous):
    with study_outputs(previous) as out:
        assert out != previous and not any(out.iterdir())
        (out / "run1").mkdir()
        (out / "run1" / "new.csv").write_text("new run1")
        (out / "table.md").write_text("new table")
    assert _tree(previous) == {"run1/new.csv": "new run1", "table.md": "new table",
                               "notes.txt": "the user's"}
    assert [p.name for p in previous.parent.iterdir()] == ["study"]  # no staging, no lock


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_failure_part_way_leaves_the_folder_as_it_was(previous, exc):
    before = _tree(previous)
    with pytest.raises(exc), study_outputs(previous) as out:
        (out / "run1").mkdir()
        (out / "run1" / "new.csv").write_text("half")
        raise exc("run 2 failed")
    assert _tree(previous) == before
    assert [p.name for p in previous.parent.iterdir()] == ["study"]


def test_new_folder_is_created_only_on_success(tmp_path):
    target = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError), study_outputs(target) as out:
        (out / "x.csv").write_text("1")
        raise RuntimeError
    assert not (tmp_path / "a").exists()
    with study_outputs(target) as out:
        (out / "x.csv").write_text("1")
    assert (target / "x.csv").read_text() == "1"


def test_study_interrupted_after_a_run_writes_nothing(tmp_path, monkeypatch):
    """A real study interrupted after its run wrote outputs into the staging folder."""
    from dolfinx_meshfree.studies import dam_convergence

    calls = []

    def fake_run(scene, method, overrides, out):
        calls.append(out)
        out.mkdir(parents=True)
        (out / "histories_fem-q1.csv").write_text("t\n0\n")
        raise KeyboardInterrupt

    monkeypatch.setattr("dolfinx_meshfree.scenes.run_scene", fake_run)
    target = tmp_path / "conv"
    with pytest.raises(KeyboardInterrupt):
        dam_convergence.main(["--runs", "base,half-dt", "--out", str(target)])
    assert len(calls) == 1 and calls[0].is_relative_to(tmp_path) and not calls[0].exists()
    assert not target.exists() and list(tmp_path.iterdir()) == []
