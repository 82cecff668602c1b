"""Studies: ``dolfinx-meshfree study NAME [...]`` runs ``studies/NAME.py:main(argv)``.

A study module exposes ``main(argv: list[str]) -> int`` and raises
:class:`dolfinx_meshfree.errors.InputError` for bad input (the CLI maps it to exit 2).
"""
