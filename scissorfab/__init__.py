"""scissorfab: design planar deployable objects from scissor linkages, and make them.

The whole job is one call, :func:`build`; the solver core is :mod:`scissorfab.core`.
"""

__version__ = "0.1.0"

__all__ = ["__version__", "build", "design_structure"]


def __getattr__(name):
    # Lazy, so that ``import scissorfab`` (and ``scissorfab --version``) loads no CAD package.
    if name in ("build", "design_structure", "Result"):
        from . import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'scissorfab' has no attribute {name!r}")
