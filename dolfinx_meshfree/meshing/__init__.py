"""meshing stage of dolfinx_meshfree."""
