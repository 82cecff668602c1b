"""meshfree stage of dolfinx_meshfree."""
