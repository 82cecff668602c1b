"""spaces stage of dolfinx_meshfree."""
