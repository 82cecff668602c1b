"""Dispatch ``python -m dolfinx_meshfree.bench NAME [args]`` to ``dolfinx_meshfree.bench.NAME``."""

from __future__ import annotations

import importlib
import pkgutil
import sys

import dolfinx_meshfree.bench as _bench


def main(argv: list[str] | None = None) -> int:
    """Run one benchmark module's ``main(argv)``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    names = sorted(
        m.name for m in pkgutil.iter_modules(_bench.__path__) if not m.name.startswith("_")
    )
    if not argv or argv[0] not in names:
        print(
            f"usage: python -m dolfinx_meshfree.bench {{{'|'.join(names)}}} [...]", file=sys.stderr
        )
        return 2
    module = importlib.import_module(f"dolfinx_meshfree.bench.{argv[0]}")
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
