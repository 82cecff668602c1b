"""Halo of a distributed node cloud: the other ranks' nodes whose support reaches our points.

The halo of the distributed meshfree path (docs/parallel.md;
:func:`dolfinx_meshfree.spaces.meshfree_space.distributed_meshfree_space`). Each rank owns
some nodes (coordinates and support radii) and has evaluation points (the quadrature points of
its owned cells). A meshfree shape function at a point needs every node whose support
contains it, wherever that node is owned. The halo is found by bounding-box exchange, not by
gathering the cloud:

1. every rank's points (or cells) have a bounding box; the boxes (2 d numbers per rank) are
   all-gathered;
2. each rank sends to rank r the owned nodes I with dist(x_I, box_r) < rho_I (its own radius,
   so variable supports are exact) -- a superset of what r needs, only to ranks whose box
   some support reaches;
3. the receiver keeps the nodes whose support contains at least one of its points
   (:func:`support_halo`, k-d tree) or reaches one of its cells (:func:`cell_halo`, the one
   the runs use: every point of an owned cell is then covered, whatever the quadrature).

The support radii themselves need the k-th nearest node of the whole cloud (thesis (1.23));
:func:`node_spacing` finds it by the same exchange, padded by a local upper bound.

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

__all__ = [
    "Halo", "box_distance", "cell_halo", "halo_index_map", "node_spacing", "polygon_distance",
    "support_halo",
]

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


def _box(points: Array, d: int) -> Array:
    """Bounding box (2, d) of ``points``; an empty set gives an inverted box (reaches nothing)."""
    if len(points):
        return np.stack([points.min(axis=0), points.max(axis=0)])
    return np.stack([np.full(d, np.inf), np.full(d, -np.inf)])


def _exchange(
    comm: MPI.Comm, x: Array, radius: Array, box: Array, pad: float = 0.0
) -> tuple[Array, Array, npt.NDArray[np.int64], npt.NDArray[np.int32]]:
    """Send to every other rank r the owned nodes with dist(x_I, box_r) < radius_I + pad_r.

    Only the boxes (2 d numbers per rank) and the pads are all-gathered, never the cloud.

    Returns:
        The received nodes (coordinates, radii, global numbers, owners), not filtered.
    """
    d = x.shape[1]
    offset = comm.exscan(len(x)) or 0
    boxes = comm.allgather((box, float(pad)))
    send = []
    for r, (bx, pad_r) in enumerate(boxes):  # ranks: a process axis, not a point loop
        if r == comm.rank:
            send.append(None)
            continue
        pick = np.flatnonzero(box_distance(x, bx[0], bx[1]) < radius + pad_r)
        send.append((x[pick], radius[pick], offset + pick) if pick.size else None)
    received = comm.alltoall(send)  # ranks out of reach get and send None
    parts = [(r, *msg) for r, msg in enumerate(received) if msg is not None]
    if not parts:
        return np.zeros((0, d)), np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int32)
    hx = np.concatenate([p[1] for p in parts])
    hr = np.concatenate([p[2] for p in parts])
    hg = np.concatenate([p[3] for p in parts]).astype(np.int64)
    ho = np.concatenate([np.full(len(p[1]), p[0], dtype=np.int32) for p in parts])
    return hx, hr, hg, ho


def _sorted_halo(hx: Array, hr: Array, hg, ho, keep) -> Halo:
    order = keep[np.argsort(hg[keep], kind="stable")]
    return Halo(hx[order], hr[order], hg[order], ho[order])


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
    hx, hr, hg, ho = _exchange(comm, x, radius, _box(points, x.shape[1]))
    if not len(hx):
        return _sorted_halo(hx, hr, hg, ho, np.zeros(0, np.int64))
    # exact: keep the nodes whose support holds one of our points (strictly, as the windows
    # vanish at r = 1)
    tree = cKDTree(points)
    near = tree.query_ball_point(hx, np.nextafter(hr, 0.0), return_length=True)
    return _sorted_halo(hx, hr, hg, ho, np.flatnonzero(near > 0))


def polygon_distance(x: Array, polygons: Array) -> Array:
    """Distance of points x (n, 2) to convex polygons (n, k, 2), vertices in cyclic order.

    Pairwise: point i against polygon i. Outside: the smallest distance to an edge; inside
    (on the same side of every edge): 0, whatever the orientation of the vertex order.
    """
    a = polygons
    b = np.roll(polygons, -1, axis=1)
    ab = b - a  # (n, k, 2)
    ax = x[:, None, :] - a
    t = np.clip(np.einsum("nki,nki->nk", ax, ab) / np.einsum("nki,nki->nk", ab, ab), 0.0, 1.0)
    edge = np.linalg.norm(ax - t[..., None] * ab, axis=2).min(axis=1)
    cross = ab[..., 0] * ax[..., 1] - ab[..., 1] * ax[..., 0]
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    return np.where(inside, 0.0, edge)


def cell_halo(comm: MPI.Comm, x: Array, radius: Array, cells: Array) -> Halo:
    """The other ranks' owned nodes whose support reaches one of this rank's cells.

    Every point of the cells (quadrature points of any degree, facet points, probes) then
    sees all its neighbours among owned + halo nodes, as in serial.

    Args:
        comm: The communicator (collective).
        x: This rank's owned nodes, shape (n, d).
        radius: Their support radii, shape (n,).
        cells: Vertex coordinates of this rank's owned cells, shape (nc, k, d); 2-D cells
            convex with their vertices in cyclic order (exact distance, :func:`polygon_distance`);
            3-D: the cell's circumscribing ball about its centroid (a superset: extra halo
            nodes no point sees cost memory, not accuracy).

    Returns:
        The halo, sorted by global node number.
    """
    x = np.asarray(x, dtype=float)
    radius = np.asarray(radius, dtype=float)
    cells = np.asarray(cells, dtype=float)
    d = x.shape[1]
    hx, hr, hg, ho = _exchange(comm, x, radius, _box(cells.reshape(-1, d), d))
    if not len(hx) or not len(cells):
        return _sorted_halo(hx, hr, hg, ho, np.zeros(0, np.int64))
    centre = cells.mean(axis=1)
    ball = np.linalg.norm(cells - centre[:, None, :], axis=2).max(axis=1)
    # candidate (node, cell) pairs: centres within the largest radius + cell ball (superset)
    pairs = cKDTree(hx).sparse_distance_matrix(
        cKDTree(centre), float(hr.max() + ball.max()), output_type="ndarray"
    )
    node, cell = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    near = pairs["v"] < hr[node] + ball[cell]
    node, cell = node[near], cell[near]
    if d == 2:
        gap = polygon_distance(hx[node], cells[cell])
    else:
        gap = np.maximum(np.linalg.norm(hx[node] - centre[cell], axis=1) - ball[cell], 0.0)
    hit = np.zeros(len(hx), bool)
    hit[node[gap < hr[node]]] = True
    return _sorted_halo(hx, hr, hg, ho, np.flatnonzero(hit))


def node_spacing(comm: MPI.Comm, x: Array, k: int, known: Array | None = None) -> Array:
    """c_I, the distance of each owned node to its k-th nearest other node of the WHOLE cloud.

    The distributed twin of :func:`dolfinx_meshfree.meshfree.neighbors.node_spacing`
    (thesis (1.23)): the k-th nearest node among the locally known ones (owned, and ``known``:
    other ranks' nodes this rank already holds, e.g. the ghost vertices of its cells) bounds
    c_I from above; the other ranks send the nodes within that bound of this rank's box (the
    largest bound as the pad), so the k nearest nodes of every owned node are then local.

    Args:
        comm: The communicator (collective).
        x: This rank's owned nodes, shape (n, d).
        k: Which neighbour (1 = nearest other node).
        known: Other ranks' nodes (m, d), each once (a duplicate would shorten the bound),
            used for the bound only.

    Returns:
        c, shape (n,).
    """
    x = np.asarray(x, dtype=float)
    d = x.shape[1]
    total = comm.allreduce(len(x))
    if total < 2:
        from dolfinx_meshfree.errors import InputError

        raise InputError(f"need at least 2 nodes to size supports, got {total}")
    kk = min(k, total - 1)
    local = x if known is None or not len(known) else np.vstack([x, known])
    bound = np.full(len(x), np.inf)
    if len(x) and len(local) > kk:
        bound = cKDTree(local).query(x, k=kk + 1)[0].reshape(len(x), -1)[:, kk]
    pad = float(bound.max()) if len(x) else 0.0
    if not np.isfinite(pad):
        pad = np.inf
    hx, _, _, _ = _exchange(comm, x, np.zeros(len(x)), _box(x, d), pad)
    if not len(x):
        return np.zeros(0)
    cloud = np.vstack([x, hx])  # owned + other ranks' nodes (each once)
    return cKDTree(cloud).query(x, k=kk + 1)[0].reshape(len(x), -1)[:, kk]


def halo_index_map(comm: MPI.Comm, n_owned: int, halo: Halo) -> Any:
    """The IndexMap of the owned nodes and the halo as ghosts (the numbering of DofLayout)."""
    from dolfinx_meshfree._host import dolfinx

    return dolfinx.common.IndexMap(
        comm, n_owned, halo.global_index.astype(np.int64), halo.owner.astype(np.int32),
        _INDEX_MAP_TAG,
    )
