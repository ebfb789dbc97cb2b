"""scissorfab: design planar deployable objects from scissor linkages, and make them.

The whole job is one call, :func:`build`; the solver core is :mod:`scissorfab.core`.
"""

import sys

__version__ = "0.1.0"

__all__ = ["__version__", "build", "design_structure"]


def __getattr__(name):
    # Lazy, so that ``import scissorfab`` (and ``scissorfab --version``) loads no CAD package.
    if name in ("build", "design_structure", "Result"):
        from . import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'scissorfab' has no attribute {name!r}")


def _show_structures_in_notebooks() -> None:
    """Let IPython and Jupyter show a Structure as a picture of its t = 0 pose.

    Registered by the class's name, so that nothing is imported until a structure is
    shown, and only in an IPython session; the drawing is :mod:`scissorfab.viz.drawing`,
    which the core (where Structure lives) does not import.
    """
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None else None
    if shell is None:
        return

    def svg(structure) -> str:
        from .viz.drawing import structure_svg

        return structure_svg(structure)

    shell.display_formatter.formatters["image/svg+xml"].for_type_by_name(
        "scissorfab.core.model.structure", "Structure", svg)


_show_structures_in_notebooks()
