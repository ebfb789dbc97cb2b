"""The bars a structure is held to, each defined once: the envelope bar and the exact-closure
bar.

The construction, the optimiser's validity checks, the build's acceptance checks and the
tests all read these names; :mod:`scissorfab.acceptance` and
:mod:`..construction.anchoring` keep their older names for them as aliases.
"""

from __future__ import annotations

__all__ = ["ENVELOPE_SHAPE", "ENVELOPE_COVERAGE", "ENVELOPE_SLACK", "EXACT_DEFLECTION"]

#: The envelope bar, as fractions of each shape's bounding-box diagonal: the envelope's
#: mean distance to its shape (E_shape, Eq. 13) and its coverage distance.
ENVELOPE_SHAPE = 0.02
ENVELOPE_COVERAGE = 0.05
#: The build's envelope gate passes a measure up to this fraction above what it allows
#: (the bar, or the construction's own fit when that is worse). Wider than
#: ``TOL.relative``: the result's measures come from another simulation than the
#: construction's, so a result that fits exactly as its construction does may read a
#: little worse.
ENVELOPE_SLACK = 1e-6
#: A structure reproduces a state exactly when no connection deflects by more than this
#: (mm), a nanometre-scale gap far inside any pin's play (hole clearances are tenths of a
#: millimetre).
EXACT_DEFLECTION = 1e-6
