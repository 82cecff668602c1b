"""Shared parts of the soil-column scenes (thesis §4.3.1): mesh, spaces, boundary data, output.

A plane-strain column [0, width] x [0, height] on a rigid base: ``bottom`` fixed, ``left`` and
``right`` on rollers (u_x = 0: the 1D oedometric column of the thesis in 2D), the surface
``top`` loaded by a total traction -P (compression). Any FE or meshfree space for u, and for
p (u-p scenes) the same or another (``p_method``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dolfinx_meshfree._host import MPI
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.solvers.boundary import Displacement, Traction
from dolfinx_meshfree.solvers.time_curves import Constant, Ramp

REQUIRED_GROUPS = ("domain", "bottom", "top", "left", "right")


def mesh(p, msh_path=None):
    """Structured column [0, width] x [0, height] with cells of size ``mesh_size``."""
    return build(
        builders.column, height=p.height, width=p.width, mesh_size=p.mesh_size, cell=p.cell,
        msh_path=msh_path,
    )


def spaces(tm: Any, method: str, settings: Any, p_method: str = "") -> tuple[Any, Any]:
    """Displacement space of ``method`` and pressure space of ``p_method`` (default: same).

    A mesh of more than one rank: a meshfree space is the rank's part, owned nodes + halo
    (``make_space(..., distributed=True)``, collective); FE spaces are distributed anyway.
    """
    su = space(tm, method, settings)
    if not p_method or p_method == method:
        return su, space(tm, method, settings)
    return su, space(tm, p_method, settings)


def space(tm: Any, method: str, settings: Any) -> Any:
    """The scalar space of ``method`` on the column's mesh (distributed on > 1 rank)."""
    from dolfinx_meshfree.spaces import make_space

    return make_space(method, tm.mesh, settings, distributed=tm.mesh.comm.size > 1)


def oedometric_supports() -> list[Displacement]:
    """Fixed base, rollers on both sides."""

    def zero(x, t):
        return np.zeros_like(x)

    return [
        Displacement("bottom", (0, 1), zero),
        Displacement("left", (0,), zero),
        Displacement("right", (0,), zero),
    ]


def surface_load(P: float, ramp: float = 0.0) -> Traction:
    """Total traction (0, -P f(t)) [Pa] on ``top``: a step (ramp = 0) or a ramp of ``ramp`` s."""
    curve = Constant(1.0) if ramp <= 0 else Ramp(t_end=ramp)

    def value(x, n, t):
        out = np.zeros_like(x)
        out[:, 1] = -P * curve(t)
        return out

    return Traction("top", value)


def nodes_at(space: Any, points: np.ndarray) -> np.ndarray:
    """Index of the node of ``space`` nearest to each point (n, d)."""
    X = space.node_coordinates()
    return np.argmin(np.linalg.norm(X[None, :, :] - points[:, None, :], axis=2), axis=1)


def quad_degree(params: Any, method: str, settings: Any) -> int:
    """The columns' quadrature degree (:func:`~dolfinx_meshfree.spaces.quadrature_degree`).

    ``quad_degree`` if > 0, else 2 x the u degree (meshfree: 2 x ``basis_order``).
    """
    from dolfinx_meshfree.spaces import quadrature_degree

    meshfree = 2 * settings.basis_order if settings is not None else 0  # FE: no settings
    return quadrature_degree(method, getattr(params, "quad_degree", 0), meshfree=meshfree)


def figure(out: Path | None):
    """A matplotlib (Agg) figure and axes, or (None, None) without an output directory."""
    if out is None:
        return None, None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Path(out).mkdir(parents=True, exist_ok=True)
    return plt.subplots(figsize=(6, 4))


def save(fig, out: Path, name: str) -> None:
    """Write ``fig`` to out/name and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(Path(out) / name, dpi=120)
    plt.close(fig)


# -- probes on a distributed mesh (one rank: the serial arrays unchanged) ----------------------


def _index_map(space: Any) -> Any:
    """The node index map of ``space`` (FE: its dofmap's; distributed meshfree: its own)."""
    V = getattr(space, "V", None)
    return V.dofmap.index_map if V is not None else getattr(space, "index_map", None)


def _n_owned(space: Any) -> int:
    """Nodes of ``space`` this rank owns (FE and distributed meshfree: the index map's)."""
    im = _index_map(space)
    return space.n if im is None else im.size_local


def probe_nodes(space: Any, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The node nearest to each point: (local index, -1 on the other ranks; its coordinates).

    One rank: :func:`nodes_at` and the nodes' coordinates. More ranks: the nearest owned
    node of every rank, the closest one (ties: the lowest rank) kept by its owner; every
    rank gets the coordinates. The value there is the owner's row of ``nodal_matrix``
    (meshfree: u(x_I) = sum_J phi_J(x_I) d_J over the owned + halo nodes, exact at an owned
    node), summed over the ranks after the run (:func:`sum_ranks`).
    """
    X = space.node_coordinates()
    im = _index_map(space)
    comm = None if im is None else im.comm
    if comm is None or comm.size == 1:
        idx = nodes_at(space, points)
        return idx, X[idx]
    own = X[: _n_owned(space)]
    dist = np.linalg.norm(own[None, :, :] - points[:, None, :], axis=2)
    best = dist.argmin(axis=1) if len(own) else np.zeros(len(points), dtype=int)
    mine = dist[np.arange(len(points)), best] if len(own) else np.full(len(points), np.inf)
    winner = np.asarray(comm.allgather(mine)).argmin(axis=0)  # the first minimum: lowest rank
    idx = np.where(winner == comm.rank, best, -1)
    coords = np.where((idx >= 0)[:, None], own[best] if len(own) else 0.0, 0.0)
    return idx, comm.allreduce(coords, op=MPI.SUM)


def owned_nodes(space: Any, mask: np.ndarray) -> np.ndarray:
    """Indices of the nodes where ``mask`` holds among those this rank owns."""
    return np.flatnonzero(mask[: _n_owned(space)])


def take(values: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """values[idx], zero where idx = -1 (a probe another rank owns)."""
    return np.where(idx >= 0, values[idx], 0.0)


def sum_ranks(values: np.ndarray, comm: Any) -> np.ndarray:
    """Sum over the ranks of probe histories with zeros off the owner (one rank: as is)."""
    if comm.size == 1:
        return values
    return comm.allreduce(np.ascontiguousarray(values, dtype=float), op=MPI.SUM)


def gather_columns(y: np.ndarray, hist: np.ndarray, comm: Any) -> tuple[np.ndarray, np.ndarray]:
    """Every rank's line nodes (heights y, histories (nt, n)), from the top down.

    One rank: as is (the caller sorted them).
    """
    if comm.size == 1:
        return y, hist
    parts = comm.allgather((np.asarray(y), np.asarray(hist).reshape(len(hist), -1)))
    ys = np.concatenate([a for a, _ in parts])
    hs = np.concatenate([b for _, b in parts], axis=1)
    order = np.argsort(-ys, kind="stable")
    return ys[order], hs[:, order]


def global_count(space: Any) -> int:
    """Nodes of ``space`` over all ranks."""
    im = _index_map(space)
    return space.n if im is None else im.size_global
