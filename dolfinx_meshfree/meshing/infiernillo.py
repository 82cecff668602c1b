"""Parametric maximum section of the El Infiernillo earth dam (thesis Fig. 4.30) for gmsh.

The builder :func:`infiernillo` follows the gmsh-builder contract of
:mod:`dolfinx_meshfree.meshing.builders`: ``infiernillo(gmsh, **kwargs) -> None`` adds the
geometry, the named physical groups and the mesh to the *current* gmsh model. Use it through
``meshing.build(infiernillo, ...)`` (dolfinx mesh with tags) or ``meshing.write_msh(...)``.

Geometry (docs/infiernillo.md, sources; every default is an assumption stated
there, none is from a drawing of the dam). x is horizontal, 0 on the dam axis, positive
**downstream**; y is vertical, 0 on the rigid base. All lengths in metres.

* Outer trapezoid: base y = 0, x in [-B/2, B/2] with B = crest + (slope + downstream_slope) *
  height (about 561 m for the defaults; the dam's quoted base width is 570 m), crest y = height,
  x in [-crest/2, crest/2]. Upstream face on x < 0.
* Core (material 1): symmetric trapezoid, ``core_base`` wide at y = 0 (label "80 m") and
  ``core_crest`` wide at y = height - ``cap``.
* Transitions (materials 2 and 3): symmetric strips on both sides of the core. Together with
  the core they are ``transition_base`` wide at y = 0 (label "120 m") and ``transition_crest``
  wide at y = height - ``cap``. The inner fraction ``filter_fraction`` of each strip's width is
  material 2 (fine filter), the rest material 3 (coarse transition): 10 m + 10 m at the base,
  2 m + 2 m at the top, for the defaults.
* Rockfill (material 4): everything else, i.e. the upstream and downstream shells and the
  ``cap`` (2 m) thick crest layer above the core and transitions. The note puts the top of the
  core and transitions 2 m below the crest because 13 m of transitions do not fit in a 10 m
  crest; the layer above them is taken as rockfill [assumption].

Physical groups (name: dimension, tag). The 2-D tags are the thesis material numbers.

* ``core`` (2, 1), ``filter`` (2, 2), ``transition`` (2, 3), ``rockfill`` (2, 4): the four
  material zones. Table 4.1 gives Hujeux parameters for "Core" (1), "Filters" (2 and 3) and
  "Rockfill" (4): see :data:`TABLE_41_COLUMN`.
* ``base`` (1, 11) y = 0, ``upstream_face`` (1, 12), ``downstream_face`` (1, 13),
  ``crest`` (1, 14) y = height.
* ``CC`` (0, 21) and ``DM`` (0, 22): monitoring points, mesh vertices at
  :func:`monitoring_points` (docs/infiernillo.md, sources).

Zones are cut with ``occ.fragment``, so neighbouring zones share their interface curves and
the mesh is conforming. Every curve gets ``max(1, round(length / h))`` segments.

Cells (``cell``):

* ``"triangle"``: Frontal-Delaunay triangles of size ``mesh_size``.
* ``"mixed"``: Frontal-Delaunay triangles recombined by Blossom: quad-dominant with about 20 %
  triangles left, like the thesis's 311 quadrilaterals + 78 triangles. gmsh writes it fine
  (``write_msh``), but ``meshing.build`` fails on it: dolfinx 0.11 builds mixed-topology
  meshes without cell or facet tags and ``TaggedMesh`` needs a single cell type.
* ``"quadrilateral"``: Frontal-Delaunay-for-quads triangles recombined by Blossom at size
  ``2 * mesh_size``, then one uniform subdivision (``Mesh.SubdivisionAlgorithm = 1``: each
  quadrilateral into 4, each left-over triangle into 3), then 5 Laplace smoothing passes.
  The result is all-quadrilateral by construction, with edge length about ``mesh_size``.
  Blossom alone leaves isolated triangles on this geometry at every size tried (about 8 % of
  the cells), hence the subdivision. The transition strips are 2 cells across; the worst cells
  (min scaled Jacobian 0.07 at the default size, 0.15 / 0.25 at levels 1 / 2) are the thin
  ones under the 2 m crest layer.

``mesh_size=None`` selects :data:`DEFAULT_MESH_SIZE` for the cell type, calibrated to the
thesis's 384 nodes (Fig. 4.31). An all-quadrilateral mesh with that many nodes has about 330
cells: by Euler's formula, cells = nodes - 1 - boundary edges / 2 for quadrilaterals, so the
thesis's 389 cells need its 78 triangles. Halve ``mesh_size`` for each finer level
(:func:`level_mesh_size`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError

__all__ = [
    "BOUNDARIES",
    "DEFAULT_MESH_SIZE",
    "POINTS",
    "TABLE_41_COLUMN",
    "ZONES",
    "Section",
    "infiernillo",
    "level_mesh_size",
    "locate_vertices",
    "monitoring_points",
    "nested_trapezoids",
    "polygon_area",
    "section",
    "zone_areas",
]

#: Material zones: name -> physical tag (= thesis material number).
ZONES = {"core": 1, "filter": 2, "transition": 3, "rockfill": 4}
#: Boundary curves: name -> physical tag.
BOUNDARIES = {"base": 11, "upstream_face": 12, "downstream_face": 13, "crest": 14}
#: Monitoring points: name -> physical tag.
POINTS = {"CC": 21, "DM": 22}
#: Zone -> column of thesis Table 4.1 (Hujeux parameters); 2 and 3 -> "Filters" is inferred.
TABLE_41_COLUMN = {
    "core": "core",
    "filter": "filters",
    "transition": "filters",
    "rockfill": "rockfill",
}
#: mesh_size [m] giving about 384 nodes (thesis Fig. 4.31) for each cell type.
DEFAULT_MESH_SIZE = {"quadrilateral": 14.0, "mixed": 12.8, "triangle": 13.0}
CELLS = ("quadrilateral", "triangle", "mixed")
DM_POSITIONS = ("crest", "face")


@dataclass(frozen=True)
class Section:
    """Dimensions of the maximum section [m]; see the module docstring for their meaning."""

    height: float = 145.0
    crest: float = 10.0
    slope: float = 1.9  # upstream, H:V
    downstream_slope: float = 1.9  # H:V
    core_base: float = 80.0
    core_crest: float = 5.0
    transition_base: float = 120.0
    transition_crest: float = 13.0
    cap: float = 2.0
    filter_fraction: float = 0.5

    @property
    def base_x(self) -> tuple[float, float]:
        """Abscissae (x) of the upstream and downstream toes [m]."""
        return (
            -self.crest / 2 - self.slope * self.height,
            self.crest / 2 + self.downstream_slope * self.height,
        )

    @property
    def area(self) -> float:
        """Area of the outer trapezoid [m^2]."""
        x0, x1 = self.base_x
        return 0.5 * (x1 - x0 + self.crest) * self.height


def section(
    height: float = 145.0,
    crest: float = 10.0,
    slope: float = 1.9,
    downstream_slope: float | None = None,
    core_base: float = 80.0,
    core_crest: float = 5.0,
    transition_base: float = 120.0,
    transition_crest: float = 13.0,
    cap: float = 2.0,
    filter_fraction: float = 0.5,
) -> Section:
    """Validated :class:`Section`; ``downstream_slope=None`` means the same as ``slope``.

    Raises:
        InputError: A dimension is not positive, the zones are not nested, or the transitions
            do not fit inside the faces.
    """
    ds = slope if downstream_slope is None else downstream_slope
    s = Section(
        height,
        crest,
        slope,
        ds,
        core_base,
        core_crest,
        transition_base,
        transition_crest,
        cap,
        filter_fraction,
    )
    for name in ("height", "crest", "slope", "downstream_slope", "core_base", "core_crest"):
        if not getattr(s, name) > 0:
            raise InputError(f"infiernillo {name}={getattr(s, name)}: must be positive")
    if not 0 <= cap < height:
        raise InputError(f"infiernillo cap={cap}: need 0 <= cap < height={height}")
    if not 0 < filter_fraction < 1:
        raise InputError(f"infiernillo filter_fraction={filter_fraction}: need 0 < f < 1")
    if not (transition_base > core_base and transition_crest > core_crest):
        raise InputError(
            f"infiernillo transitions ({transition_base} m base, {transition_crest} m top) must "
            f"be wider than the core ({core_base} m, {core_crest} m); widen them"
        )
    half_top = crest / 2 + min(slope, ds) * cap  # half width of the dam at y = height - cap
    half_base = crest / 2 + min(slope, ds) * height
    if not (transition_crest / 2 < half_top and transition_base / 2 < half_base):
        raise InputError(
            f"infiernillo transitions ({transition_base} m base, {transition_crest} m top) do "
            f"not fit inside the faces (half widths {half_base:.1f} m at the base, "
            f"{half_top:.1f} m at y = height - cap); narrow them or raise cap"
        )
    return s


def nested_trapezoids(s: Section) -> dict[str, npt.NDArray[np.float64]]:
    """The outer polygon and the nested symmetric trapezoids of the zones, (4, 2) each.

    Vertices counter-clockwise from the upstream base corner. ``outer`` is the dam; ``core``
    is material 1; ``filter`` is core + material 2; ``transition`` is core + materials 2 and 3.
    Zone pieces are differences of consecutive trapezoids (rockfill = outer - transition).
    """
    y1 = s.height - s.cap
    fb = s.filter_fraction * (s.transition_base - s.core_base) / 2  # one strip, at the base
    ft = s.filter_fraction * (s.transition_crest - s.core_crest) / 2

    def trap(b: float, t: float) -> npt.NDArray[np.float64]:
        return np.array([[-b / 2, 0.0], [b / 2, 0.0], [t / 2, y1], [-t / 2, y1]])

    x0, x1 = s.base_x
    return {
        "outer": np.array(
            [[x0, 0.0], [x1, 0.0], [s.crest / 2, s.height], [-s.crest / 2, s.height]]
        ),
        "transition": trap(s.transition_base, s.transition_crest),
        "filter": trap(s.core_base + 2 * fb, s.core_crest + 2 * ft),
        "core": trap(s.core_base, s.core_crest),
    }


def polygon_area(xy: npt.NDArray[np.float64]) -> float:
    """Shoelace area of a simple polygon (n, 2), positive if counter-clockwise."""
    x, y = np.asarray(xy, dtype=float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def zone_areas(s: Section) -> dict[str, float]:
    """Analytical area [m^2] of each material zone (independent of gmsh)."""
    a = {k: polygon_area(v) for k, v in nested_trapezoids(s).items()}
    return {
        "core": a["core"],
        "filter": a["filter"] - a["core"],
        "transition": a["transition"] - a["filter"],
        "rockfill": a["outer"] - a["transition"],
    }


def monitoring_points(
    height: float = 145.0,
    crest: float = 10.0,
    slope: float = 1.9,
    downstream_slope: float | None = None,
    dm: str = "crest",
) -> dict[str, tuple[float, float]]:
    """Coordinates (x, y) [m] of the monitoring points CC and DM (docs/infiernillo.md, sources).

    CC is the crest centre (0, height). DM ("downstream") is not located in the thesis text:
    ``dm="crest"`` (default) puts it on the downstream crest edge (crest/2, height);
    ``dm="face"`` at mid-height of the downstream face (crest/2 + s_d * height/2, height/2),
    nearer the toe failure the thesis shows on the DM side.
    """
    if dm not in DM_POSITIONS:
        raise InputError(f"dm={dm!r}: choose one of {', '.join(DM_POSITIONS)}")
    ds = slope if downstream_slope is None else downstream_slope
    xy_dm = (crest / 2, height) if dm == "crest" else (crest / 2 + ds * height / 2, height / 2)
    return {"CC": (0.0, float(height)), "DM": (float(xy_dm[0]), float(xy_dm[1]))}


def level_mesh_size(level: int, cell: str = "quadrilateral") -> float:
    """mesh_size [m] of refinement ``level`` (0 = default, each level halves it)."""
    _check_cell(cell)
    return DEFAULT_MESH_SIZE[cell] / 2.0**level


def locate_vertices(
    x: npt.NDArray[np.float64], points: dict[str, tuple[float, float]], tol: float = 1e-6
) -> dict[str, int]:
    """Index of the node of ``x`` (N, >=2) at each named point; e.g. a dolfinx geometry.

    Raises:
        InputError: A point is farther than ``tol`` [m] from every node.
    """
    xy = np.asarray(x)[:, :2]
    names = list(points)
    p = np.array([points[n] for n in names], dtype=float)
    d = np.linalg.norm(xy[None, :, :] - p[:, None, :], axis=2)  # (npoints, N)
    idx = np.argmin(d, axis=1)
    far = [n for n, i, row in zip(names, idx, d, strict=True) if row[i] > tol]
    if far:
        raise InputError(
            f"monitoring point(s) {', '.join(far)} are not mesh vertices "
            f"(tolerance {tol} m); rebuild the mesh with the infiernillo builder"
        )
    return dict(zip(names, (int(i) for i in idx), strict=True))


def _check_cell(cell: str) -> None:
    if cell not in CELLS:
        raise InputError(f"cell={cell!r}: choose one of {', '.join(CELLS)}")


def _add_polygon(occ, xy: npt.NDArray[np.float64]) -> int:
    pts = [occ.addPoint(float(x), float(y), 0.0) for x, y in xy]
    lines = [occ.addLine(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]
    return occ.addPlaneSurface([occ.addCurveLoop(lines)])


def _boundary_name(xc: float, yc: float, s: Section) -> str:
    tol = 1e-6 * s.height
    if abs(yc) < tol:
        return "base"
    if abs(yc - s.height) < tol:
        return "crest"
    return "upstream_face" if xc < 0 else "downstream_face"


def infiernillo(
    gmsh,
    *,
    height: float = 145.0,
    crest: float = 10.0,
    slope: float = 1.9,
    downstream_slope: float | None = None,
    core_base: float = 80.0,
    core_crest: float = 5.0,
    transition_base: float = 120.0,
    transition_crest: float = 13.0,
    cap: float = 2.0,
    filter_fraction: float = 0.5,
    mesh_size: float | None = None,
    cell: str = "quadrilateral",
    dm: str = "crest",
) -> None:
    """Build the meshed maximum section with its zones, boundaries and monitoring points.

    Args:
        gmsh: The initialised gmsh module; the current model is populated.
        height: Crest height above the rigid base [m] (labels 180 - 35 m).
        crest: Crest width [m].
        slope: Upstream slope, horizontal per vertical.
        downstream_slope: Downstream slope; None = ``slope``.
        core_base: Core width at the base [m] (label "80 m").
        core_crest: Core width at y = height - cap [m].
        transition_base: Core + transitions width at the base [m] (label "120 m").
        transition_crest: Core + transitions width at y = height - cap [m].
        cap: Thickness of the rockfill layer over the core and transitions [m].
        filter_fraction: Share of each transition strip that is material 2.
        mesh_size: Target edge length [m]; None = :data:`DEFAULT_MESH_SIZE` of ``cell``.
        cell: ``"quadrilateral"``, ``"triangle"`` or ``"mixed"`` (see the module docstring).
        dm: Position of DM, ``"crest"`` or ``"face"`` (:func:`monitoring_points`).

    Raises:
        InputError: Bad cell type, mesh size or dimensions.
    """
    _check_cell(cell)
    h = DEFAULT_MESH_SIZE[cell] if mesh_size is None else float(mesh_size)
    if not h > 0:
        raise InputError(f"mesh_size={mesh_size}: must be a positive length in metres")
    s = section(
        height,
        crest,
        slope,
        downstream_slope,
        core_base,
        core_crest,
        transition_base,
        transition_crest,
        cap,
        filter_fraction,
    )
    from dolfinx_meshfree.meshing.builders import check_node_count

    # trapezoid area, before gmsh meshes a tiny size for minutes
    check_node_count(height * (crest + 0.5 * height * (slope + s.downstream_slope)), h)
    points = monitoring_points(height, crest, slope, s.downstream_slope, dm)
    traps = nested_trapezoids(s)
    occ = gmsh.model.occ
    # nested inputs outer > transition > filter > core; a piece belongs to the innermost one
    inputs = [(2, _add_polygon(occ, traps[k])) for k in ("outer", "transition", "filter", "core")]
    pts = [occ.addPoint(x, y, 0.0) for x, y in points.values()]
    _, out_map = occ.fragment(inputs, [(0, p) for p in pts])
    occ.synchronize()
    kids = [{t for d, t in m if d == 2} for m in out_map[:4]]
    zone_surfaces = {
        "core": kids[3],
        "filter": kids[2] - kids[3],
        "transition": kids[1] - kids[2],
        "rockfill": kids[0] - kids[1],
    }
    for name, tag in ZONES.items():
        gmsh.model.addPhysicalGroup(2, sorted(zone_surfaces[name]), tag, name=name)
    surfaces = [(2, t) for t in sorted(kids[0])]
    curves = [c for _, c in gmsh.model.getBoundary(surfaces, combined=True, oriented=False)]
    named: dict[str, list[int]] = {k: [] for k in BOUNDARIES}
    for c in curves:
        xc, yc, _ = occ.getCenterOfMass(1, c)
        named[_boundary_name(xc, yc, s)].append(c)
    for name, tag in BOUNDARIES.items():
        gmsh.model.addPhysicalGroup(1, sorted(named[name]), tag, name=name)
    for (name, tag), m in zip(POINTS.items(), out_map[4:], strict=True):
        gmsh.model.addPhysicalGroup(0, [m[0][1]], tag, name=name)
    _mesh(gmsh, h, cell)


def _mesh(gmsh, h: float, cell: str) -> None:
    """Set segment counts and algorithms, then mesh in 2-D (see the module docstring)."""
    h_gen = 2.0 * h if cell == "quadrilateral" else h
    for _, c in gmsh.model.getEntities(1):
        n = max(1, round(gmsh.model.occ.getMass(1, c) / h_gen))
        gmsh.model.mesh.setTransfiniteCurve(c, n + 1)
    gmsh.option.setNumber("Mesh.MeshSizeMin", h_gen)
    gmsh.option.setNumber("Mesh.MeshSizeMax", h_gen)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)
    # Frontal-Delaunay (6) for triangles and mixed (leaves ~20 % triangles, as the thesis);
    # Frontal-Delaunay for quads (8) before the subdivision to all-quadrilaterals
    gmsh.option.setNumber("Mesh.Algorithm", 8 if cell == "quadrilateral" else 6)
    gmsh.option.setNumber("Mesh.RecombineAll", 0 if cell == "triangle" else 1)
    gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 1)  # Blossom
    gmsh.option.setNumber("Mesh.SubdivisionAlgorithm", 1 if cell == "quadrilateral" else 0)
    gmsh.model.mesh.generate(2)
    if cell == "quadrilateral":
        # smooth the subdivided mesh (surface nodes only; curve nodes stay on their lines):
        # raises the worst scaled Jacobian at the default size from 0.04 to 0.07
        gmsh.model.mesh.optimize("Laplace2D", niter=5)
