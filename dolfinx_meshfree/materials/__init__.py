"""Constitutive laws (pure pointwise updates) and the material-point driver."""

from dolfinx_meshfree.materials.drucker_prager import DruckerPrager, drucker_prager_cone
from dolfinx_meshfree.materials.hooke import Hooke, isotropic_tensor, lame_parameters

__all__ = ["DruckerPrager", "Hooke", "drucker_prager_cone", "isotropic_tensor", "lame_parameters"]
