"""Halo of a distributed node cloud: the other ranks' nodes whose support reaches our points.

The first brick of the distributed meshfree path (docs/parallel.md, "Next step"); no run uses
it yet. Each rank owns some nodes (coordinates and support radii) and has evaluation points
(the quadrature points of its owned cells). A meshfree shape function at a point needs every
node whose support contains it, wherever that node is owned. The halo is found by
bounding-box exchange, not by gathering the cloud:

1. every rank's points have a bounding box; the boxes (2 d numbers per rank) are
   all-gathered;
2. each rank sends to rank r the owned nodes I with dist(x_I, box_r) < rho_I (its own radius,
   so variable supports are exact) -- a superset of what r needs, only to ranks whose box
   some support reaches;
3. the receiver keeps the nodes whose support contains at least one of its points (k-d tree).

The owned nodes plus the halo, numbered by :func:`halo_index_map` (owned first, then the
halo as ghosts), give the local numbering that :mod:`dolfinx_meshfree.distributed` assembles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from dolfinx_meshfree._host import MPI

__all__ = ["Halo", "box_distance", "halo_index_map", "support_halo"]

Array = npt.NDArray[np.float64]

#: MPI tag of the owners' discovery of their ghosting ranks (dolfinx's NBX consensus).
_INDEX_MAP_TAG = 1313


@dataclass(frozen=True)
class Halo:
    """Nodes owned by other ranks whose support reaches this rank's points.

    Attributes:
        x: Coordinates, shape (nh, d).
        radius: Support radii, shape (nh,).
        global_index: Global node numbers (owners' offsets + their local numbers), (nh,).
        owner: Owning rank of each node, (nh,), int32.
    """

    x: Array
    radius: Array
    global_index: npt.NDArray[np.int64]
    owner: npt.NDArray[np.int32]


def box_distance(x: Array, lo: Array, hi: Array) -> Array:
    """Euclidean distance of points x (n, d) to the box [lo, hi] (d,); 0 inside; inf if empty."""
    if np.any(lo > hi):
        return np.full(len(x), np.inf)
    gap = np.maximum(np.maximum(lo - x, x - hi), 0.0)
    return np.linalg.norm(gap, axis=1)


def support_halo(comm: MPI.Comm, x: Array, radius: Array, points: Array) -> Halo:
    """The halo of this rank's ``points`` among the other ranks' owned nodes (module docstring).

    Args:
        comm: The communicator (collective).
        x: This rank's owned nodes, shape (n, d).
        radius: Their support radii, shape (n,).
        points: This rank's evaluation points, shape (nq, d).

    Returns:
        The halo, sorted by global node number.
    """
    x = np.asarray(x, dtype=float)
    radius = np.asarray(radius, dtype=float)
    points = np.asarray(points, dtype=float)
    d = x.shape[1]
    offset = comm.exscan(len(x)) or 0
    if len(points):
        box = np.stack([points.min(axis=0), points.max(axis=0)])
    else:
        box = np.stack([np.full(d, np.inf), np.full(d, -np.inf)])  # empty: reaches nothing
    boxes = comm.allgather(box)  # (size,) x (2, d): boxes only, never the cloud
    send = []
    for r, (lo, hi) in enumerate(boxes):  # ranks: a process axis, not a point loop
        if r == comm.rank:
            send.append(None)
            continue
        pick = np.flatnonzero(box_distance(x, lo, hi) < radius)
        send.append((x[pick], radius[pick], offset + pick) if pick.size else None)
    received = comm.alltoall(send)  # ranks out of reach get and send None
    parts = [(r, *msg) for r, msg in enumerate(received) if msg is not None]
    if not parts:
        return Halo(np.zeros((0, d)), np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int32))
    hx = np.concatenate([p[1] for p in parts])
    hr = np.concatenate([p[2] for p in parts])
    hg = np.concatenate([p[3] for p in parts]).astype(np.int64)
    ho = np.concatenate([np.full(len(p[1]), p[0], dtype=np.int32) for p in parts])
    # exact: keep the nodes whose support holds one of our points (strictly, as the windows
    # vanish at r = 1)
    tree = cKDTree(points)
    near = tree.query_ball_point(hx, np.nextafter(hr, 0.0), return_length=True)
    keep = np.flatnonzero(near > 0)
    order = keep[np.argsort(hg[keep], kind="stable")]
    return Halo(hx[order], hr[order], hg[order], ho[order])


def halo_index_map(comm: MPI.Comm, n_owned: int, halo: Halo) -> Any:
    """The IndexMap of the owned nodes and the halo as ghosts (the numbering of DofLayout)."""
    from dolfinx_meshfree._host import dolfinx

    return dolfinx.common.IndexMap(
        comm, n_owned, halo.global_index.astype(np.int64), halo.owner.astype(np.int32),
        _INDEX_MAP_TAG,
    )
