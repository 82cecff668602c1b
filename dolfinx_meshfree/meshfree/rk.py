"""RKM family (placeholder registry; filled in below)."""

from __future__ import annotations

METHODS: dict = {}
