"""physics stage of dolfinx_meshfree."""

from dolfinx_meshfree.physics.stress_update import RATES, StressUpdate, update_stress

__all__ = ["RATES", "StressUpdate", "update_stress"]
