"""scenes stage of dolfinx_meshfree."""
