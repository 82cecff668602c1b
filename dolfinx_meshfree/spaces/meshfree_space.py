"""Meshfree approximation spaces behind the same interface as the FE spaces.

Nodes default to the integration mesh's geometry nodes (its vertices for affine/bilinear
cells); any user point cloud works, with the mesh used for integration only. Shape functions
come from :func:`dolfinx_meshfree.meshfree.shape_functions`; they are evaluated once per
quadrature set (Total Lagrangian: once per run) and handed out as padded operators.

Distributed (:func:`distributed_meshfree_space`, docs/parallel.md): a rank's space holds its
owned nodes (the mesh geometry nodes dolfinx's geometry index map gives it) followed by the
halo (the other ranks' nodes whose support reaches one of its owned cells,
:func:`dolfinx_meshfree.meshfree.halo.cell_halo`), numbered by an index map of the owned
nodes with the halo as ghosts, and the supports of the whole cloud; its shape functions at
any point of an owned cell then equal the serial ones (the same neighbours, summed in another
order).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from dolfinx_meshfree.errors import SingularMomentError
from dolfinx_meshfree.meshfree import MeshfreeSettings, shape_functions
from dolfinx_meshfree.quadrature import Quadrature
from dolfinx_meshfree.spaces.base import PointOperators, from_csr

__all__ = [
    "MeshfreeSpace", "cloud_partition", "distributed_meshfree_space",
    "distributed_settings_refusal", "meshfree_space",
]


@dataclass(frozen=True)
class MeshfreeSpace:
    """A meshfree space: nodes, settings, and the shape functions at the nodes.

    Attributes:
        nodes: Node coordinates (N, d) [m].
        settings: Method, kernel, support, basis, ...
        nodal: phi_J(x_I) as CSR (N, ndof): maps coefficients to nodal values
            (u_I = sum_J phi_J(x_I) d_J; not the identity for non-interpolating methods).
            Distributed: the rows of the owned nodes only (n_owned, n_local); exact for the
            nodes inside the mesh (a user cloud's node outside it sees its local neighbours
            only).
        radii: Support radii of ``nodes`` (distributed: of the whole cloud, owned then halo);
            None: from ``settings`` and ``nodes`` (serial).
        index_map: Distributed: the dolfinx IndexMap of the owned nodes and the halo as
            ghosts (global node numbers); None in serial.
        geometry_nodes: Distributed: the local node of each local mesh geometry node (owned
            ones first, then dolfinx's ghost geometry nodes), for boundary groups.
    """

    nodes: npt.NDArray[np.float64]
    settings: MeshfreeSettings
    nodal: sp.csr_array
    radii: npt.NDArray[np.float64] | None = None
    index_map: Any = None
    geometry_nodes: npt.NDArray[np.int64] | None = None

    @property
    def n(self) -> int:
        """Number of coefficients (nodes, or more for h-p clouds)."""
        return self.nodal.shape[1]

    def operators(self, quadrature: Quadrature) -> PointOperators:
        """Shape functions and gradients at the quadrature points.

        Distributed: collective (every rank calls it, with its own points, possibly none), so
        a singular moment matrix on one rank is raised on all of them.
        """
        if self.index_map is None:
            sf = shape_functions(self.nodes, quadrature.x, self.settings, gradient=True)
            return from_csr(sf.phi, sf.dphi, quadrature.w)
        sf = self._collective(quadrature.x, gradient=True)
        if sf is None:  # no point on this rank
            d = self.nodes.shape[1]
            return PointOperators(np.zeros((0, 1), np.int64), np.zeros((0, 1, 1 + d)),
                                  np.zeros(0), self.n)
        return from_csr(sf.phi, sf.dphi, quadrature.w)

    def _collective(self, x: npt.NDArray[np.float64], gradient: bool) -> Any:
        """Shape functions at this rank's points x with the cloud's radii; None if x is empty.

        A SingularMomentError on any rank is raised on every rank (the first failing rank's
        message), so none is left waiting in a later collective.
        """
        out, error = None, None
        try:
            if len(x):
                out = shape_functions(self.nodes, x, self.settings, gradient=gradient,
                                      radii=self.radii)
        except SingularMomentError as exc:
            error = str(exc)
        errors = [e for e in self.index_map.comm.allgather(error) if e is not None]
        if errors:
            raise SingularMomentError(errors[0])
        return out

    @property
    def n_owned(self) -> int:
        """Nodes owned by this rank (all of them in serial)."""
        return self.n if self.index_map is None else self.index_map.size_local

    def node_coordinates(self) -> npt.NDArray[np.float64]:
        """Node coordinates (N, d)."""
        return self.nodes

    def nodal_matrix(self) -> sp.csr_array:
        """phi_J(x_I) (N, ndof)."""
        return self.nodal


def meshfree_space(nodes: npt.NDArray[np.float64], settings: MeshfreeSettings) -> MeshfreeSpace:
    """Build a meshfree space on ``nodes`` (N, d) with ``settings`` (validated)."""
    settings.check()
    nodes = np.ascontiguousarray(nodes, dtype=float)
    nodal = shape_functions(nodes, nodes, settings, gradient=False).phi
    return MeshfreeSpace(nodes=nodes, settings=settings, nodal=sp.csr_array(nodal))


def distributed_meshfree_space(
    mesh: Any, settings: MeshfreeSettings, nodes: npt.NDArray[np.float64] | None = None
) -> MeshfreeSpace:
    """This rank's part of a meshfree space on a distributed ``mesh``.

    Collective. Steps (docs/parallel.md, "The distributed meshfree path"):

    1. ownership: default, the owned geometry nodes of dolfinx's geometry index map
       (rank-contiguous global numbers, the node numbering of the global matrix); a user
       cloud ``nodes`` (the same (N, d) array on every rank) is partitioned by the lowest
       rank whose owned cells contain each node (rank 0 for a node outside the mesh), in
       the input order, numbered rank after rank;
    2. supports: h_I = support * c_I with c_I the distance to the ``support_k``-th nearest
       node of the whole cloud (thesis (1.23); :func:`halo.node_spacing`), or ``radius``;
    3. halo: the other ranks' nodes whose support reaches an owned cell
       (:func:`halo.cell_halo`), received with their radii and global numbers;
    4. numbering: owned nodes then the halo, an IndexMap with the halo as ghosts.

    Raises:
        SerialOnlyError: settings whose supports depend on more than the cloud (see
            :func:`distributed_settings_refusal`), or a curved (higher-order) mesh.
        InputError: ``nodes`` differ in size between ranks.
    """
    from dolfinx_meshfree.integration import cell_vertices
    from dolfinx_meshfree.meshfree import halo as mf_halo
    from dolfinx_meshfree.parallel import SerialOnlyError

    settings.check()
    reason = distributed_settings_refusal(settings)
    if reason is not None:
        raise SerialOnlyError(f"{reason} is serial-only in this version; drop it or run "
                              "without mpiexec")
    if mesh.geometry.cmaps[0].degree != 1:
        raise SerialOnlyError("a distributed meshfree space on a curved (higher-order) mesh "
                              "is serial-only in this version; use an affine mesh")
    comm = mesh.comm
    d = mesh.geometry.dim
    xg = np.ascontiguousarray(mesh.geometry.x[:, :d])
    if nodes is None:
        gmap = mesh.geometry.index_map()
        n_owned = gmap.size_local
        owned, known = xg[:n_owned], xg[n_owned:]
    else:
        owned, known = cloud_partition(mesh, nodes), None
        n_owned = len(owned)
    if settings.radius > 0:
        r_owned = np.full(n_owned, float(settings.radius))
    else:
        c = mf_halo.node_spacing(comm, owned, settings.support_k, known)
        r_owned = settings.support * c
    dm, _ = cell_vertices(mesh)
    halo = mf_halo.cell_halo(comm, owned, r_owned, xg[dm])
    im = mf_halo.halo_index_map(comm, n_owned, halo)
    local = np.vstack([owned, halo.x])
    radii = np.concatenate([r_owned, halo.radius])
    geometry_nodes = None
    if nodes is None:  # ghost geometry nodes are vertices of owned cells, hence in the halo
        ghosts = np.asarray(gmap.ghosts, dtype=np.int64)
        pos = np.searchsorted(halo.global_index, ghosts)
        hit = pos < len(halo.global_index)
        if not (hit.all() and np.array_equal(halo.global_index[pos[hit]], ghosts)):
            raise RuntimeError("a ghost vertex of an owned cell is missing from the halo")
        geometry_nodes = np.concatenate([np.arange(n_owned), n_owned + pos]).astype(np.int64)
    space = MeshfreeSpace(nodes=local, settings=settings, nodal=sp.csr_array((0, 0)),
                          radii=radii, index_map=im, geometry_nodes=geometry_nodes)
    sf = space._collective(owned, gradient=False)
    nodal = sp.csr_array((n_owned, len(local))) if sf is None else sp.csr_array(sf.phi)
    return MeshfreeSpace(nodes=local, settings=settings, nodal=nodal, radii=radii,
                         index_map=im, geometry_nodes=geometry_nodes)


def cloud_partition(mesh: Any, nodes: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """This rank's nodes of a user cloud (the same array on every rank), in the input order.

    A node belongs to the lowest rank whose owned cells contain it (every rank decides
    alike after one MIN reduction); a node in no cell (a cloud may reach past the mesh) to
    rank 0.

    Raises:
        InputError: the ranks hold clouds of different sizes.
    """
    from dolfinx_meshfree._host import MPI
    from dolfinx_meshfree.distributed import lowest_owning_rank
    from dolfinx_meshfree.errors import InputError

    comm = mesh.comm
    x = np.ascontiguousarray(nodes, dtype=float)
    if comm.allreduce(len(x), op=MPI.MIN) != comm.allreduce(len(x), op=MPI.MAX):
        raise InputError("a distributed meshfree space needs the same node cloud on every "
                         "rank (the cloud is partitioned by the mesh)")
    owner = lowest_owning_rank(mesh, x)
    owner[owner == comm.size] = 0
    return x[owner == comm.rank]


def distributed_settings_refusal(settings: MeshfreeSettings) -> str | None:
    """The meshfree key that keeps ``settings`` from the distributed path (None: none does).

    Supports enlarged at the evaluation points (``neighbor_mode=nearest``, ``auto_enlarge``),
    rectangular supports, and singular weights on the cloud's convex hull (``laouar``) depend
    on more than each node and its neighbours, and h-p clouds have several DOFs per node:
    not distributed in this version.
    """
    if settings.method == "hpclouds":  # several DOFs per node: a blocked node index map
        return "--method hpclouds"
    if settings.neighbor_mode != "radius":
        return f"neighbor_mode={settings.neighbor_mode}"
    if settings.auto_enlarge:
        return "auto_enlarge=true"
    if settings.support_shape != "radial":
        return f"support_shape={settings.support_shape}"
    if settings.singular_weights != "none":
        return f"singular_weights={settings.singular_weights}"
    return None
