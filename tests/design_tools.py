"""The scripts in designs/tools/, loaded as modules (they are not part of the package)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

TOOLS = Path(__file__).resolve().parent.parent / "designs" / "tools"


def load_tool(name: str):
    """designs/tools/<name>.py as a module, registered under ``name`` once."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, TOOLS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def paper_design(name: str, *, scissor: bool = False, **sizing):
    """A make_paper_designs pair (``design_<name>``) at another sizing, as a Design.

    ``scissor`` drops the pair's own ``[topology]`` (the star shelf's line chain), so that
    the sizing's u0 and e0 give the paper's construction.
    """
    from scissorfab.io.design_file import parse_design

    mpd = load_tool("make_paper_designs")
    traced = getattr(mpd, f"design_{name}")()
    if scissor:
        traced.tables.pop("topology", None)
    design = mpd.finish(traced, mpd.Sizing(**sizing))
    return parse_design(mpd.to_toml(design))
