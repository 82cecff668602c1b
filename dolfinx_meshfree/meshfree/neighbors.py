"""Support radii and neighbour search (thesis Ch. 1 section 1.2, Ch. 2 section 2.2.1).

The thesis finds neighbours with recursive "buckets" (Ch. 2 Tabl. 2.1): a binary space
partition of the domain into boxes of at most N_l nodes.  That structure is a k-d tree; we use
:class:`scipy.spatial.cKDTree`, which is the same idea in compiled code.

Neighbour lists are handed to the shape-function methods in *padded* form (:class:`Neighbors`):
row q lists the nodes whose support contains evaluation point q, padded with -1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from dolfinx_meshfree.errors import InputError

__all__ = [
    "Neighbors",
    "enlarge_to_cover",
    "find_neighbors",
    "node_spacing",
    "radius_classes",
    "support_radii",
]

#: A point at normalised distance r <= COVER_R of an enlarged support keeps a usable weight.
COVER_R = 0.9


@dataclass(frozen=True)
class Neighbors:
    """Padded neighbour lists of a batch of evaluation points.

    Attributes:
        index: Node indices, shape (nq, m), int64, -1 in padded slots.  Used slots come
            first in each row (in no particular order).
        mask: True in used slots, shape (nq, m), bool.
    """

    index: npt.NDArray[np.int64]
    mask: npt.NDArray[np.bool_]

    @property
    def count(self) -> npt.NDArray[np.int64]:
        """Number of neighbours of each point, shape (nq,)."""
        return np.count_nonzero(self.mask, axis=1).astype(np.int64)

    @property
    def safe_index(self) -> npt.NDArray[np.int64]:
        """``index`` with padded slots replaced by 0 (for gathers; mask the result)."""
        return np.where(self.mask, self.index, 0)


def node_spacing(
    nodes: npt.NDArray[np.float64], k: int, *, per_axis: bool = False
) -> npt.NDArray[np.float64]:
    """Node scale c_I: distance from node I to its k-th nearest other node, thesis (1.23).

    The thesis takes c_I as "the distance to the 2nd or 3rd nearest neighbour" (L1336).

    Args:
        nodes: Node coordinates, shape (N, d).
        k: Which neighbour (1 = nearest other node).
        per_axis: If True return per-axis scales for rectangular supports: c_Ij is the
            ceil(k/d)-th smallest |x_Jj - x_Ij| among the nodes J "along axis j" (those whose
            offset is largest in component j), searched among the 8 k d nearest nodes, and
            falls back to the largest |x_Jj - x_Ij| among them if there are too few.  On a
            regular grid of spacings (h_1, .., h_d) this gives c_Ij = h_j (our construction;
            the thesis sizes rectangular supports to the nodal anisotropy by hand).

    Returns:
        c, shape (N,) or (N, d) if ``per_axis``.
    """
    n, d = nodes.shape
    if n < 2:
        raise InputError(f"need at least 2 nodes to size supports, got {n}")
    kk = min(k, n - 1)
    tree = cKDTree(nodes)
    if not per_axis:
        dist, _ = tree.query(nodes, k=kk + 1)
        return dist[:, kk]
    many = min(8 * k * d, n - 1)
    _, idx = tree.query(nodes, k=many + 1)
    delta = np.abs(nodes[idx[:, 1:]] - nodes[:, None, :])  # (N, many, d)
    dominant = delta.argmax(axis=-1)  # (N, many)
    kj = -(-k // d)  # ceil(k / d)
    out = np.empty((n, d))
    for j in range(d):  # d <= 3
        along = np.sort(np.where(dominant == j, delta[..., j], np.inf), axis=1)
        pick = along[:, min(kj, many) - 1]
        out[:, j] = np.where(np.isfinite(pick), pick, delta[..., j].max(axis=1))
    return out


def support_radii(
    nodes: npt.NDArray[np.float64],
    *,
    support: float,
    k: int,
    shape: str = "radial",
    radius: float = 0.0,
    radius_axes: tuple[float, ...] = (),
) -> npt.NDArray[np.float64]:
    """Support radii h_I = support * c_I, thesis (1.23) with h_max -> ``support``.

    Args:
        nodes: Node coordinates, shape (N, d).
        support: Dimensionless factor (the thesis's h_max in (1.23)).
        k: c_I is the distance to the k-th nearest other node.
        shape: "radial" (returns (N,)) or "rectangular" (returns per-axis radii (N, d)).
        radius: If > 0, an absolute radius for every node (``support`` and ``k`` unused).
        radius_axes: Absolute per-axis radii (rectangular only), length d; overrides the rest.

    Returns:
        Radii, shape (N,) for radial supports or (N, d) for rectangular ones.
    """
    n, d = nodes.shape
    if shape == "rectangular":
        if radius_axes:
            if len(radius_axes) != d:
                raise InputError(
                    f"radius_axes has {len(radius_axes)} values for a {d}D node set; give {d}"
                )
            return np.broadcast_to(np.asarray(radius_axes, float), (n, d)).copy()
        if radius > 0:
            return np.full((n, d), float(radius))
        return support * node_spacing(nodes, k, per_axis=True)
    if radius > 0:
        return np.full(n, float(radius))
    return support * node_spacing(nodes, k)


def enlarge_to_cover(
    nodes: npt.NDArray[np.float64],
    points: npt.NDArray[np.float64],
    radii: npt.NDArray[np.float64],
    count: int,
) -> npt.NDArray[np.float64]:
    """Ch. 2 strategy 2: the ``count`` nearest nodes of each point get supports covering it.

    Each node's radius becomes max(h_I, dist(x_q, x_I) / COVER_R) over the points q of which it
    is one of the ``count`` nearest nodes, so every point has at least ``count`` neighbours, each
    with a weight at normalised distance <= COVER_R.  Radii then depend on the point set.

    Args:
        nodes: Node coordinates, shape (N, d).
        points: Evaluation points, shape (nq, d).
        radii: Current radii, shape (N,) or (N, d) (rectangular: per-axis distances are used).
        count: Number of nearest nodes that must see each point.

    Returns:
        New radii, same shape as ``radii``; the input is not modified.
    """
    count = min(count, nodes.shape[0])
    _, idx = cKDTree(nodes).query(points, k=count)
    idx = idx.reshape(points.shape[0], count)
    new = radii.copy()
    if radii.ndim == 1:
        dist = np.linalg.norm(points[:, None, :] - nodes[idx], axis=-1) / COVER_R
        np.maximum.at(new, idx.ravel(), dist.ravel())
    else:
        # Rectangular: a box whose every half-width covers the point at r_j <= COVER_R; the
        # tensor product weight then stays >= W(COVER_R)^d.
        dist = np.abs(points[:, None, :] - nodes[idx]) / COVER_R  # (nq, count, d)
        for j in range(nodes.shape[1]):  # d <= 3
            col = new[:, j].copy()
            np.maximum.at(col, idx.ravel(), dist[..., j].ravel())
            new[:, j] = col
    return new


#: Per-class search data: (tree of the class's nodes, their global ids or None, max radius).
RadiusClass = tuple[cKDTree, npt.NDArray[np.int64] | None, float]


def radius_classes(
    nodes: npt.NDArray[np.float64], radii: npt.NDArray[np.float64]
) -> tuple[RadiusClass, ...]:
    """Split the nodes into "typical" and "large" supports, one k-d tree each.

    Boundary nodes get larger c_I (their k-th neighbour is farther), so one search with the
    largest radius would test about twice the needed pairs; two classes (radius <= 1.25 x the
    median, and the rest) keep the candidate pairs close to the true ones.
    """
    r = radii if radii.ndim == 1 else radii.max(axis=1)
    rmax = float(r.max()) if r.size else 0.0
    big = r > 1.25 * float(np.median(r)) if r.size else np.zeros(0, bool)
    if not big.any() or big.all():
        return ((cKDTree(nodes), None, rmax),)
    out = []
    for sel in (~big, big):
        ids = np.flatnonzero(sel)
        out.append((cKDTree(nodes[ids]), ids, float(r[ids].max())))
    return tuple(out)


def find_neighbors(
    nodes: npt.NDArray[np.float64],
    points: npt.NDArray[np.float64],
    radii: npt.NDArray[np.float64],
    *,
    tree: cKDTree | None = None,
    classes: tuple[RadiusClass, ...] | None = None,
) -> Neighbors:
    """Nodes whose support contains each point.

    Radial: ||x_q - x_I|| < h_I (thesis section 1.2); rectangular: |x_qj - x_Ij| < h_Ij for
    all j (tensor product (1.8)).

    Args:
        nodes: Node coordinates, shape (N, d).
        points: Evaluation points, shape (nq, d).
        radii: Radii, shape (N,) radial or (N, d) rectangular.
        tree: Optional prebuilt ``cKDTree(nodes)`` (reuse it across batches).
        classes: Optional :func:`radius_classes` of (nodes, radii) (reuse across batches;
            takes precedence over ``tree``).

    Returns:
        Padded neighbour lists (used slots first in each row).
    """
    if classes is None:
        tree = cKDTree(nodes) if tree is None else tree
        classes = ((tree, None, float(radii.max()) if radii.size else 0.0),)
    nq = points.shape[0]
    rect = radii.ndim == 2
    ptree = cKDTree(points)
    nodes_l, pts_l, dist_l = [], [], []
    for ctree, ids, rmax in classes:  # one or two radius classes
        pairs = ctree.sparse_distance_matrix(
            ptree, rmax, p=np.inf if rect else 2.0, output_type="ndarray"
        )
        nodes_l.append(pairs["i"] if ids is None else ids[pairs["i"]])
        pts_l.append(pairs["j"])
        dist_l.append(pairs["v"])
    node, pt = np.concatenate(nodes_l), np.concatenate(pts_l)
    pairs = {"v": np.concatenate(dist_l)}
    if rect:
        inside = np.all(np.abs(points[pt] - nodes[node]) < radii[node], axis=1)
    else:
        inside = pairs["v"] < radii[node]
    node, pt = node[inside].astype(np.int64), pt[inside]
    # group by point (stable: rows keep sdm order) -- a radix sort when nq fits 16 bits
    key = pt.astype(np.uint16) if nq < 2**16 else pt
    order = np.argsort(key, kind="stable")
    node, pt = node[order], pt[order]
    counts = np.bincount(pt, minlength=nq)
    width = int(counts.max()) if nq and counts.size else 0
    start = np.cumsum(counts) - counts
    slot = np.arange(pt.size) - start[pt]
    index = np.full((nq, max(width, 1)), -1, dtype=np.int64)
    index[pt, slot] = node
    return Neighbors(index=index, mask=index >= 0)
