"""The one boundary-node finder: the vertex rule and the geometric rule agree on vertex clouds."""

import numpy as np
import pytest

from dolfinx_meshfree._host import dolfinx
from dolfinx_meshfree.scenes import load_scene
from dolfinx_meshfree.solvers.boundary import boundary_nodes, nodes_on_facets
from dolfinx_meshfree.spaces import make_space


class _Cloud:
    """A meshfree-like space that is only a node cloud (all boundary_nodes reads)."""

    def __init__(self, X):
        self.X = X

    def node_coordinates(self):
        return self.X


@pytest.mark.parametrize(
    ("scene", "over"),
    [("patch36", {"layout": "irregular"}), ("plate-hole", {}), ("column-consolidation", {})],
)
def test_vertex_and_geometric_rules_agree(scene, over):
    mod = load_scene(scene)
    p = mod.Parameters(**over) if over else mod.Parameters()
    tm = mod.mesh(p)
    mesh = tm.mesh
    X = mesh.geometry.x[:, : mesh.geometry.dim].copy()
    fdim = mesh.topology.dim - 1
    groups = [g for g, (dim, _) in tm.groups.items() if dim == fdim]
    assert groups
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(X))  # cloud numbered unlike the mesh: the geometric rule
    for g in groups:
        vertex = np.unique(dolfinx.mesh.entities_to_geometry(mesh, fdim, tm.facets(g)))
        np.testing.assert_array_equal(boundary_nodes(tm, _Cloud(X), g), vertex)
        np.testing.assert_array_equal(nodes_on_facets(mesh, tm.facets(g), X), vertex)
        found = boundary_nodes(tm, _Cloud(X[perm]), g)
        np.testing.assert_array_equal(np.sort(perm[found]), vertex)


def test_fe_spaces_get_their_dofs():
    mod = load_scene("patch36")
    tm = mod.mesh(mod.Parameters())
    fe = make_space("fem-p1", tm.mesh)
    x = fe.node_coordinates()[:, 0]
    nodes = boundary_nodes(tm, fe, "left")
    np.testing.assert_array_equal(nodes, np.flatnonzero(np.abs(x - x.min()) < 1e-12))
