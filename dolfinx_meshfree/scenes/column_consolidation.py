"""Saturated elastic column, drained top, impermeable base: Terzaghi (thesis §4.3.1.2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from dolfinx_meshfree.scenes._column import REQUIRED_GROUPS, mesh, run  # noqa: F401

NAME = "column-consolidation"
SUMMARY = "saturated column H=30 m, Terzaghi consolidation (§4.3.1.2) [mesh only for now]"


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys); thesis values."""

    height: float = 30.0  # H [m]
    width: float = 3.0  # [m]
    mesh_size: float = 1.5  # [m]
    cell: Literal["triangle", "quadrilateral"] = "quadrilateral"
    E: float = 30.0e6  # [Pa]
    nu: float = 0.2
    rho_sat: float = 2190.0  # [kg/m^3]
    n0: float = 0.3  # initial porosity
    rho_w: float = 1000.0  # [kg/m^3]
    conductivity: float = 1.0e-6  # hydraulic conductivity K [m/s] (converted once at input)
