"""Result files: CSV, XDMF (ParaView), PNG charts, JSON; written atomically (no half files).

One writer per format for the whole package: :func:`write_csv` (tables and histories),
:func:`write_xdmf` (mesh and fields), :class:`TimeSeries` (fields at output times, one
XDMF/HDF5 pair for ParaView), :func:`write_json_atomic`; :func:`write_rows` is a study table
as CSV and JSON with the same keys.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dolfinx_meshfree._host import dolfinx

__all__ = [
    "TimeSeries", "cell_means", "nodal_displacement_function", "nodal_evaluator", "write_csv",
    "write_elastic_results", "write_json_atomic", "write_json_to", "write_rows",
    "write_text_atomic", "write_xdmf",
]


def _finite_or_null(obj: Any) -> Any:
    """NaN / infinity -> None (JSON null: "does not apply / not measurable"), recursively."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_or_null(v) for v in obj]
    return obj


def write_json_to(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as JSON to ``path`` (a staged file: :class:`io.targets.ResultSet`).

    Non-finite numbers become null (a metric that cannot be measured, e.g. a peak frequency
    of a record too short); the CLI refuses non-finite error indicators before this.
    """
    text = json.dumps(_finite_or_null(obj), indent=2, allow_nan=False) + "\n"
    with open(path, "w") as f:
        f.write(text)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as JSON to ``path`` through a temporary file and an atomic rename."""
    write_text_atomic(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def write_csv(
    path: str | Path, rows: Iterable[Sequence[Any]], header: Sequence[str] | None = None,
    comment: str | None = None, fmt: str | None = None,
) -> Path:
    """Write a table as CSV (atomically): optional ``# comment`` lines, a header row, the rows.

    Args:
        path: The .csv file.
        rows: One sequence of cells per row. ``None`` is an empty cell; a float (also numpy's)
            is written with ``fmt % value`` if ``fmt`` is given (``"%.18e"``: numpy.savetxt's
            default), else ``str(value)``; anything else with ``str``.
        header: Column names, written as the first row.
        comment: Text written before the header, each of its lines prefixed by ``"# "``.
        fmt: printf-style format of float cells.

    Returns:
        ``path``.
    """
    def cell(v: Any) -> Any:
        if v is None:
            return ""
        if fmt is not None and isinstance(v, float | np.floating):
            return fmt % v
        return str(v)

    buf = io.StringIO()
    if comment is not None:
        buf.write("".join(f"# {line}\n" for line in comment.split("\n")))
    w = csv.writer(buf, lineterminator="\n")
    if header is not None:
        w.writerow(header)
    w.writerows([cell(v) for v in row] for row in rows)
    return write_text_atomic(path, buf.getvalue())


def write_xdmf(path: str | Path, mesh: Any, *functions: Any) -> Path:
    """Write ``mesh`` and dolfinx ``functions`` (at t = 0) to an XDMF/HDF5 pair for ParaView."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with dolfinx.io.XDMFFile(mesh.comm, str(path), "w") as f:
        f.write_mesh(mesh)
        for u in functions:
            f.write_function(u)
    return path


def write_rows(stem: str | Path, rows: list[dict[str, Any]]) -> None:
    """Write a study's table as ``<stem>.csv`` and ``<stem>.json`` (atomically, same keys).

    The columns are the keys of the first row; non-finite numbers become empty CSV cells and
    JSON nulls (JSON has no NaN).
    """
    stem = Path(stem)
    keys = list(rows[0])

    def clean(v: Any) -> Any:
        return None if isinstance(v, float) and not np.isfinite(v) else v

    table = [{k: clean(r[k]) for k in keys} for r in rows]
    write_csv(stem.with_suffix(".csv"), ([r[k] for k in keys] for r in table), header=keys)
    write_json_atomic(stem.with_suffix(".json"), table)


def nodal_displacement_function(tm: Any, sol: Any) -> Any:
    """The displacement as a P1 vector dolfinx Function (meshfree: u(x_I) = sum phi_J(x_I) d_J)."""
    from dolfinx_meshfree.spaces import FESpace

    mesh = tm.mesh
    d = mesh.geometry.dim
    V1 = dolfinx.fem.functionspace(mesh, ("Lagrange", 1, (d,)))
    u1 = dolfinx.fem.Function(V1, name="u")
    if isinstance(sol.space, FESpace):
        Vh = dolfinx.fem.functionspace(mesh, ("Lagrange", sol.space.degree, (d,)))
        uh = dolfinx.fem.Function(Vh)
        uh.x.array[:] = sol.coefficients.ravel()
        u1.interpolate(uh)
    elif getattr(sol.space, "index_map", None) is not None:
        # distributed meshfree: u(x_I) = sum_J phi_J(x_I) d_J at the owned P1 dofs (vertices
        # of owned cells: every J is owned or in the halo), then the ghosts from their owners
        from dolfinx_meshfree.integration import point_quadrature

        n1 = V1.dofmap.index_map.size_local
        xs = V1.tabulate_dof_coordinates()[:n1, :d]
        u = sol.space.operators(point_quadrature(xs, np.ones(n1))).value(sol.coefficients)
        u1.x.array[: n1 * d] = u.ravel()
        u1.x.scatter_forward()
    else:
        from dolfinx_meshfree.meshfree import shape_functions

        xs = V1.tabulate_dof_coordinates()[:, :d]
        phi = shape_functions(sol.space.nodes, xs, sol.space.settings, gradient=False).phi
        u1.x.array[:] = (phi @ sol.coefficients).ravel()
    return u1


def write_elastic_results(
    out: str | Path, scene: str, method: str, tm: Any, sol: Any, p: Any
) -> list[Path]:
    """Write ``<scene>_<method>.xdmf`` (displacement) and ``<scene>_<method>.png`` into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{scene}_{method}"
    u1 = nodal_displacement_function(tm, sol)
    write_xdmf(stem.with_suffix(".xdmf"), tm.mesh, u1)
    if tm.mesh.comm.size > 1:  # the chart needs the whole mesh on one rank
        if tm.mesh.comm.rank == 0:
            logging.getLogger(__name__).warning(
                "distributed run: %s.png (the chart) is drawn in serial runs only; the XDMF "
                "holds the field", stem.name)
        return [stem.with_suffix(".xdmf")]
    d = tm.mesh.geometry.dim
    x = tm.mesh.geometry.x[:, :2]
    V1 = u1.function_space
    # geometry node -> P1 dof: both share the mesh vertices; map through dof coordinates
    xs = V1.tabulate_dof_coordinates()[:, :2]
    from scipy.spatial import cKDTree

    _, order = cKDTree(xs).query(x)
    u = u1.x.array.reshape(-1, d)[order]
    cells = tm.mesh.geometry.dofmaps[0]
    if cells.shape[1] == 4:  # quads -> two triangles each, for plotting only
        cells = np.r_[cells[:, [0, 1, 3]], cells[:, [0, 3, 2]]]
    tri = mtri.Triangulation(x[:, 0], x[:, 1], cells)
    fig, ax = plt.subplots(figsize=(6, 5))
    mag = np.linalg.norm(u, axis=1)
    scale = 0.1 * np.ptp(x, axis=0).max() / max(mag.max(), 1e-300)
    tc = ax.tripcolor(
        mtri.Triangulation(x[:, 0] + scale * u[:, 0], x[:, 1] + scale * u[:, 1], cells),
        mag, shading="gouraud",
    )
    ax.triplot(tri, lw=0.2, color="0.6")
    fig.colorbar(tc, ax=ax, label="|u| [m]")
    ax.set_aspect("equal")
    ax.set_title(f"{scene}, {method}: |u| on the deformed mesh (x{scale:.3g})")
    fig.tight_layout()
    fig.savefig(stem.with_suffix(".png"), dpi=120)
    plt.close(fig)
    return [stem.with_suffix(".xdmf"), stem.with_suffix(".png")]




# ## Time series for ParaView


def nodal_evaluator(space: Any, V1: Any) -> Any:
    """The evaluator ``f(C) -> values`` of ``space``'s fields at the dofs of the P1 space ``V1``.

    C: coefficients (N,) or (N, c); values (n1,) or (n1, c). FE: dolfinx interpolation;
    meshfree: u(x_I) = sum_J phi_J(x_I) d_J, as :func:`nodal_displacement_function`.
    """
    from dolfinx_meshfree.spaces import FESpace

    mesh = V1.mesh
    d = mesh.geometry.dim
    S1 = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))  # scalar twin of V1 (same dofs)
    if isinstance(space, FESpace):
        src, dst = dolfinx.fem.Function(space.V), dolfinx.fem.Function(S1)

        def fe(C: np.ndarray) -> np.ndarray:
            C2 = np.asarray(C, dtype=float).reshape(len(C), -1)
            out = np.empty((dst.x.array.size, C2.shape[1]))
            for k in range(C2.shape[1]):  # components: a small fixed axis
                src.x.array[:] = C2[:, k]
                dst.interpolate(src)
                out[:, k] = dst.x.array
            return out.reshape((-1,) + np.shape(C)[1:])

        return fe
    from scipy.spatial import cKDTree

    from dolfinx_meshfree.meshfree import shape_functions

    xs = S1.tabulate_dof_coordinates()[:, :d]
    X = space.node_coordinates()
    dist, node = cKDTree(X).query(xs)
    if np.all(dist <= 1e-10 * max(float(np.ptp(X, axis=0).max()), 1.0)):
        # the vertices are nodes: the space's own phi_J(x_I) (interpolating spaces with
        # singular weights cannot be evaluated at a node by the generic shape functions)
        phi = space.nodal_matrix().tocsr()[node]
    else:
        phi = shape_functions(space.nodes, xs, space.settings, gradient=False).phi
    return lambda C: np.asarray(phi @ np.asarray(C, dtype=float))


def cell_means(values: np.ndarray, cell: np.ndarray, w: np.ndarray, n_cells: int) -> np.ndarray:
    """Per-cell weighted mean sum_q w_q f_q / sum_q w_q of point values (nq, ...) -> (n_cells, ...).

    Cells without points get 0 (none in a cell quadrature).
    """
    flat = np.asarray(values, dtype=float).reshape(len(w), -1)
    W = np.bincount(cell, weights=w, minlength=n_cells)
    out = np.stack([np.bincount(cell, weights=w * flat[:, k], minlength=n_cells)
                    for k in range(flat.shape[1])], axis=1)  # components: a small axis
    out /= np.where(W > 0, W, 1.0)[:, None]
    return out.reshape((n_cells,) + np.shape(values)[1:])


class TimeSeries:
    """Fields at output times in one XDMF/HDF5 pair (ParaView reads it as a time series).

    Point fields (values at the P1 dofs, (n1,) scalar or (n1, c) vector) become P1 Lagrange
    functions, cell fields ((n_cells,), (n_cells, c) or (n_cells, 3, 3)) DG0 functions, each
    written with ``XDMFFile.write_function(f, t)``. A state is written when its time reaches
    the next multiple of ``interval`` (the start t_0 included): with steps dt dividing
    ``interval``, t = t_0, t_0 + interval, ... Use as a context manager (the file is closed on
    failure too; the staged output folder of :mod:`io.targets` then drops it).

    Args:
        path: The .xdmf file (the .h5 beside it).
        mesh: The dolfinx mesh.
        interval: Output interval [s] (> 0).
    """

    def __init__(self, path: str | Path, mesh: Any, interval: float) -> None:
        if not interval > 0:
            raise ValueError("TimeSeries: interval must be > 0")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.mesh = mesh
        self.interval = float(interval)
        self.V1 = dolfinx.fem.functionspace(mesh, ("Lagrange", 1, (mesh.geometry.dim,)))
        self.n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
        self._file = dolfinx.io.XDMFFile(mesh.comm, str(self.path), "w")
        self._file.write_mesh(mesh)
        self._functions: dict[str, Any] = {}
        self._last: int | None = None  # index of the last interval written
        self.times: list[float] = []

    def due(self, t: float) -> bool:
        """True if the state at ``t`` is the first one at or past the next output time."""
        k = int(np.floor(t / self.interval + 1e-6))  # round-off of t = n dt
        return self._last is None or k > self._last

    def write(self, t: float, point: dict[str, np.ndarray], cell: dict[str, np.ndarray]) -> None:
        """Write the point and cell fields at time ``t`` (see the class docstring)."""
        for name, v in point.items():
            self._put(name, v, "Lagrange", 1)
        for name, v in cell.items():
            self._put(name, v, "DG", 0)
        for name in [*point, *cell]:
            self._file.write_function(self._functions[name], t)
        self._last = int(np.floor(t / self.interval + 1e-6))
        self.times.append(float(t))

    def _put(self, name: str, values: np.ndarray, family: str, degree: int) -> None:
        values = np.asarray(values, dtype=float)
        f = self._functions.get(name)
        if f is None:
            shape = values.shape[1:]
            V = dolfinx.fem.functionspace(self.mesh, (family, degree, shape) if shape else
                                          (family, degree))
            f = self._functions[name] = dolfinx.fem.Function(V, name=name)
        bs = f.function_space.dofmap.index_map_bs
        dofs = f.function_space.dofmap.list  # DG0: one dof per cell; P1: values in dof order
        flat = values.reshape(len(values), -1)
        if family == "DG":
            f.x.array.reshape(-1, bs)[dofs[: self.n_cells, 0]] = flat
        else:
            f.x.array[: flat.size] = flat.ravel()
        f.x.scatter_forward()

    def close(self) -> None:
        """Close the XDMF file."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> TimeSeries:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
