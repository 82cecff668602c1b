"""Each demo runs as a subprocess on a small setting (dolfinx's python/demo/test.py idea)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

DEMOS = Path(__file__).resolve().parent.parent / "demos"


@pytest.mark.parametrize(
    "script, args, expect",
    [
        ("demo_main.py", [], "convergence.png"),
        ("demo_infiernillo.py", ["--duration", "0.1"], "spectra.png"),
    ],
)
def test_demo_runs(tmp_path, script, args, expect):
    proc = subprocess.run(
        [sys.executable, str(DEMOS / script), str(tmp_path), *args],
        capture_output=True, text=True, timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert expect in proc.stdout
    assert any(tmp_path.rglob(expect))
