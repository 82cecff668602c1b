"""Rigid full rotation of the unit square (thesis §4.2.3): an objectivity test.

x = R(2 pi t) X for t in [0, 1], 50 steps of 7.2 degrees (dt = 0.02 s), stress-free start:
every objective update keeps sigma = 0 (metrics ``stress_error`` relative to E) and the nodes
follow the rigid motion (``displacement_error``); ``rate=small`` reads the rotation as strain.
E in kPa (thesis: 250 kPa).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dolfinx_meshfree.params import spec
from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.scenes._kinematics import (  # noqa: F401
    MESHFREE_DEFAULTS,
    REQUIRED_GROUPS,
    mesh,
    run_motion,
)
from dolfinx_meshfree.scenes._kinematics import Parameters as KinematicsParameters

NAME = "rotation"
SUMMARY = "rigid full turn of the unit square in 50 steps (§4.2.3); E in kPa"


@dataclass(frozen=True)
class Parameters(KinematicsParameters):
    """Scene parameters (``--set`` keys); t_end = 1 s is one turn."""

    turns: float = spec(1.0, "-", "[-100, 100]", "full turns of the rigid rotation")


def run(p, method, settings, out):
    """Drive the rotation and compare with sigma = 0, u = (R - 1) X."""
    return run_motion(
        p, method, settings, out, lambda t: cf.rotation_F(t / p.t_end, p.turns),
        lambda t: np.zeros((len(t), 3, 3)), NAME,
    )
