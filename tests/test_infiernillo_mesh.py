"""El Infiernillo maximum section: counts, zones, areas, boundaries, monitoring points."""

from pathlib import Path

import numpy as np
import pytest

from dolfinx_meshfree import meshing
from dolfinx_meshfree._host import MPI, dolfinx
from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshing.infiernillo import (
    BOUNDARIES,
    POINTS,
    ZONES,
    infiernillo,
    level_mesh_size,
    locate_vertices,
    monitoring_points,
    polygon_area,
    section,
    zone_areas,
)

MSH = Path(__file__).resolve().parents[1] / "meshes" / "infiernillo.msh"


def _gmsh_counts(**kwargs):
    """(nodes, {gmsh element type: count}, min sine of a corner angle) from gmsh."""
    import gmsh

    gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)
    try:
        gmsh.model.add("t")
        infiernillo(gmsh, **kwargs)
        tags, x, _ = gmsh.model.mesh.getNodes()
        x = x.reshape(-1, 3)[:, :2]
        index = np.zeros(int(tags.max()) + 1, dtype=int)
        index[tags.astype(int)] = np.arange(len(tags))
        types, _, conn = gmsh.model.mesh.getElements(2)
        counts = {int(t): len(c) // (3 if t == 2 else 4) for t, c in zip(types, conn, strict=True)}
        worst = np.inf
        for t, c in zip(types, conn, strict=True):
            p = x[index[c.astype(int)].reshape(-1, 3 if t == 2 else 4)]  # (ncells, k, 2)
            e_next = np.roll(p, -1, axis=1) - p
            e_prev = p - np.roll(p, 1, axis=1)
            cross = e_prev[..., 0] * e_next[..., 1] - e_prev[..., 1] * e_next[..., 0]
            norm = np.linalg.norm(e_prev, axis=2) * np.linalg.norm(e_next, axis=2)
            worst = min(worst, float((cross / norm).min()))  # sin(corner angle) > 0: convex
        return len(tags), counts, worst
    finally:
        gmsh.finalize()


def test_default_counts_near_thesis():
    # thesis Fig. 4.31-4.32: 384 nodes, 389 cells (311 quadrilaterals + 78 triangles).
    # Tolerance: nodes within 5 %; cells within 5 % for the mixed mesh. An all-quad mesh
    # with 384 nodes has fewer cells (Euler), so for it we require 300-389 cells.
    nodes, counts, worst = _gmsh_counts(cell="mixed")
    assert abs(nodes - 384) <= 0.05 * 384
    assert abs(sum(counts.values()) - 389) <= 0.05 * 389
    assert counts[2] > 0 and counts[3] > counts[2]  # quad-dominant, some triangles
    assert worst > 0
    nodes, counts, worst = _gmsh_counts()
    assert abs(nodes - 384) <= 0.05 * 384
    assert set(counts) == {3} and 300 <= counts[3] <= 389


def test_quadrilateral_mesh_all_quad_and_valid():
    for h in (level_mesh_size(0), level_mesh_size(1), 9.0):
        _, counts, worst = _gmsh_counts(cell="quadrilateral", mesh_size=h)
        assert set(counts) == {3}, f"triangles left at mesh_size={h}: {counts}"
        assert worst > 0.05, f"non-convex, inverted or degenerate cell at mesh_size={h}"


def test_finer_level_has_about_four_times_the_cells():
    _, c0, _ = _gmsh_counts(mesh_size=level_mesh_size(0))
    _, c1, _ = _gmsh_counts(mesh_size=level_mesh_size(1))
    assert 3.0 < c1[3] / c0[3] < 5.0


@pytest.mark.parametrize("cell", ["quadrilateral", "triangle"])
def test_zones_areas_boundaries_points(cell):
    tm = meshing.build(infiernillo, cell=cell)
    tm.require([*ZONES, *BOUNDARIES, *POINTS])
    assert {n: tm.groups[n] for n in ZONES} == {n: (2, t) for n, t in ZONES.items()}
    import ufl

    dx = ufl.Measure("dx", domain=tm.mesh, subdomain_data=tm.cell_tags)
    s = section()
    exact = zone_areas(s)
    # outer polygon area from its vertices, independently of the zone construction
    x0, x1 = -5.0 - 1.9 * 145.0, 5.0 + 1.9 * 145.0
    outer = polygon_area(np.array([[x0, 0], [x1, 0], [5.0, 145.0], [-5.0, 145.0]]))
    assert outer == pytest.approx(0.5 * (x1 - x0 + 10.0) * 145.0)
    comm = tm.mesh.comm
    total = 0.0
    for name, tag in ZONES.items():
        assert comm.allreduce(tm.cells(name).size) > 0
        area = comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx(tag))))
        assert area == pytest.approx(exact[name], rel=1e-10)
        total += area
    assert total == pytest.approx(outer, rel=1e-12)
    # zone areas by hand: trapezoids (b + t)/2 * 143 m
    assert exact["core"] == pytest.approx((80 + 5) / 2 * 143)
    assert exact["filter"] == pytest.approx(2 * (10 + 2) / 2 * 143)
    # boundary facets lie where their names say
    x = tm.mesh.geometry.x
    for name, test in {
        "base": lambda p: np.isclose(p[:, 1], 0),
        "crest": lambda p: np.isclose(p[:, 1], 145),
        "upstream_face": lambda p: np.isclose(p[:, 0], -5 - 1.9 * (145 - p[:, 1])),
        "downstream_face": lambda p: np.isclose(p[:, 0], 5 + 1.9 * (145 - p[:, 1])),
    }.items():
        facets = tm.facets(name)
        assert comm.allreduce(facets.size) > 0
        verts = dolfinx.mesh.entities_to_geometry(tm.mesh, 1, facets).ravel()  # geometry nodes
        assert np.all(test(x[verts])), name
    lengths = {"base": x1 - x0, "crest": 10.0}
    for name, length in lengths.items():
        ds = ufl.Measure("ds", domain=tm.mesh, subdomain_data=tm.facet_tags)
        got = comm.allreduce(
            dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * ds(BOUNDARIES[name])))
        )
        assert got == pytest.approx(length)
    # monitoring points are mesh vertices at the documented coordinates
    pts = monitoring_points()
    assert pts == {"CC": (0.0, 145.0), "DM": (5.0, 145.0)}
    assert _found_on_some_rank(tm, pts) == {"CC": True, "DM": True}
    if comm.size == 1:
        idx = locate_vertices(x, pts)
        assert np.allclose(x[idx["CC"], :2], [0, 145]) and np.allclose(x[idx["DM"], :2], [5, 145])


def _found_on_some_rank(tm, pts):
    """Whether each point is a mesh node on at least one rank."""
    x = tm.mesh.geometry.x[:, :2]
    here = {n: bool(np.any(np.all(np.isclose(x, p, atol=1e-9), axis=1))) for n, p in pts.items()}
    return {n: tm.mesh.comm.allreduce(v, op=MPI.LOR) for n, v in here.items()}


def test_dm_on_face_is_a_vertex():
    pts = monitoring_points(dm="face")
    assert pts["DM"] == pytest.approx((5 + 1.9 * 72.5, 72.5))
    tm = meshing.build(infiernillo, cell="triangle", dm="face")
    assert _found_on_some_rank(tm, pts) == {"CC": True, "DM": True}


def test_shipped_msh_loads_with_groups():
    tm = meshing.read_msh(MSH, required=[*ZONES, *BOUNDARIES, *POINTS])
    assert tm.mesh.topology.cell_type == dolfinx.mesh.CellType.quadrilateral
    assert abs(tm.mesh.geometry.index_map().size_global - 384) <= 0.05 * 384


@pytest.mark.parametrize(
    "kwargs",
    [
        {"cell": "hexahedron"},
        {"mesh_size": 0.0},
        {"transition_base": 70.0},
        {"transition_crest": 30.0},
        {"height": -1.0},
        {"dm": "toe"},
    ],
)
def test_bad_input_raises(kwargs):
    with pytest.raises(InputError):
        meshing.build(infiernillo, **kwargs)


def test_materials_toml_matches_zones_and_is_consistent():
    import tomllib
    from importlib import resources

    data = resources.files("dolfinx_meshfree") / "data"
    mat = tomllib.loads((data / "infiernillo_materials.toml").read_text())
    unit = mat["meta"]["stiffness_unit"]
    assert unit in mat["meta"]["stiffness_unit_candidates"]
    assert set(mat["zones"]) == set(ZONES)
    for name, z in mat["zones"].items():
        assert z["material"] == ZONES[name]
        assert (data / z["hujeux"]).is_file()
        lo, hi = z["density_range"]
        assert lo <= z["density"] <= hi and 1500 < z["density"] < 2500  # kg/m^3
        lo, hi = z["hydraulic_conductivity_range"]
        assert lo <= z["hydraulic_conductivity"] <= hi < 1.0  # m/s
        k, g = z["bulk_modulus"], z["shear_modulus"]
        assert k == pytest.approx(unit * z["table41_K_i"]) and g == pytest.approx(
            unit * z["table41_G_i"]
        )
        assert z["poisson_ratio"] == pytest.approx((3 * k - 2 * g) / (2 * (3 * k + g)), abs=1e-4)
