"""``[topology] method = "line-chain"``: a design's straight chain, as a Construction.

The solve is :func:`scissorfab.core.construction.line_chain.construct_line_chain`; this
module turns a design's keys into its options, refuses what it cannot solve in the
design's own words, and reports the result as
:func:`scissorfab.pipeline.construct_design` reports the paper's construction, so that the
rest of the build needs no second path.
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np

__all__ = ["LINE_CHAIN_U0", "LINE_CHAIN_SPACING", "construct_line_chain_design",
           "as_line_chain", "falls_back_to_line_chain"]

#: Line chains: the default t = 0 unit line, as a multiple of the mean target edge, and
#: the least line and t = 0 pitch, as multiples of the arm width (slats side by side).
LINE_CHAIN_U0, LINE_CHAIN_SPACING = 0.5, 1.3


def construct_line_chain_design(design):
    """Straight units solved onto the design's source and its target's vertices.

    The envelope pins slide along the source by arc length: a straight line (only its two
    ends matter) or any open polyline (an arc, a wave). Returns a
    :class:`~scissorfab.core.construction.topology.Construction` (no correspondence, no joint
    units).

    Raises
    ------
    TopologyError
        When the source cannot hold the units at their pitch, or the chain is not solved;
        the message names the design file and the key to change.
    """
    from .core.construction.line_chain import construct_line_chain, source_polyline
    from .core.model.metrics import coverage, shape_error
    from .core.construction.topology import Construction
    from .errors import Code, Problem, TopologyError

    top = design.topology
    edges = np.linalg.norm(np.diff(design.target.points, axis=0), axis=1)
    u0 = top.get("u0") or LINE_CHAIN_U0 * float(edges.mean())
    u1 = u0 / top.get("ratio", 2.0)
    spacing = LINE_CHAIN_SPACING * design.fabrication.arm_width
    per = top.get("units_per_edge", 1)
    where = design.path or "<design>"
    units = per * (len(design.target.points) - 1)
    src = source_polyline(design.source)
    line = float(np.linalg.norm(np.diff(src, axis=0), axis=1).sum())
    if units * spacing > line:
        # refused up front: the solve would only find it out (its Jacobian grows as units^2)
        need = (f"need a source line of {units * spacing:g} mm, it is {line:.4g} mm"
                if len(src) == 2 else f"need a source polyline {units * spacing:g} mm long "
                f"(along the curve), it is {line:.4g} mm")
        raise TopologyError(Problem(
            "topology.units_per_edge", f"{units} units whose envelope pins stand at least "
            f"{spacing:g} mm apart ({LINE_CHAIN_SPACING:g} x fabrication.arm_width) {need}",
            Code.SOURCE_EDGE, where=str(where)))
    chain = construct_line_chain(design.source, design.target, u0=u0, u1=u1, per_edge=per,
                                 min_line=spacing, min_pitch=spacing)
    if not chain.success:
        raise TopologyError(Problem(
            "topology.method", f"the line chain is not solved: {chain.message}: change "
            "[topology] u0, ratio or units_per_edge", Code.DEPLOYMENT, where=str(where)))
    s = chain.structure
    counts = np.bincount(s.topology.arm_segment[::2])
    quality = {"E_shape_t0": shape_error(s, s.pins, s.source),
               "E_shape_t1": shape_error(s, chain.pins_t1, s.target),
               "coverage_t0": coverage(s, s.pins, s.source),
               "coverage_t1": coverage(s, chain.pins_t1, s.target)}
    return Construction(structure=s, pins_t1=chain.pins_t1, target_scale=1.0,
                        source=design.source, target=design.target, correspondence=None,
                        u0=float(u0), u1=float(u1), e0=np.zeros((len(counts), 2)),
                        counts=counts, quality=quality,
                        messages=(f"line chain: {chain.message} (u0 {u0:.4g} mm, "
                                  f"u1 {u1:.4g} mm)",))


def as_line_chain(design):
    """The design with ``[topology] method = "line-chain"``, or None when a line chain is
    not the answer to a refusal of its straight arms: it is already one, a shape is
    closed, or ``[optimize] straight_arms`` is false (bent arms are not refused for
    being bent). The paper construction's ``e0`` and ``correspondence`` go unused."""
    top = design.topology
    if (top.get("method") == "line-chain" or design.source.closed or design.target.closed
            or not design.optimize.get("straight_arms")):
        return None
    return replace(design, topology={**top, "method": "line-chain"})


def falls_back_to_line_chain(design_structure):
    """``design_structure`` (:mod:`.pipeline`) that builds an open pair with straight arms
    as a line chain when the paper's construction cannot give it straight arms.

    The paper's construction straightens its arms after the fact (§7): on an open pair
    that can leave the envelope off the shapes (a lazy tong where a star was asked for),
    and the build is refused. The line chain solves straight units onto both shapes
    instead; it is tried on that refusal (:func:`as_line_chain` says when), and its
    outcome says so in its messages. When it fails too, both reasons are given.
    """
    if getattr(design_structure, "falls_back_to_line_chain", False):
        return design_structure

    @functools.wraps(design_structure)
    def run(design, **options):
        from .errors import BuildError, Problem, TopologyError
        from .io.design_file import load_design

        design = load_design(design)
        try:
            return design_structure(design, **options)
        except BuildError as exc:
            chain, refused = as_line_chain(design), str(exc)
            first = exc.problems[0] if exc.problems[0] == refused else Problem("", refused)
            if chain is None:
                raise
        # a construction handed in is the refused design's, not the chain's
        options = {k: v for k, v in options.items() if k != "constructed"}
        try:
            outcome = design_structure(chain, **options)
        except (BuildError, TopologyError) as also:
            # the first refusal, with the chain's after it
            raise BuildError(first.restated(rule=f"{first.rule}; as a line chain ([topology] "
                                            f"method = \"line-chain\") it is not built "
                                            f"either: {also}")) from None
        note = (f"the paper's construction gives this open pair no straight arms "
                f"({refused}); built as a line chain ([topology] method = \"line-chain\") "
                "instead")
        report = {**outcome.report, "messages": [*outcome.report.get("messages", ()), note]}
        return replace(outcome, messages=(*outcome.messages, note), report=report)

    run.falls_back_to_line_chain = True
    return run
