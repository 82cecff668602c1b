"""Exceptions that the CLI turns into one clear message and exit status 2."""

from __future__ import annotations

__all__ = ["InputError", "MeshfreeError", "NewtonDivergence", "SingularMomentError"]


class InputError(ValueError):
    """Bad user input: unknown name, malformed value, missing file or physical group.

    The message names the offending value, where it came from, and how to fix it.
    """


class MeshfreeError(RuntimeError):
    """A meshfree approximation cannot be built at some evaluation points."""


class SingularMomentError(MeshfreeError):
    """A moment (or interpolation) matrix is singular or near-singular at some points."""


class NewtonDivergence(RuntimeError):
    """Newton iterations failed to converge even after the allowed step halvings."""
