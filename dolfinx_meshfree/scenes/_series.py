"""ParaView time series of the dynamic scenes (``--set output_interval=...``).

:func:`state_series` opens an ``io.output.TimeSeries`` in the run's (staged) ``--out``
folder and wraps the scene's ``record`` callback of ``solvers.dynamic.simulate``: every
accepted output state whose time reaches the next multiple of ``output_interval`` is written
with the fields

* ``u`` displacement [m] and ``v`` velocity [m/s], P1 vectors at the mesh vertices (meshfree:
  the post-processed u(x_I) = sum_J phi_J(x_I) d_J, as the final displacement field);
* ``p`` pore pressure [Pa], P1 scalar (coupled runs only);
* per cell (DG0, the weighted mean of the quadrature-point values): ``sigma_eff`` the
  effective Cauchy stress [Pa] (3 x 3 tensor, tension positive), ``p_eff`` = -tr(sigma')/3
  [Pa] (compression positive), ``q`` = sqrt(3/2 s:s) [Pa], and the law's plastic-state
  scalars (``materials.plastic.plastic_scalars``: Hujeux ``r_dev_max``, ``r_iso``,
  ``eps_v_p``; Drucker-Prager ``plastic_multiplier``, ``eps_p_eq``; elastic: none).

The key's spec is ``params.COMMON["output_interval"]``; ``output_interval = 0`` (the default)
writes nothing and leaves ``record`` as it is.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["state_fields", "state_series"]


def state_fields(state: Any, quad: Any, law: Any, n_cells: int, u_eval: Callable,
                 p_eval: Callable | None) -> tuple[dict, dict]:
    """(point fields, cell fields) of a ``solvers.dynamic.State`` (see the module docstring)."""
    from dolfinx_meshfree.io.output import cell_means
    from dolfinx_meshfree.materials.plastic import plastic_scalars

    point = {"u": u_eval(state.U), "v": u_eval(state.V)}
    if p_eval is not None and np.size(state.P):
        point["p"] = p_eval(state.P)
    sig = np.asarray(state.sigma)
    mean = np.trace(sig, axis1=1, axis2=2) / 3.0
    dev = sig - mean[:, None, None] * np.eye(3)
    q = np.sqrt(1.5 * np.einsum("qij,qij->q", dev, dev))
    cell = {"sigma_eff": cell_means(sig, quad.cell, quad.w, n_cells),
            "p_eff": cell_means(-mean, quad.cell, quad.w, n_cells),
            "q": cell_means(q, quad.cell, quad.w, n_cells)}
    for name, v in plastic_scalars(law, state.law_state, quad.size).items():
        cell[name] = cell_means(v, quad.cell, quad.w, n_cells)
    return point, cell


@contextlib.contextmanager
def state_series(out: Path | None, filename: str, tm: Any, space: Any, law: Any,
                 p_space: Any = None, interval: float = 0.0,
                 record: Callable | None = None) -> Iterator[Callable | None]:
    """Yield the ``record`` callback for ``simulate``, writing ``out/filename`` on the way.

    ``interval`` <= 0 or no ``out``: yields ``record`` unchanged and writes nothing. Else the
    wrapper writes the state when due (``TimeSeries.due``) and returns ``record``'s value
    (None without one). The file is closed when the block ends, also on failure.
    """
    if interval <= 0 or out is None:
        yield record
        return
    from dolfinx_meshfree.io.output import TimeSeries, nodal_evaluator

    with TimeSeries(Path(out) / filename, tm.mesh, interval) as series:
        u_eval = nodal_evaluator(space, series.V1)
        p_eval = nodal_evaluator(p_space, series.V1) if p_space is not None else None

        def wrapped(state: Any, s: Any) -> Any:
            if series.due(state.t):
                point, cell = state_fields(state, s.quad, law, series.n_cells, u_eval, p_eval)
                series.write(state.t, point, cell)
            return record(state, s) if record is not None else None

        yield wrapped
