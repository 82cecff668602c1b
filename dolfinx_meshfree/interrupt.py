"""SIGINT / SIGTERM: stop cleanly between steps, with no traceback and no partial result.

:func:`install` replaces the default handlers by one that records the signal and raises
:class:`Interrupted` at the next Python bytecode (numba kernels do not check signals: the
exception surfaces when the kernel returns, sometimes wrapped by the runtime in a
``SystemError``; :func:`received` tells the CLI that it was an interruption). The CLI then
discards the staged outputs and exits with 128 + the signal number (130 for Ctrl-C, 143 for
SIGTERM).

Python cannot propagate an exception raised inside a finalizer or a ctypes callback (numba's
JIT calls back into Python through llvmlite); it hands it to :data:`sys.unraisablehook`, which
prints "Exception ignored in ..." with a traceback. :func:`install` puts in a hook that drops
an :class:`Interrupted` silently: the signal stays recorded and :func:`check`, called by the
time loops once per step, raises it at a point where it can propagate.
"""

from __future__ import annotations

import signal
import sys
from typing import Any

__all__ = ["Interrupted", "check", "exit_status", "install", "received", "restore"]

_received: list[int] = []
_previous: dict[int, Any] = {}
_previous_hook: list[Any] = []


class Interrupted(BaseException):
    """Raised in the main thread when SIGINT or SIGTERM arrives.

    A BaseException, like KeyboardInterrupt, so that ``except Exception`` blocks in the
    solvers do not swallow it.
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _in_finalizer(frame: Any) -> bool:
    """Whether ``frame`` runs inside a finalizer (``weakref.finalize``, ``__del__``).

    Python prints an exception raised there as "Exception ignored in ..." with a traceback
    and drops it; the signal stays recorded and :func:`check` raises it at the next step.
    """
    while frame is not None:
        code = frame.f_code
        if code.co_name == "__del__" or (
            code.co_name == "__call__" and code.co_filename.endswith("weakref.py")
        ):
            return True
        frame = frame.f_back
    return False


def _handler(signum: int, frame: Any) -> None:
    first = not _received
    _received.append(signum)
    if first and not _in_finalizer(frame):  # raise once; later signals are only recorded
        raise Interrupted(signum)


def _unraisable(args: Any) -> None:
    """Drop an unraisable :class:`Interrupted` silently (``sys.unraisablehook``).

    The signal stays recorded for :func:`check`; anything else goes to the previous hook.
    """
    if args.exc_type is not None and issubclass(args.exc_type, Interrupted):
        return
    _previous_hook[0](args)


def install() -> None:
    """Install the handler for SIGINT and SIGTERM (main thread only) and the quiet hook."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        old = signal.signal(sig, _handler)
        _previous.setdefault(sig, old)
    if not _previous_hook:
        _previous_hook.append(sys.unraisablehook)
        sys.unraisablehook = _unraisable


def restore() -> None:
    """Put back the handlers and the unraisable hook that :func:`install` replaced."""
    for sig, old in _previous.items():
        signal.signal(sig, old)
    _previous.clear()
    _received.clear()
    if _previous_hook:
        sys.unraisablehook = _previous_hook.pop()


def received() -> int | None:
    """The first signal received since :func:`install`, or None."""
    return _received[0] if _received else None


def check() -> None:
    """Raise :class:`Interrupted` if a signal arrived (call between phases and steps)."""
    if _received:
        raise Interrupted(_received[0])


def exit_status(signum: int) -> int:
    """Shell convention: 128 + signal number (SIGINT 130, SIGTERM 143)."""
    return 128 + int(signum)
