"""Load multipliers as functions of time: constant, ramp, tabulated (piecewise linear)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["Constant", "Ramp", "Tabulated"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Constant:
    """f(t) = value for all t."""

    value: float = 1.0

    def __call__(self, t: float | Array) -> float | Array:
        """Evaluate at time(s) t [s]."""
        return np.full(np.shape(t), self.value) if np.ndim(t) else self.value


@dataclass(frozen=True)
class Ramp:
    """0 before t_start, linear to ``value`` at t_end, then held at ``value``."""

    t_end: float
    value: float = 1.0
    t_start: float = 0.0

    def __post_init__(self) -> None:
        if not self.t_end > self.t_start:
            raise ValueError(f"Ramp: need t_end > t_start, got {self.t_start}, {self.t_end}.")

    def __call__(self, t: float | Array) -> float | Array:
        """Evaluate at time(s) t [s]."""
        s = (np.asarray(t, dtype=np.float64) - self.t_start) / (self.t_end - self.t_start)
        s = np.clip(s, 0.0, 1.0)
        return self.value * (s if np.ndim(t) else float(s))


@dataclass(frozen=True)
class Tabulated:
    """Piecewise-linear curve through (times[i], values[i]), held constant outside the table.

    Attributes:
        times: Strictly increasing sample times [s].
        values: Values at those times (same length).
    """

    times: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=np.float64)
        if t.ndim != 1 or t.size < 1 or t.size != len(self.values):
            raise ValueError(
                f"Tabulated: times and values must be 1D of equal length >= 1, got "
                f"{np.shape(self.times)} and {np.shape(self.values)}."
            )
        if np.any(np.diff(t) <= 0):
            raise ValueError("Tabulated: times must be strictly increasing.")
        object.__setattr__(self, "times", tuple(float(x) for x in t))
        object.__setattr__(self, "values", tuple(float(x) for x in self.values))

    def __call__(self, t: float | Array) -> float | Array:
        """Evaluate at time(s) t [s]."""
        v = np.interp(t, self.times, self.values)
        return v if np.ndim(t) else float(v)
