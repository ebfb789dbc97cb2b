"""Table cells that are safe where they are opened: spreadsheets and Markdown viewers.

A CSV cell that starts with ``=``, ``+``, ``-`` or ``@`` is run as a formula by
spreadsheet programs (``=HYPERLINK(...)`` in a material name, say); it is written with a
leading apostrophe, which they show as text. Numbers, negative ones included, are left as
they are. A Markdown table cell must not hold a ``|`` or a line break. A run of arm ids
is written compactly (:func:`compact_ids`) in both.
"""

from __future__ import annotations

__all__ = ["csv_cell", "md_cell", "compact_ids"]

_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def csv_cell(value):
    """``value`` as a CSV cell that no spreadsheet runs as a formula."""
    if isinstance(value, str) and value.startswith(_FORMULA_START) and not _is_number(value):
        return "'" + value
    return value


def md_cell(value) -> str:
    """``value`` as the text of one Markdown table cell."""
    text = str(value)
    return " ".join(text.replace("\\", "\\\\").replace("|", "\\|").split("\n")) \
        .replace("\r", " ")


def compact_ids(ids) -> str:
    """``ids`` in order, each run differing from its first only in the last character
    written once: ``S01U02A1 S01U02A2 S01U05A1`` -> ``S01U02A1/2 S01U05A1``."""
    runs: list = []
    for ident in ids:
        head = runs[-1][0] if runs else ""
        if head and len(ident) == len(head) > 1 and ident[:-1] == head[:-1]:
            runs[-1].append(ident[-1])
        else:
            runs.append([ident])
    return " ".join(run[0] + "".join("/" + c for c in run[1:]) for run in runs)
