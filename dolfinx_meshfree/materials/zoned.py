"""A zoned law: one constitutive law per material zone, dispatched point by point.

The driver (:mod:`dolfinx_meshfree.solvers.dynamic`) takes one law with the standard pointwise
interface (:mod:`dolfinx_meshfree.materials.hooke`):

``law.initial_state(sigma0) -> state`` and
``law.update(sigma_n, state_n, d_eps) -> (sigma, tangent, new_state)``.

:class:`Zoned` has that interface and holds a law per zone plus the zone of every quadrature
point (``zone_of_point (nq,)``). Each zone's law sees only its points (a handful of zones: the
loop is over zones, never over points). The state is a flat dict ``{"<zone>/<key>": (n_z, ...)}``
of every zone's own state arrays, so it can be saved to an ``.npz`` checkpoint as it is.

No ``C`` attribute is exposed: the zones have different elastic tensors, and
:func:`~dolfinx_meshfree.physics.stress_update.update_stress` then takes the identity for the
start-stress sensitivity of the objective rates (exact in elastic steps; see its docstring).
Nitsche boundary terms need ``C``: use interpolating spaces (strong conditions) with this law.

An empty ``state_n`` (what the driver passes when it builds the Rayleigh matrix from the tangent
at the initial stress) means "each zone's ``initial_state`` at ``sigma_n``"; any other missing
key is an error of the law itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError

__all__ = ["Zoned"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Zoned:
    """Per-zone laws with the pointwise law interface.

    Attributes:
        laws: Zone name -> law (``update``, ``initial_state``), in zone-index order.
        zone_of_point: Index (into ``laws``) of the zone of each quadrature point, (nq,).
    """

    laws: Mapping[str, Any]
    zone_of_point: npt.NDArray[np.int64]

    def __post_init__(self) -> None:
        z = np.asarray(self.zone_of_point)
        if z.ndim != 1 or (z.size and (z.min() < 0 or z.max() >= len(self.laws))):
            raise InputError(
                f"Zoned: zone_of_point must be a (nq,) array of indices in [0, {len(self.laws)}); "
                "list a law for every zone of the mesh"
            )

    @property
    def names(self) -> tuple[str, ...]:
        """Zone names in index order."""
        return tuple(self.laws)

    def points(self, z: int) -> npt.NDArray[np.int64]:
        """Quadrature points of zone ``z``."""
        return np.flatnonzero(self.zone_of_point == z)

    def begin_step(self) -> None:
        """Forward the driver's start of a global step to the zones' laws that have it."""
        for law in self.laws.values():
            method = getattr(law, "begin_step", None)
            if method is not None:
                method()

    def freeze_step(self, frozen: bool) -> None:
        """Forward the driver's freeze / decide switch to the zones' laws that have it."""
        for law in self.laws.values():
            method = getattr(law, "freeze_step", None)
            if method is not None:
                method(frozen)

    def check_step(self, state: dict[str, Array]) -> dict[str, int]:
        """The zones' ``check_step`` on their parts of ``state``; counts summed over zones."""
        total: dict[str, int] = {}
        for name, law in self.laws.items():
            method = getattr(law, "check_step", None)
            if method is None:
                continue
            prefix = f"{name}/"
            part = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
            for key, n in method(part).items():
                total[key] = total.get(key, 0) + n
        return total

    def step_stats(self) -> dict[str, Any]:
        """The zones' ``step_stats`` (per-update decision counts of the open step), summed.

        Every update of the zoned law updates every zone, so the zones' rows align; the
        counts are summed over zones, the ``replay`` column is the largest.
        """
        columns, rows = None, None
        for law in self.laws.values():
            method = getattr(law, "step_stats", None)
            part = method() if method is not None else {}
            if not part:
                continue
            r = np.asarray(part["updates"], dtype=np.int64)
            if rows is None:
                columns, rows = part["columns"], r
            elif r.shape == rows.shape:
                rows = rows + r
                rows[:, 0] = np.maximum(rows[:, 0] - r[:, 0], r[:, 0])
        return {} if rows is None else {"columns": columns, "updates": rows.tolist()}

    def initial_state(self, sigma0: Array) -> dict[str, Array]:
        """Each zone's ``initial_state`` on its points, keys prefixed by the zone name."""
        sigma0 = np.asarray(sigma0, dtype=np.float64)
        self._check(len(sigma0))
        out: dict[str, Array] = {}
        for z, (name, law) in enumerate(self.laws.items()):  # zones: a small fixed axis
            st = law.initial_state(sigma0[self.points(z)])
            out.update({f"{name}/{k}": v for k, v in st.items()})
        return out

    def update(
        self, sigma_n: Array, state_n: dict[str, Array], d_eps: Array
    ) -> tuple[Array, Array, dict[str, Array]]:
        """Update every zone on its points; returns (sigma, tangent, state) over all points."""
        nq = len(sigma_n)
        self._check(nq)
        sigma = np.empty((nq, 3, 3))
        tangent = np.empty((nq, 3, 3, 3, 3))
        new: dict[str, Array] = {}
        for z, (name, law) in enumerate(self.laws.items()):
            idx = self.points(z)
            prefix = f"{name}/"
            st = {k[len(prefix):]: v for k, v in state_n.items() if k.startswith(prefix)}
            if not state_n:  # the driver's Rayleigh K_0 passes {}: the zone's initial state
                st = law.initial_state(sigma_n[idx])
            s, t, st_new = law.update(sigma_n[idx], st, d_eps[idx])
            sigma[idx] = s
            tangent[idx] = t
            new.update({prefix + k: v for k, v in st_new.items()})
        return sigma, tangent, new

    def update_with_start_sensitivity(
        self, sigma_n: Array, state_n: dict[str, Array], d_eps: Array
    ) -> tuple[Array, Array, dict[str, Array], Array | None]:
        """As :meth:`update`, plus S = d sigma / d sigma_n per point (or None).

        None when no zone's law gives one (the stress update then uses its own rule, as for
        :meth:`update`: explicit runs are unchanged); else each zone's: the law's own S,
        T : C^-1 for a law with a constant ``C``, or the identity (the rules of
        ``physics/stress_update.py``).
        """
        if not any(hasattr(law, "update_with_start_sensitivity") for law in self.laws.values()):
            return (*self.update(sigma_n, state_n, d_eps), None)
        nq = len(sigma_n)
        self._check(nq)
        sigma = np.empty((nq, 3, 3))
        tangent = np.empty((nq, 3, 3, 3, 3))
        parts = []
        new: dict[str, Array] = {}
        for z, (name, law) in enumerate(self.laws.items()):
            idx = self.points(z)
            prefix = f"{name}/"
            st = {k[len(prefix):]: v for k, v in state_n.items() if k.startswith(prefix)}
            if not state_n:
                st = law.initial_state(sigma_n[idx])
            method = getattr(law, "update_with_start_sensitivity", None)
            if method is not None:
                s, t, st_new, sz = method(sigma_n[idx], st, d_eps[idx])
            else:
                (s, t, st_new), sz = law.update(sigma_n[idx], st, d_eps[idx]), None
            sigma[idx] = s
            tangent[idx] = t
            parts.append((law, idx, sz))
            new.update({prefix + k: v for k, v in st_new.items()})
        if all(sz is None for _, _, sz in parts):
            return sigma, tangent, new, None
        S = np.empty((nq, 3, 3, 3, 3))
        for law, idx, sz in parts:
            S[idx] = _fallback_sensitivity(law, tangent[idx]) if sz is None else sz
        return sigma, tangent, new, S

    def _check(self, nq: int) -> None:
        if nq != len(self.zone_of_point):
            raise InputError(
                f"Zoned law built for {len(self.zone_of_point)} points got {nq}; build it on the "
                "quadrature of the run (same quad_degree)"
            )


def _fallback_sensitivity(law: Any, T: Array) -> Array:
    """The d sigma / d sigma_start of a zone whose law gives none: T : C^-1, else identity.

    C^-1: pseudo-inverse of the law's constant elastic ``C`` (it acts on symmetric tensors).
    """
    C = getattr(law, "C", None)
    if C is None:
        eye = np.eye(9).reshape(3, 3, 3, 3)
        return np.broadcast_to(eye, T.shape[:1] + (3, 3, 3, 3))
    Cinv = np.linalg.pinv(np.asarray(C, dtype=np.float64).reshape(9, 9)).reshape(3, 3, 3, 3)
    return np.einsum("qijab,abkl->qijkl", np.broadcast_to(T, T.shape), Cinv)
