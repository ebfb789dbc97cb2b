"""The atomic writers, at home in :mod:`scissorfab.atomic` (below every subpackage, so that
fab writes files without importing io); the names are kept here for existing imports."""

from __future__ import annotations

from ..atomic import atomic_path, write_bytes, write_text

__all__ = ["atomic_path", "write_text", "write_bytes"]
