"""Mesh pipeline: builders with named groups, shipped meshes regenerate identically."""

import gmsh
import numpy as np
import pytest

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshing import build, builders, read_msh
from dolfinx_meshfree.scenes import SCENES, load_scene, split_overrides
from dolfinx_meshfree.scenes._patch import MESHES


def msh_summary(path):
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.merge(str(path))
        tags, _, _ = gmsh.model.mesh.getNodes()
        groups = {gmsh.model.getPhysicalName(d, t): d for d, t in gmsh.model.getPhysicalGroups()}
        types, elem_tags, _ = gmsh.model.mesh.getElements(2)
        return len(tags), groups, sum(len(e) for e in elem_tags)
    finally:
        gmsh.finalize()


@pytest.mark.parametrize(
    "name", ["patch5", "patch36", "plate-hole", "column-dynamic", "column-consolidation"]
)
def test_shipped_mesh_regenerates(tmp_path, name):
    scene = load_scene(name)
    params, _ = split_overrides(scene, {})
    path = tmp_path / f"{name}.msh"
    scene.mesh(params, msh_path=path)
    assert msh_summary(path) == msh_summary(MESHES / f"{name}.msh")
    tm = read_msh(MESHES / f"{name}.msh", required=scene.REQUIRED_GROUPS)
    for g in scene.REQUIRED_GROUPS:
        n = tm.cells(g).size if tm.groups[g][0] == 2 else tm.facets(g).size
        assert n > 0


@pytest.mark.parametrize("cell", ["triangle", "quadrilateral"])
def test_plate_hole_groups_and_area(cell):
    from dolfinx_meshfree.quadrature import cell_quadrature, facet_quadrature

    tm = build(builders.plate_hole, radius=1.0, length=5.0, mesh_size=0.4, cell=cell)
    assert tm.mesh.topology.cell_type.name == cell
    q = cell_quadrature(tm.mesh, 2)
    assert q.w.sum() == pytest.approx(25 - np.pi / 4, rel=2e-3)  # polygonal hole
    hole = facet_quadrature(tm.mesh, tm.facets("hole"), 2)
    assert hole.w.sum() == pytest.approx(np.pi / 2, rel=2e-3)
    # outward normal of the domain on the hole points towards the centre
    assert np.all(np.einsum("qi,qi->q", hole.normal, hole.x) < 0)
    right = facet_quadrature(tm.mesh, tm.facets("right"), 2)
    assert np.allclose(right.normal, [1, 0]) and right.w.sum() == pytest.approx(5.0)


def test_column_quadrilaterals():
    tm = build(builders.column, height=10, width=1, mesh_size=1.0, cell="quadrilateral")
    assert tm.mesh.topology.index_map(2).size_global == 10
    assert tm.facets("top").size == 1 and tm.facets("left").size == 10


def test_bad_cell_and_size():
    with pytest.raises(InputError, match="cell"):
        build(builders.column, height=1, width=1, mesh_size=0.5, cell="hexagon")
    with pytest.raises(InputError, match="mesh_size"):
        build(builders.column, height=1, width=1, mesh_size=0.0, cell="triangle")


def test_missing_file_and_group(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_msh(tmp_path / "none.msh")
    path = tmp_path / "c.msh"
    build(builders.column, height=1, width=1, mesh_size=0.5, cell="triangle", msh_path=path)
    with pytest.raises(InputError, match="hole"):
        read_msh(path, required=["hole"])


def test_every_scene_has_parameters():
    for name in SCENES:
        scene = load_scene(name)
        assert scene.NAME == name and scene.REQUIRED_GROUPS
