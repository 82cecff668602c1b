"""Shared mesh of the soil-column scenes (thesis §4.3.1): a plane-strain column on a rigid base."""

from __future__ import annotations

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.meshing import build, builders

REQUIRED_GROUPS = ("domain", "bottom", "top", "left", "right")


def mesh(p, msh_path=None):
    """Structured column [0, width] x [0, height] with cells of size ``mesh_size``."""
    return build(
        builders.column, height=p.height, width=p.width, mesh_size=p.mesh_size, cell=p.cell,
        msh_path=msh_path,
    )


def run(p, method, settings, out):
    """The dynamic u-p solver is not wired to this scene yet (see README, Limitations)."""
    raise InputError(
        "this column scene has its mesh (`dolfinx-meshfree mesh`) but no `run` yet: the dynamic "
        "u-p solver is still being integrated (README, Limitations)"
    )
