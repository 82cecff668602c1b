"""physics stage of dolfinx_meshfree."""
