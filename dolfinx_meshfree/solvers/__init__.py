"""solvers stage of dolfinx_meshfree."""
