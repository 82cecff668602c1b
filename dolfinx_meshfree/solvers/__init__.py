"""solvers stage of dolfinx_meshfree."""

from dolfinx_meshfree.solvers.newmark import (
    Newmark,
    TangentCoefficients,
    gn11_correct,
    gn11_predict,
    gn22_correct,
    gn22_predict,
    initial_acceleration,
    mass_equation_scale,
    tangent_coefficients,
)
from dolfinx_meshfree.solvers.time_curves import Constant, Ramp, Tabulated

__all__ = [
    "Constant",
    "Newmark",
    "Ramp",
    "Tabulated",
    "TangentCoefficients",
    "gn11_correct",
    "gn11_predict",
    "gn22_correct",
    "gn22_predict",
    "initial_acceleration",
    "mass_equation_scale",
    "tangent_coefficients",
]
