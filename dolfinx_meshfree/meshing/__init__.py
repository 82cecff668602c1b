"""Meshing stage: gmsh models with named physical groups -> dolfinx meshes with tags.

Example:
    >>> from dolfinx_meshfree.meshing import build, builders
    >>> tm = build(builders.plate_hole, radius=1.0, length=5.0, mesh_size=0.5, cell="triangle")
    >>> sorted(tm.groups)[:3]
    ['bottom', 'domain', 'hole']
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree._host import MPI, dolfinx
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshing import builders

__all__ = [
    "TaggedMesh", "build", "builders", "check_msh", "gmsh_session", "read_msh", "write_msh",
]


@dataclass(frozen=True)
class TaggedMesh:
    """A dolfinx mesh with its cell and facet tags addressable by physical-group name.

    Attributes:
        mesh: The integration mesh Omega_0.
        cell_tags: Cell markers (material zones), or None.
        facet_tags: Facet markers (boundaries), or None.
        groups: Physical-group name -> (dimension, tag).
    """

    mesh: Any
    cell_tags: Any
    facet_tags: Any
    groups: dict[str, tuple[int, int]]

    def _entities(self, name: str, dim: int) -> npt.NDArray[np.int32]:
        if name not in self.groups:
            raise InputError(
                f"physical group {name!r} is missing from the mesh (has: "
                f"{', '.join(sorted(self.groups)) or 'none'}); add it in the .msh or pick another"
            )
        gdim, tag = self.groups[name]
        if gdim != dim:
            raise InputError(f"physical group {name!r} has dimension {gdim}, expected {dim}")
        tags = self.cell_tags if dim == self.mesh.topology.dim else self.facet_tags
        return tags.find(tag)

    def cells(self, name: str) -> npt.NDArray[np.int32]:
        """Local indices of the cells of the 2D (or 3D) physical group ``name``."""
        return self._entities(name, self.mesh.topology.dim)

    def facets(self, name: str) -> npt.NDArray[np.int32]:
        """Local indices of the facets of the boundary physical group ``name``."""
        return self._entities(name, self.mesh.topology.dim - 1)

    def require(self, names: Iterable[str]) -> None:
        """Raise InputError unless every group in ``names`` exists."""
        missing = [n for n in names if n not in self.groups]
        if missing:
            raise InputError(
                f"mesh lacks required physical group(s) {', '.join(missing)} (has: "
                f"{', '.join(sorted(self.groups)) or 'none'}); regenerate it with "
                "`dolfinx-meshfree mesh <scene>` or add the groups in gmsh"
            )


def _from_model(model: Any, comm: MPI.Comm, gdim: int) -> TaggedMesh:
    from dolfinx.io import gmsh as dgmsh

    data = dgmsh.model_to_mesh(model, comm, 0, gdim=gdim)
    groups = {name: (g.dim, g.tag) for name, g in data.physical_groups.items()}
    data.mesh.topology.create_connectivity(data.mesh.topology.dim - 1, data.mesh.topology.dim)
    return TaggedMesh(data.mesh, data.cell_tags, data.facet_tags, groups)


def gmsh_session():
    """A fresh gmsh session (finalises a running one), quiet and single-threaded."""
    import gmsh

    if gmsh.isInitialized():
        gmsh.finalize()
    gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)  # reproducible meshes
    return gmsh


def build(
    builder: Callable[..., None],
    comm: MPI.Comm = MPI.COMM_WORLD,
    gdim: int = 2,
    msh_path: str | Path | None = None,
    **kwargs: Any,
) -> TaggedMesh:
    """Run ``builder(gmsh, **kwargs)`` on rank 0 and return the distributed tagged mesh.

    Args:
        builder: A function of :mod:`dolfinx_meshfree.meshing.builders`.
        comm: Communicator of the mesh.
        gdim: Geometric dimension.
        msh_path: Also write the gmsh model to this ``.msh`` file.
        kwargs: Builder arguments (``mesh_size``, ``cell``, geometry).
    """
    gmsh = gmsh_session() if comm.rank == 0 else None
    try:
        error = None
        if comm.rank == 0:
            try:
                gmsh.model.add("scene")
                builder(gmsh, **kwargs)
                if msh_path is not None:
                    Path(msh_path).parent.mkdir(parents=True, exist_ok=True)
                    gmsh.write(str(msh_path))
            except InputError as exc:
                error = str(exc)
        error = comm.bcast(error, root=0)  # validate before the collective mesh creation
        if error is not None:
            raise InputError(error)
        return _from_model(gmsh.model if gmsh else None, comm, gdim)
    finally:
        if gmsh is not None:
            gmsh.finalize()


def write_msh(builder: Callable[..., None], path: str | Path, **kwargs: Any) -> dict[str, int]:
    """Build a scene's gmsh model and write it to ``path`` (serial). Returns summary counts."""
    gmsh = gmsh_session()
    try:
        gmsh.model.add("scene")
        builder(gmsh, **kwargs)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(path))
        tags, _, _ = gmsh.model.mesh.getNodes()
        return {"nodes": len(tags), "groups": len(gmsh.model.getPhysicalGroups())}
    finally:
        gmsh.finalize()


def check_msh(path: str | Path, gdim: int = 2) -> None:
    """Check that ``path`` is a gmsh mesh of topological dimension ``gdim`` in the z = 0 plane.

    Raises:
        InputError: missing, empty or unreadable file, no elements, a 3-D mesh, or nodes off
            the plane.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"mesh file {str(path)!r} not found or not a regular file; check the "
                         "path or write it with `dolfinx-meshfree mesh <scene> -o FILE.msh`")
    if path.stat().st_size == 0:
        raise InputError(f"mesh file {path}: the file is empty")
    with path.open("rb") as f:
        head = f.read(64)
    if not head.lstrip().startswith(b"$MeshFormat"):
        raise InputError(
            f"mesh file {path}: not a gmsh .msh file (no $MeshFormat header); write it with "
            "`dolfinx-meshfree mesh <scene> -o FILE.msh` or gmsh"
        )
    gmsh = gmsh_session()
    try:
        try:
            gmsh.merge(str(path))
        except Exception as exc:  # gmsh raises bare Exception
            raise InputError(f"mesh file {path}: gmsh cannot read it ({exc})") from None
        dim = gmsh.model.getDimension()
        tags, x, _ = gmsh.model.mesh.getNodes()
        if dim < 0 or len(tags) == 0:
            raise InputError(f"mesh file {path}: no mesh in it (no nodes or elements)")
        if dim != gdim:
            raise InputError(
                f"mesh file {path}: a {dim}-D mesh; the scenes are plane ({gdim}-D) problems"
            )
        z = np.asarray(x).reshape(-1, 3)[:, 2]
        if np.any(np.abs(z) > 1e-12 * max(1.0, float(np.abs(x).max()))):
            raise InputError(f"mesh file {path}: nodes off the z = 0 plane; give a plane mesh")
    finally:
        gmsh.finalize()


def read_msh(
    path: str | Path, comm: MPI.Comm = MPI.COMM_WORLD, gdim: int = 2, required: Iterable[str] = ()
) -> TaggedMesh:
    """Load a ``.msh`` file into a tagged dolfinx mesh; check the required groups exist."""
    path = Path(path)
    if not path.is_file():
        raise InputError(
            f"mesh file {str(path)!r} not found; create it with `dolfinx-meshfree mesh <scene> -o "
            f"{path}` or check the path"
        )
    if comm.rank == 0:
        check_msh(path, gdim)  # parse and content errors -> one message naming the file
    gmsh = gmsh_session() if comm.rank == 0 else None
    try:
        if gmsh is not None:
            gmsh.model.add("file")
            gmsh.merge(str(path))
        tm = _from_model(gmsh.model if gmsh else None, comm, gdim)
    finally:
        if gmsh is not None:
            gmsh.finalize()
    tm.require(required)
    return tm


_ = dolfinx  # imported for its side effect order (dolfinx_solver first)
