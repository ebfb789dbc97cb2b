"""A design's construction (paper §5), sized for its parts: the first stage of the build.

:func:`construct_design` runs the topology construction with the design's ``[topology]``
keys and names the design key in its errors; for prints, :func:`construct_and_fit` also
measures what the parts need (:mod:`.fitting`) and :func:`fit_to_parts` scales a design
until they fit (``scissorfab build --fit``).
"""

from __future__ import annotations

from .errors import Code, Problem, TopologyError
from .io.design_file import default_design_path, load_design  # noqa: F401 (re-exported)

__all__ = ["default_design_path", "load_design", "construct_design", "construct_and_fit",
           "fit_as_drawn", "fit_to_parts"]


#: Core option names that are ``[topology]`` keys of the design file.
_TOPOLOGY_OPTIONS = ("u0", "e0", "ratio", "correspondence", "anchor")


def construct_design(design):
    """Topology construction (paper §5) of a design with its ``[topology]`` options.

    A printed design that leaves ``u0`` to the default gets units sized for its parts
    (:func:`.fitting.fit_units`).

    Raises
    ------
    TopologyError
        As :func:`scissorfab.core.construction.topology.construct`, its message led by
        the design file and the design key (``topology.u0``, ...), like every other design error.
    """
    return construct_and_fit(design)[0]


#: Which shape a matched edge's problem is the design key of: a source edge that cannot
#: hold its joint units (or a defect of its units), a target edge that cannot deploy.
_EDGE_SHAPES = {Code.SOURCE_EDGE: "source", Code.DEFECT: "source", Code.TARGET_EDGE: "target"}


def _design_problem(design, problem):
    """A construction problem in the design's words: led by the file, with the design key
    (``topology.u0``, ``source: edge 2 (...)``), and what to change."""
    where = str(design.path or "<design>")
    if not isinstance(problem, Problem):
        return Problem("", str(problem), where=where)
    key, rule = problem.key, problem.rule
    if problem.name in _TOPOLOGY_OPTIONS:
        key = "topology." + key
    elif problem.code in _EDGE_SHAPES:
        key = f"{_EDGE_SHAPES[problem.code]}: {key}"
    if problem.code is Code.TOO_MANY_UNITS and design.topology.get("u0") is None:
        rule += (" (u0 defaults to 0.2 x the shortest source edge: set a larger "
                 "[topology] u0, or lengthen the shortest edges)")
    return problem.restated(key=key, rule=rule, where=where)


def construct_and_fit(design, *, measure: bool = False):
    """:func:`construct_design`, with what its printed parts need.

    Returns ``(construction, fit)``: ``fit`` a :class:`.fitting.UnitFit`, or None for
    wood, line chains, and (unless ``measure``) a printed design with its own ``u0``.
    """
    from .core.construction.topology import construct

    design = load_design(design)
    top = dict(design.topology)
    if top.get("method") == "line-chain":
        from .line_chains import construct_line_chain_design

        return construct_line_chain_design(design), None
    try:
        con = construct(design.source, design.target,
                        correspondence=top.get("correspondence", "auto"), u0=top.get("u0"),
                        e0=top.get("e0"), ratio=top.get("ratio", 2.0))
    except TopologyError as exc:
        named = [_design_problem(design, p) for p in exc.problems]
        raise TopologyError(named[0], named) from None
    if design.fabrication.process != "print" or (top.get("u0") is not None and not measure):
        return con, None
    from .fitting import fit_units

    fit = fit_units(design, con)
    return fit.construction, fit


def fit_as_drawn(design, *, smaller: bool = True):
    """``design`` as the build makes it at its drawn size: itself when its printed parts
    fit, else the first of these whose parts fit at the drawn size:

    1. an open pair as a line chain (:func:`.fitting.fit_line_chain`), with its parts;
    2. with ``smaller``, and when the design gives none of the part sizes, the paper's
       construction with the largest smaller printed parts that fit
       (:func:`.fitting.fit_smaller_parts`).

    Returns ``(design, note, (construction, fit))`` as :func:`fit_to_parts`: the note (a
    :class:`.fitting.SizingNote`) is "" when the design is built as it is (whose parts
    may then still overlap: the build refuses it, or scales it with ``--fit``).
    """
    from .fitting import fit_line_chain, fit_smaller_parts

    design = load_design(design)
    con, fit = construct_and_fit(design, measure=True)
    if fit is None or not fit.need.overlaps:
        return design, "", (con, fit)
    got = fit_line_chain(design, fit)
    if got is None and smaller:
        got = fit_smaller_parts(design, fit)
    if got is None:
        return design, "", (con, fit)
    other, other_fit, note = got
    return other, note, (other_fit.construction, other_fit)


def fit_to_parts(design, *, say=None):
    """``design`` scaled up until its printed parts can be made (``build --fit``).

    Returns ``(design, note, (construction, fit))``: the design itself and "" when it
    fits as drawn; else the design at :func:`.fitting.fit_scale` of its need, grown by that
    rule again while the scaled construction still needs more (at most three times), and
    what was done; with the returned design's construction, to build without constructing
    it again.

    Raises
    ------
    SizeError
        When no scale makes the parts fit (centre lines that cross).
    """
    from .errors import SizeError
    from .fitting import SizingNote, fit_scale, scale_design, size_advice

    design = load_design(design)
    drawn, note, (con, fit) = fit_as_drawn(design, smaller=False)
    if fit is None or not fit.need.overlaps:
        return drawn, note, (con, fit)
    factor, first = 1.0, fit
    for _ in range(3):
        if fit.need.scale == float("inf"):
            break
        factor = fit_scale(fit.need.scale * factor)
        scaled = scale_design(design, factor)
        if say is not None:
            say("fit", {"scale": f"{factor:g}x"})
        con, fit = construct_and_fit(scaled, measure=True)
        if not fit.need.overlaps:
            src, tgt = scaled.scales
            keys = (f"scale = {src:g} in [source] and [target]" if src == tgt else
                    f"scale = {src:g} in [source], {tgt:g} in [target]")
            note = SizingNote(f"--fit: built at {factor:g}x the drawn size ({keys}), the "
                              f"least at which the parts fit: as drawn, {first.need.limit}",
                              "scaled")
            return scaled, note, (con, fit)
    raise SizeError(size_advice(design, first))
