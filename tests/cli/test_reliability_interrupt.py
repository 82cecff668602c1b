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


def test_signal_inside_a_ctypes_callback_is_silent_and_raised_at_the_next_check(capfd):
    """CI failure of 2026-12-17: SIGTERM landed while numba's JIT was inside llvmlite's ctypes
    callback; Python printed the Interrupted as "Exception ignored ... Traceback". The hook
    drops it silently, and check() (once per time step) raises it where it can propagate."""
    import ctypes
    import os

    from dolfinx_meshfree import interrupt

    @ctypes.CFUNCTYPE(None)
    def callback():
        os.kill(os.getpid(), signal.SIGTERM)  # the handler runs here, inside the callback
        for _ in range(100):  # bytecode for the pending signal to be handled at
            pass

    other = RuntimeError("not an interruption")

    def unrelated():  # the previous hook still sees every other unraisable exception
        import sys as _sys
        _sys.unraisablehook(type("Args", (), {"exc_type": RuntimeError, "exc_value": other,
                                              "exc_traceback": None, "err_msg": None,
                                              "object": None})())

    seen = []

    def record(args):
        seen.append(args)

    import sys as _sys
    previous = _sys.unraisablehook
    _sys.unraisablehook = record
    interrupt.install()
    try:
        callback()
        assert interrupt.received() == signal.SIGTERM
        unrelated()
        with pytest.raises(interrupt.Interrupted):
            interrupt.check()
    finally:
        interrupt.restore()
        assert _sys.unraisablehook is record  # restore() puts the previous hook back
        _sys.unraisablehook = previous
    assert [a.exc_value for a in seen] == [other]
    assert "Traceback" not in capfd.readouterr().err
