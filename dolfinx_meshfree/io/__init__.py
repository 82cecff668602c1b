"""io stage of dolfinx_meshfree."""
