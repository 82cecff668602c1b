"""SIGINT / SIGTERM end a run cleanly: "interrupted", 130 / 143, no traceback, nothing left.

Issue 14, class 7. The run is a real subprocess; the signal is sent once its staging folder
exists (inputs checked, computing), so it lands in meshing, numba shape functions, assembly
or the time loop, whichever is running.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("sig, status, method, delay", [
    (signal.SIGINT, 130, "rkpm", 0.0),
    (signal.SIGTERM, 143, "fem-q1", 1.0),
])
def test_signal_ends_run_cleanly(tmp_path, sig, status, method, delay):
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    argv = [sys.executable, "-m", "dolfinx_meshfree", "run", "column-dynamic", "--method",
            method, "--set", "t_end=50", "--out", str(tmp_path / "res"), "--json",
            str(tmp_path / "r.json")]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 60
        while not any(p.name.startswith(".dolfinx-meshfree-staging") for p in tmp_path.iterdir()):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(delay)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == status, err
    assert "Traceback" not in err and "PETSC ERROR" not in err
    assert err.strip().splitlines()[-1].endswith(f"interrupted ({sig.name}); no result written")
    assert list(tmp_path.iterdir()) == []  # no result, no staging folder, no lock, no temp JSON


def test_signal_inside_a_finalizer_is_raised_at_the_next_check():
    """A signal landing in a weakref finalizer would be printed as "Exception ignored" with a
    traceback and lost; the handler records it there and check() raises it afterwards."""
    import sys as _sys
    import weakref

    from dolfinx_meshfree import interrupt

    class Owner:
        pass

    raised = []

    def finalizer():
        try:
            interrupt._handler(signal.SIGINT, _sys._getframe())
        except interrupt.Interrupted:
            raised.append(True)

    interrupt.install()
    try:
        obj = Owner()
        weakref.finalize(obj, finalizer)
        del obj
        assert raised == [] and interrupt.received() == signal.SIGINT
        with pytest.raises(interrupt.Interrupted):
            interrupt.check()
        with pytest.raises(interrupt.Interrupted):  # outside a finalizer it raises at once
            interrupt.restore()
            interrupt.install()
            interrupt._handler(signal.SIGINT, _sys._getframe())
    finally:
        interrupt.restore()
