"""Admissible values of the Hujeux law's parameters (materials/hujeux.py, docs/hujeux.md §8).

A leaf: the checks read the law's fields only, so the law and the parameter loader both use
them without an import circle.
"""

from __future__ import annotations

import math
from typing import Any

from dolfinx_meshfree.errors import InputError

__all__ = ["HUJEUX_KEYS", "validate_hujeux"]

#: TOML keys: lower-cased code_aster keywords (Pa, degrees, code_aster signs).
HUJEUX_KEYS = (
    "k", "g", "n", "beta", "d", "b", "phi", "angdil", "pco", "pref", "amon", "acyc", "cmon",
    "ccyc", "rd_ela", "ri_ela", "rd_cyc", "ri_cyc", "rhys", "rmob", "xm", "dila", "ptrac",
    "xkimin",
)  # fmt: skip

def validate_hujeux(law: Any) -> None:
    """Check a :class:`~dolfinx_meshfree.materials.hujeux.Hujeux`'s values and signs.

    Raises:
        InputError: naming the value and the fix.
    """

    def bad(msg: str) -> None:
        raise InputError(f"Hujeux parameters: {msg}")

    for key in HUJEUX_KEYS:
        v = getattr(law, key)
        if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
            bad(f"{key} = {v!r} is not a finite number.")
    if law.phi < 0 or law.angdil < 0 or law.beta < 0:
        bad(
            f"phi = {law.phi}, angdil = {law.angdil}, beta = {law.beta}: negative values look like "
            "the psd sign convention; give code_aster signs (phi, angdil, beta > 0)."
        )
    if law.pco >= 0 or law.pref >= 0:
        bad(
            f"pco = {law.pco} Pa, pref = {law.pref} Pa: give code_aster signs, pressures negative "
            "in compression (e.g. pref = -1e6)."
        )
    if law.k <= 0 or law.g <= 0:
        bad(f"k = {law.k}, g = {law.g}: moduli must be > 0 (Pa, at p_ref).")
    if law.k < 1e3 or law.g < 1e3:
        bad(f"k = {law.k}, g = {law.g}: moduli look like MPa; the files are in Pa.")
    if abs(law.pref) < 1e2:
        bad(f"pref = {law.pref}: looks like MPa; give Pa (e.g. -1e6).")
    if not 0.0 <= law.n < 1.0:
        bad(f"n = {law.n}: give 0 <= n < 1.")
    if not 0.0 < law.phi < 90.0 or not 0.0 <= law.angdil < 90.0:
        bad(f"phi = {law.phi}, angdil = {law.angdil}: give angles in degrees in (0, 90).")
    if not 0.0 <= law.b <= 1.0:
        bad(f"b = {law.b}: give 0 <= b <= 1.")
    if law.beta == 0 or law.d <= 0:
        bad(f"beta = {law.beta}, d = {law.d}: both must be > 0.")
    for key in ("amon", "acyc", "cmon", "ccyc", "xm"):
        if getattr(law, key) <= 0:
            bad(f"{key} = {getattr(law, key)} must be > 0.")
    if law.acyc > law.amon:
        bad(f"acyc = {law.acyc} > amon = {law.amon}: the cyclic modulus must be <= monotonic.")
    for key in ("rd_ela", "ri_ela", "rd_cyc", "ri_cyc"):
        if not 0.0 < getattr(law, key) < 1.0:
            bad(f"{key} = {getattr(law, key)}: give a radius in (0, 1).")
    for key in ("rd_ela", "rd_cyc"):
        if getattr(law, key) >= law.rhys:
            bad(f"{key} = {getattr(law, key)} >= rhys = {law.rhys}: need r_el < r_hys.")
    if not law.rhys < law.rmob <= 1.0:
        bad(f"rhys = {law.rhys}, rmob = {law.rmob}: need r_hys < r_mob <= 1.")
    if law.dila < 0:
        bad(f"dila = {law.dila} must be >= 0.")
    if not 0.0 <= law.xkimin < 1.0:
        bad(f"xkimin = {law.xkimin}: give 0 <= xkimin < 1.")
    if law.ptrac < 0 or law.ptrac >= abs(law.pco):
        bad(f"ptrac = {law.ptrac} Pa: give 0 <= ptrac < |pco|.")
    if law.ccyc_factor <= 0 or law.substep_tol <= 0 or law.max_substeps < 1 or law.drift_tol <= 0:
        bad("ccyc_factor, substep_tol, drift_tol must be > 0 and max_substeps >= 1.")
    if not 0 < law.substep_floor <= 1:
        bad(f"substep_floor = {law.substep_floor}: give a fraction of |p_ref| in (0, 1].")
    if law.tangent not in ("continuum", "elastic"):
        bad(f"tangent = {law.tangent!r}: use 'continuum' or 'elastic'.")
    if law.backend not in ("numba", "reference"):
        bad(f"backend = {law.backend!r}: use 'numba' or 'reference'.")
    if law.integration not in ("implicit", "explicit"):
        bad(f"integration = {law.integration!r}: use 'implicit' or 'explicit'.")
    if law.freeze not in ("all", "memory"):
        bad(f"freeze = {law.freeze!r}: use 'all' or 'memory'.")
    if law.reversal not in ("now", "lagged"):
        bad(f"reversal = {law.reversal!r}: use 'now' or 'lagged'.")
    if law.returns not in ("now", "lagged"):
        bad(f"returns = {law.returns!r}: use 'now' or 'lagged'.")
    if law.substeps not in ("update", "step"):
        bad(f"substeps = {law.substeps!r}: use 'update' or 'step'.")
    if law.init_pc not in ("error", "harden"):
        bad(f"init_pc = {law.init_pc!r}: use 'error' or 'harden'.")
