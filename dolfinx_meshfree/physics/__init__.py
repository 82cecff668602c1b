"""physics stage of dolfinx_meshfree."""

from dolfinx_meshfree.physics.biot import (
    BiotParameters,
    FieldTangent,
    PointForms,
    darcy_mobility,
    mass_forms,
    momentum_forms,
)
from dolfinx_meshfree.physics.material_point import MaterialPointHistory, drive
from dolfinx_meshfree.physics.stress_update import RATES, StressUpdate, update_stress

__all__ = [
    "RATES",
    "BiotParameters",
    "FieldTangent",
    "MaterialPointHistory",
    "PointForms",
    "StressUpdate",
    "darcy_mobility",
    "drive",
    "mass_forms",
    "momentum_forms",
    "update_stress",
]
