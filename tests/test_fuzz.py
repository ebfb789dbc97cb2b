"""Property fuzzing (issue 8): random simple curves, open and closed, 3 to 15 vertices,
0.1 mm to 1 m across, through the design path (tests/fuzzing.py says how a run is judged).

Every run ends in a structure that passes issue 3's bar under the plain simulator, or in
a specific ScissorfabError with one line; never an unhandled exception, a NaN in the
written file or a success the simulator contradicts.

Profiles (hypothesis settings):

* ``ci`` (default): 30 examples, derandomised so that CI sees the same examples each run;
* ``long``: 2,000 random examples, ``SCISSORFAB_FUZZ=long pytest tests/test_fuzz.py``
  (``bench/fuzz.py`` runs the same examples without stopping at a failure and prints the
  count of every outcome).

``SCISSORFAB_FUZZ_EXAMPLES=N`` overrides the number of examples of either profile;
``--hypothesis-show-statistics`` prints the share of every outcome (one event per run).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, note, settings

from fuzzing import designs, design_text, run_case

_COMMON = dict(deadline=None, database=None, print_blob=True,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
settings.register_profile("ci", max_examples=30, derandomize=True, **_COMMON)
settings.register_profile("long", max_examples=2000, **_COMMON)
PROFILE = os.environ.get("SCISSORFAB_FUZZ", "ci")
if PROFILE not in ("ci", "long"):
    raise ValueError(f"SCISSORFAB_FUZZ: must be 'ci' or 'long', got {PROFILE!r}")
_EXAMPLES = os.environ.get("SCISSORFAB_FUZZ_EXAMPLES")
FUZZ_SETTINGS = settings(settings.get_profile(PROFILE),
                         **({"max_examples": int(_EXAMPLES)} if _EXAMPLES else {}))

#: Samples of the re-simulation (both lie on the pipeline's 1,001-sample grid).
RESIMULATE = {"ci": 101, "long": 201}
#: A run longer than this (s) is a hang; generous, since CI machines are shared.
HANG = 900.0

@pytest.mark.slow
@FUZZ_SETTINGS
@given(design=designs())
def test_design_path_ends_in_a_valid_structure_or_a_clear_error(design):
    note(design.describe())
    note(design_text(design))
    with tempfile.TemporaryDirectory(prefix="scissorfab-fuzz-") as folder:
        outcome = run_case(design, Path(folder), timeout=HANG, samples=RESIMULATE[PROFILE])
    event(outcome.kind)
    note(f"{outcome.kind}: {outcome.detail}")
    assert outcome.ok, outcome.failure
