"""materials stage of dolfinx_meshfree."""
