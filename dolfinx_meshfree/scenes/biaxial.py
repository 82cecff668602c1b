"""Bi-axial extension of the unit square (thesis §4.2.2, (4.2)-(4.4)).

x = (1 + t) X, y = (1 + t) Y, t in [0, 1] (2 % strain per step, dt = 0.02 s); closed form
sigma_xx = sigma_yy = 2 (lambda + mu) ln(1 + t). Jaumann / ul-plain are first order in dt,
hughes-winget / green-naghdi second order. E in kPa (thesis: 250 kPa).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.scenes._kinematics import REQUIRED_GROUPS, mesh, run_motion  # noqa: F401

NAME = "biaxial"
SUMMARY = "bi-axial extension of the unit square, 2 %/step (§4.2.2); E in kPa"


MESHFREE_DEFAULTS = {"support": 1.2}  # thesis h_max = 1.2 (node spacings)


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys); thesis values."""

    size: float = 1.0  # side [m]
    mesh_size: float = 1.0  # integration cells [m] (1: one cell)
    cell: Literal["triangle", "quadrilateral"] = "quadrilateral"
    nodes_per_side: int = 3  # meshfree node grid (thesis: 9 nodes)
    quad_degree: int = 2
    E: float = 250.0  # Young's modulus [kPa]
    nu: float = 0.0
    rate: str = "jaumann"
    newton: Literal["full", "modified"] = "full"
    dt: float = 0.02  # [s]
    t_end: float = 1.0  # [s]


def run(p, method, settings, out):
    """Drive the extension and compare with (4.4)."""
    return run_motion(
        p, method, settings, out, cf.biaxial_F, lambda t: cf.biaxial_stress(t, p.E * 1e3, p.nu),
        NAME,
    )
