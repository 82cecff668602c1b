"""Rigid full rotation of the unit square (thesis §4.2.3): an objectivity test.

x = R(2 pi t) X for t in [0, 1], 50 steps of 7.2 degrees (dt = 0.02 s), stress-free start:
every objective update keeps sigma = 0 (metrics ``stress_error`` relative to E) and the nodes
follow the rigid motion (``displacement_error``); ``rate=small`` reads the rotation as strain.
E in kPa (thesis: 250 kPa).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.scenes._kinematics import REQUIRED_GROUPS, mesh, run_motion  # noqa: F401

NAME = "rotation"
SUMMARY = "rigid full turn of the unit square in 50 steps (§4.2.3); E in kPa"


MESHFREE_DEFAULTS = {"support": 1.2}  # thesis h_max = 1.2 (node spacings)


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys); thesis values."""

    size: float = 1.0  # side [m]
    mesh_size: float = 1.0  # integration cells [m] (1: one cell)
    cell: Literal["triangle", "quadrilateral"] = "quadrilateral"
    nodes_per_side: int = 3  # meshfree node grid (thesis: 9 nodes)
    quad_degree: int = 2  # 2x2 Gauss on quadrilaterals
    E: float = 250.0  # Young's modulus [kPa]
    nu: float = 0.0
    rate: str = "jaumann"
    newton: Literal["full", "modified"] = "full"
    dt: float = 0.02  # [s]
    t_end: float = 1.0  # [s] (one turn)
    turns: float = 1.0


def run(p, method, settings, out):
    """Drive the rotation and compare with sigma = 0, u = (R - 1) X."""
    return run_motion(
        p, method, settings, out, lambda t: cf.rotation_F(t / p.t_end, p.turns),
        lambda t: np.zeros((len(t), 3, 3)), NAME,
    )
