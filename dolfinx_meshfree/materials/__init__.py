"""Constitutive laws (pure pointwise updates) and the material-point driver.

Every law has ``initial_state(sigma0) -> state`` and
``update(sigma_n, state_n, d_eps) -> (sigma, tangent, new_state)`` (see ``hooke.py``).
"""

from dolfinx_meshfree.materials.driver import PATHS, run_controlled
from dolfinx_meshfree.materials.drucker_prager import DruckerPrager, drucker_prager_cone
from dolfinx_meshfree.materials.hooke import Hooke, isotropic_tensor, lame_parameters
from dolfinx_meshfree.materials.hujeux import (
    HUJEUX_KEYS,
    Hujeux,
    hujeux_data_path,
    hujeux_radii,
    load_hujeux_params,
)

__all__ = [
    "HUJEUX_KEYS",
    "PATHS",
    "DruckerPrager",
    "Hooke",
    "Hujeux",
    "drucker_prager_cone",
    "hujeux_data_path",
    "hujeux_radii",
    "isotropic_tensor",
    "lame_parameters",
    "load_hujeux_params",
    "run_controlled",
]
