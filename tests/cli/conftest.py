"""Helpers of the CLI reliability tests: run the CLI in-process, check one clean message."""

from __future__ import annotations

import pytest

from dolfinx_meshfree.cli import main


def _listing(path):
    """Every entry under ``path`` (names relative to it), hidden ones included."""
    return sorted(p.relative_to(path).as_posix() for p in path.rglob("*"))


@pytest.fixture
def listing():
    """``listing(path)``: every entry under ``path``, hidden ones included."""
    return _listing


@pytest.fixture
def cli(capsys):
    """``cli(*argv, status=2)`` -> stderr; asserts the exit status and one clean message."""

    def run(*argv, status=2):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        assert code == status, (code, out, err)
        assert "Traceback" not in err
        if status != 0:
            lines = [ln for ln in err.splitlines() if ln.strip()]
            assert len(lines) == 1, err  # one message, no warning noise or traceback
            assert lines[0].startswith("dolfinx-meshfree: ")
        return err if status else out

    return run
