"""Woodwork: straight slats cut from sheets (DXF cut list, nesting)."""
