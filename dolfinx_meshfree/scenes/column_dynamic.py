"""Drained elastic column under a surface load: wave propagation (thesis §4.3.1.1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from dolfinx_meshfree.scenes._column import REQUIRED_GROUPS, mesh, run  # noqa: F401

NAME = "column-dynamic"
SUMMARY = "drained elastic column H=10 m, surface load, wave (§4.3.1.1) [mesh only for now]"


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys); thesis values."""

    height: float = 10.0  # H [m]
    width: float = 1.0  # [m]
    mesh_size: float = 1.0  # [m]
    cell: Literal["triangle", "quadrilateral"] = "quadrilateral"
    E: float = 1.0e6  # [Pa]
    nu: float = 0.4
    rho: float = 1820.0  # [kg/m^3]
    load: float = 0.2  # surface load P [kPa] (thesis: 0.2 and 10 kPa)
    dt: float = 0.01  # [s]
