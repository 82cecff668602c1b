"""Simple shear of the unit square: Jaumann's oscillating shear stress vs Green-Naghdi.

x = X + gamma Y, y = Y with gamma = t (dt = 0.02 s, t_end = 10 s: gamma up to 10). Jaumann
gives sigma_xy = mu sin(gamma), which changes sign past gamma = pi [DAF 83] (thesis
L8518-8522); Green-Naghdi gives Dienes's monotone solution. ``stress_error`` is against the
closed form of the chosen rate (jaumann | green-naghdi; null otherwise); ``final_stress`` is
the mean sigma_xy at t_end [Pa]. E in kPa (default 250 kPa as in §4.2).
"""

from __future__ import annotations

from dataclasses import dataclass

from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.scenes._kinematics import (  # noqa: F401
    MESHFREE_DEFAULTS,
    REQUIRED_GROUPS,
    mesh,
    run_motion,
)
from dolfinx_meshfree.scenes._kinematics import Parameters as KinematicsParameters

NAME = "simple-shear"
SUMMARY = "simple shear to gamma = 10: Jaumann oscillates, Green-Naghdi does not; E in kPa"


@dataclass(frozen=True)
class Parameters(KinematicsParameters):
    """Scene parameters (``--set`` keys); gamma = t."""

    t_end: float = 10.0  # [s] (gamma = t)


def run(p, method, settings, out):
    """Drive the shear and compare sigma_xy with the rate's closed form."""
    E = p.E * 1e3
    ref = {
        "jaumann": lambda t: cf.simple_shear_stress_jaumann(t, E, p.nu),
        "green-naghdi": lambda t: cf.simple_shear_stress_green_naghdi(t, E, p.nu),
    }.get(p.rate)
    return run_motion(p, method, settings, out, cf.simple_shear_F, ref, NAME, component=(0, 1))
