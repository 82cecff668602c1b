"""Constant-volume extension-compression of the unit square (thesis §4.2.4, (4.7)-(4.9)).

x = (1 + t) X, y = Y / (1 + t), t in [0, 1], dt = 0.02 s; closed form (Jaumann, Green-Naghdi,
Hughes-Winget) sigma_xx = -sigma_yy = 2 mu ln(1 + t); ``rate=ul-plain`` is compared with the
Truesdell closed form, ``tl-incremental`` with St Venant-Kirchhoff. E in kPa (thesis: 250 kPa).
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

NAME = "isochoric"
SUMMARY = "isochoric extension-compression of the unit square (§4.2.4); E in kPa"


def run(p, method, settings, out):
    """Drive the isochoric motion and compare with (4.9) (or the rate's own closed form)."""
    E = p.E * 1e3
    if p.rate == "ul-plain":
        ref = lambda t: cf.isochoric_stress_truesdell(t, E, p.nu)  # noqa: E731
    elif p.rate == "tl-incremental":
        ref = lambda t: cf.st_venant_kirchhoff_stress(cf.isochoric_F(t), E, p.nu)  # noqa: E731
    elif p.rate == "small":
        ref = None
    else:
        ref = lambda t: cf.isochoric_stress(t, E, p.nu)  # noqa: E731
    return run_motion(p, method, settings, out, cf.isochoric_F, ref, NAME)
