"""h-p clouds (placeholder registry)."""

from __future__ import annotations

METHODS: dict = {}
