"""Named scalar views of a law's plastic state at the points, for output fields.

Outside ``materials/`` the packed state layouts stay hidden: :func:`plastic_scalars` gives
per-point scalars with stable names that a writer (ParaView time series,
``io.output.TimeSeries``) can store as they are:

* Hujeux (docs/hujeux.md): ``r_dev_max``, the largest monotonic deviatoric radius
  max(r_1, r_2, r_3) (the mobilised shear, 1 at failure), ``r_iso`` the isotropic radius r_4,
  and ``eps_v_p`` the volumetric plastic strain (p_c = p_c0 exp(-beta eps_v^p));
* Drucker-Prager: ``plastic_multiplier`` (the accumulated multiplier gamma) and
  ``eps_p_eq`` = sqrt(2/3 eps^p : eps^p), the equivalent plastic strain;
* Hooke: nothing.

A zoned law (``Zoned``) gives the union of its zones' names over all points; a point whose
zone's law has no such variable gets 0 (an elastic zone has no plastic state).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.materials.hujeux import hujeux_radii

__all__ = ["plastic_scalars"]

Array = npt.NDArray[np.float64]


def plastic_scalars(law: Any, state: dict[str, Array], nq: int) -> dict[str, Array]:
    """Per-point plastic-state scalars (nq,) of ``law`` in ``state`` (see the module docstring)."""
    from dolfinx_meshfree.materials.zoned import Zoned

    if isinstance(law, Zoned):
        out: dict[str, Array] = {}
        for z, (name, sub) in enumerate(law.laws.items()):  # zones: a small fixed axis
            idx = law.points(z)
            prefix = f"{name}/"
            st = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
            for key, v in plastic_scalars(sub, st, idx.size).items():
                out.setdefault(key, np.zeros(nq))[idx] = v
        return out
    if "hujeux" in state:
        views = hujeux_radii(state)
        r = views["r"]
        return {"r_dev_max": r[:, :3].max(axis=1), "r_iso": r[:, 3].copy(),
                "eps_v_p": np.asarray(views["eps_v_p"], dtype=float).copy()}
    if "gamma" in state and "eps_p" in state:
        e = np.asarray(state["eps_p"])
        return {"plastic_multiplier": np.asarray(state["gamma"], dtype=float).copy(),
                "eps_p_eq": np.sqrt(2.0 / 3.0 * np.einsum("qij,qij->q", e, e))}
    return {}
