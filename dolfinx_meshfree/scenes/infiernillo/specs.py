"""Units, admissible ranges and meanings of the El Infiernillo scene's ``--set`` keys.

The generic checker :func:`dolfinx_meshfree.params.check_values` reads :data:`SPECS` (keyed by
the field names of ``case.Parameters``) through :func:`dolfinx_meshfree.scenes.scene_specs`;
:func:`check` holds the checks that need several keys or a file's content (record PGA), run as
the scene's ``check_inputs``; :data:`PLAUSIBILITY` is the scene's displacement guard.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dolfinx_meshfree.errors import InputError

__all__ = ["MAX_PGA_G", "PLAUSIBILITY", "SPECS", "check"]

#: Largest credible peak ground acceleration [g] (the largest recorded are ~3-4 g); above it
#: the record's unit is almost surely wrong (a cm/s^2 file read as g is ~980x too strong).
MAX_PGA_G = 4.0

SPECS: dict[str, dict[str, Any]] = {
    "level": {"range": "[0, 6]", "meaning": "mesh level: 0 = thesis-like (379 nodes), +1 halves"},
    "mesh_size": {"unit": "m", "range": "[0, 200]",
                  "meaning": "element size (0: from level; tiny sizes meet the node guard)"},
    "cell": {"meaning": "cell type of the section mesh"},
    "dm": {"meaning": "DM monitoring point: downstream crest edge or mid downstream face"},
    "duration": {"unit": "s", "range": "(0, 3600]", "meaning": "shaking simulated (thesis 20)"},
    "dt": {"unit": "s", "range": "(0, 10]", "meaning": "time step (thesis 0.02 s, 1000 steps)"},
    "component": {"meaning": "record components applied (thesis: both)"},
    "record": {"meaning": "synthetic (shipped stand-in) or a two-column file t, a",
               "file": "record", "special": ("synthetic",)},
    "record_unit": {"meaning": "unit of the acceleration column of record (cm/s^2: m/s2 "
                               "with record_scale=0.01)"},
    "law": {"meaning": "constitutive law of the zones"},
    "stiffness_unit": {"unit": "Pa", "range": "(0, 1e12]",
                       "meaning": "Pa per Table 4.1 stiffness unit (study dam-modes)"},
    "hujeux_tangent": {"meaning": "Hujeux tangent operator"},
    "law_integration": {"meaning": "Hujeux integration: explicit sub-steps or implicit "
                        "backward Euler with its algorithmic tangent (docs/hujeux.md)"},
    "hujeux_reversal": {"meaning": "implicit Hujeux: cyclic reversal decided within the step "
                        "(now) or at its end from the committed state (lagged, docs/hujeux.md "
                        "§7.1)"},
    "hujeux_returns": {"meaning": "implicit Hujeux: return of a cyclic mechanism to its "
                       "monotonic surface within the step (now) or at the update's end (lagged, "
                       "docs/hujeux.md §7.1)"},
    "hujeux_substeps": {"meaning": "implicit Hujeux: accuracy sub-step count taken by every "
                        "update or once per global step (docs/hujeux.md §7.1)"},
    "rate": {"meaning": "stress rate (small: small strain)"},
    "drainage": {"meaning": "drained, or coupled u-p with per-zone permeability"},
    "base": {"meaning": "rigid base, or compliant Lysmer-Kuhlemeyer rock base"},
    "reservoir": {"meaning": "hydrostatic water load on the upstream face"},
    "reservoir_level": {"unit": "m", "range": "(0, 143)", "meaning": "water height above base"},
    "permeability_factor": {"range": "(0, 1e6]",
                            "meaning": "coupled: factor on every zone's conductivity"},
    "fluid_compressibility": {"unit": "1/Pa", "range": "[0, 1e-3]",
                              "meaning": "coupled: beta_w of water (4.5e-10)"},
    "record_scale": {"range": "[0, 100]", "meaning": "factor on the record (0: no input)"},
    "rock_density": {"unit": "kg/m^3", "range": "(0, 1e5]",
                     "meaning": "compliant base: rock density"},
    "rock_vs": {"unit": "m/s", "range": "(0, 1e5]", "meaning": "compliant base: rock S-wave"},
    "rock_vp": {"unit": "m/s", "range": "(0, 1e5]",
                "meaning": "compliant base: rock P-wave speed (> rock_vs)"},
    "lifts": {"range": "[1, 200]", "meaning": "construction layers"},
    "ocr": {"range": "[1, 1e3]", "meaning": "Hujeux start: over-consolidation ratio on p_c "
                                            "(1: on the surfaces)"},
    "soft": {"range": "(0, 1)", "meaning": "stiffness factor of not-yet-placed layers"},
    "p_floor": {"unit": "Pa", "range": "(0, 1e9]", "meaning": "|p'| floor of construction moduli"},
    "rayleigh": {"range": "[0, 1e3]", "length": 2,
                 "meaning": "Rayleigh alpha [1/s], beta [s] (2 % at 2 and 6 Hz)"},
    "newton": {"meaning": "full or modified Newton"},
    "mass": {"meaning": "mass matrix: consistent, lumped (row sum; HRZ for quadratic FE) "
                     "or lumped-hrz (docs/performance.md)"},
    "tol": {"range": "(0, 1)", "meaning": "relative Newton tolerance"},
    "max_iterations": {"range": "[1, 1000]", "meaning": "Newton iterations before halving"},
    "line_search": {"range": "[0, 50]", "meaning": "backtracking halvings (0: off)"},
    "quad_degree": {"range": "0 or [1, 30]", "meaning": "Gauss degree (0: 2 for fem-q1, else 4)"},
    "methods": {"meaning": "compare several methods in one run (default: --method)"},
    "checkpoint": {"unit": "s", "range": "[0, 3600]", "needs_out": True,
                   "meaning": "write checkpoint_<method>.npz into --out at this time (0: none)"},
    "stop": {"unit": "s", "range": "[0, 3600]", "meaning": "stop at this time (0: duration)"},
    "restart": {"meaning": "continue from this checkpoint .npz", "file": "checkpoint"},
    "output_every": {"range": "[1, 1e6]", "meaning": "record histories every n steps"},
}


def check(p: Any) -> None:
    """Checks across keys and file contents, run with the ranges before any computation.

    Raises:
        InputError: a record whose peak acceleration times ``record_scale`` exceeds
            :data:`MAX_PGA_G` (a unit mistake), naming the keys that fix it.
    """
    if p.record_scale == 0:
        return
    from dolfinx_meshfree import seismic

    if p.record == "synthetic":
        rec = seismic.shipped_record()
    else:
        rec = seismic.load_record(p.record, p.record_unit, dt=None)
    pga = float(np.max(np.abs(rec.a))) * p.record_scale / seismic.G
    if pga <= MAX_PGA_G:
        return
    raw = float(np.max(np.abs(rec.a))) / seismic.UNITS[p.record_unit]  # as written in the file
    gal = raw * 0.01 * p.record_scale / seismic.G  # PGA [g] if the file is in cm/s^2
    if p.record == "synthetic":  # the shipped record is in m/s^2 whatever record_unit says
        gal = np.inf
    fix = (
        "if the file is in cm/s^2 (gal), use --set record_unit=m/s2 --set record_scale="
        f"{0.01 * p.record_scale:g} (PGA {gal:.3g} g)" if gal <= MAX_PGA_G else
        f"check the file's unit, or scale it down with --set record_scale="
        f"{p.record_scale * MAX_PGA_G / pga / 2:.3g}"
    )
    raise InputError(
        f"record={p.record}: peak acceleration {pga:.3g} g (record_unit={p.record_unit}, "
        f"record_scale={p.record_scale:g}) is above {MAX_PGA_G:g} g, more than any recorded "
        f"earthquake: a unit mistake; {fix}"
    )

#: A displacement beyond the dam's height is a run-away solution (scenes.check_plausible).
PLAUSIBILITY = {
    "size": 145.0, "load": "record_scale", "metrics": ("crest_settlement", "dm_horizontal"),
    "hint": " (or check record and record_unit)",
}
