"""Benchmarks: ``python -m dolfinx_meshfree.bench NAME [...]`` runs ``bench/NAME.py:main``."""
