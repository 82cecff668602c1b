"""Bi-axial extension of the unit square (thesis §4.2.2, (4.2)-(4.4)).

x = (1 + t) X, y = (1 + t) Y, t in [0, 1] (2 % strain per step, dt = 0.02 s); closed form
sigma_xx = sigma_yy = 2 (lambda + mu) ln(1 + t). Jaumann / ul-plain are first order in dt,
hughes-winget / green-naghdi second order. E in kPa (thesis: 250 kPa).
"""

from __future__ import annotations

from dolfinx_meshfree.physics import closed_forms as cf
from dolfinx_meshfree.scenes._kinematics import (  # noqa: F401
    MESHFREE_DEFAULTS,
    REQUIRED_GROUPS,
    Parameters,
    mesh,
    run_motion,
)

NAME = "biaxial"
SUMMARY = "bi-axial extension of the unit square, 2 %/step (§4.2.2); E in kPa"


def run(p, method, settings, out):
    """Drive the extension and compare with (4.4)."""
    return run_motion(
        p, method, settings, out, cf.biaxial_F, lambda t: cf.biaxial_stress(t, p.E * 1e3, p.nu),
        NAME,
    )
