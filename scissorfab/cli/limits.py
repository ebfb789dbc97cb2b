"""Limits every command applies to its options, so that no flag asks for unbounded work."""

from __future__ import annotations

from ..errors import Code, Problem
from ..io.design_rules import MAX_SAMPLES

__all__ = ["MAX_SAMPLES", "check_samples", "LIMITS_HELP"]

LIMITS_HELP = (f"limits: --samples at most {MAX_SAMPLES:,} (as [optimize] samples); input "
               "files at most 10 MB and regular files only; structures at most 5,000 units")


def check_samples(value: int | None, *, least: int, error) -> None:
    """Refuse ``--samples`` outside ``least`` .. :data:`MAX_SAMPLES` with one line."""
    if value is None:
        return
    if value < least:
        raise error(Problem("--samples", f"must be at least {least}, got {value}", Code.VALUE))
    if value > MAX_SAMPLES:
        raise error(Problem(
            "--samples", f"must be at most {MAX_SAMPLES:,} (as [optimize] samples), "
                         f"got {value:,}", Code.VALUE))
