"""Resource limits (issue 8): absurd designs are refused before the heavy work, and the
optimiser's wall-time limit is reported as "not converged", never as convergence.
Also the regression tests of the bugs the hardening found in the core.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import scissorfab.core.construction.topology as topology
from scissorfab.core.optimisation.optimize import optimize
from scissorfab.core.construction.parallel_units import ideal_count
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.core.model.structure import Topology
from scissorfab.errors import TopologyError
from scissorfab.io.design_file import parse_design
from scissorfab.pipeline import construct_design, design_structure

ROOT = Path(__file__).resolve().parent.parent
SQUARE = """
[source]
points = [[0, 0], [40, 0], [40, 40], [0, 40]]
closed = true

[target]
shape = "circle"
radius = 80
"""

# A closed ring of 28 units: quick to simulate densely.
RING = """
[source]
points = [[0, 0], [40, 0], [40, 40], [0, 40]]
closed = true

[target]
points = [[-20, -20], [60, -20], [60, 60], [-20, 60]]
closed = true

[topology]
u0 = 10
"""


def _forbid_structures(monkeypatch):
    """Fail if any structure is assembled (and so before any simulation of one)."""
    def heavy(self):
        raise AssertionError("a structure was assembled before the refusal")

    monkeypatch.setattr(Topology, "__post_init__", heavy)


def test_a_design_needing_too_many_units_is_refused_before_any_structure_is_built(monkeypatch):
    design = parse_design(SQUARE + "\n[topology]\nu0 = 0.001\n", path=Path("tiny.toml"))
    _forbid_structures(monkeypatch)
    with pytest.raises(TopologyError) as info:
        construct_design(design)
    message = str(info.value)
    assert message.startswith("tiny.toml: topology.u0: 0.001 mm would need ")
    needed = int(message.split("would need ")[1].split()[0])
    assert needed > topology.MAX_UNITS
    assert f"more than {topology.MAX_UNITS}" in message and "\n" not in message


def test_the_pipeline_refuses_it_in_the_same_words(monkeypatch):
    design = parse_design(SQUARE + "\n[topology]\nu0 = 0.001\n", path=Path("tiny.toml"))
    _forbid_structures(monkeypatch)
    with pytest.raises(TopologyError, match=r"^tiny\.toml: topology\.u0: .* units \(more than"):
        design_structure(design, optimize=False)


def test_a_unit_count_just_inside_the_limit_is_built():
    # The refusal is about the count, not about small u0 as such.
    design = parse_design(SQUARE + "\n[topology]\nu0 = 2.0\n", path=Path("ok.toml"))
    con = construct_design(design)
    assert 0 < con.structure.n_units <= topology.MAX_UNITS


@pytest.fixture(scope="module")
def closed_structure():
    design = parse_design(RING, path=Path("ring.toml"))
    return construct_design(design).structure


def test_a_tiny_time_limit_says_not_converged_and_returns_a_valid_structure(closed_structure):
    result = optimize(closed_structure, samples=20, time_limit=1e-6)
    assert not result.success
    assert result.status == 1 and result.valid
    assert result.message.startswith("not converged: time limit reached")
    assert "converged (" not in result.message
    dep = simulate(result.structure, samples=41)
    assert not dep.locks and dep.times[-1] == 1.0


def test_the_pipeline_reports_the_time_limit_instead_of_convergence():
    text = RING + "\n[optimize]\nsamples = 20\ntime_limit = 1e-6\n"
    outcome = design_structure(parse_design(text, path=Path("ring.toml")), optimize=True)
    report = outcome.report["optimizer"]
    assert report["success"] is False and report["status"] == 1
    assert report["message"].startswith("not converged: time limit reached")
    assert any(m.startswith("not converged: time limit reached") for m in outcome.messages)
    assert outcome.report["optimized_run"] is True
    assert not outcome.deployment.locks


# -- regressions ---------------------------------------------------------------------------
def test_a_negative_target_span_is_not_counted_as_feasible():
    # The square of the span hid its sign: joint units overlapping on a short target edge
    # (span -80 mm) counted as 3.7 parallel units.
    assert np.isnan(ideal_count(np.array([50.0]), np.array([-80.0]), 20.0, 10.0)).all()
    n = ideal_count(np.array([50.0]), np.array([80.0]), 20.0, 10.0)
    assert n == pytest.approx(np.sqrt((80.0 ** 2 - 50.0 ** 2) / (20.0 ** 2 - 10.0 ** 2)))


def test_a_target_far_too_small_is_refused_not_built_beside_it():
    # A 0.1 mm target for a 40 mm source was "built" with an envelope 1,600 x the
    # target's size away from it (E_shape 166,000 % of its diagonal), exit status 0.
    text = SQUARE.replace('shape = "circle"\nradius = 80',
                          "points = [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]\nclosed = true")
    with pytest.raises(TopologyError, match="even with the target scaled by"):
        construct_design(parse_design(text, path=Path("small.toml")))


def test_a_non_finite_metric_is_written_as_null_not_as_a_crash(tmp_path):
    # json.dumps(allow_nan=False) raised ValueError with a traceback for E_conn = inf (a
    # deployment that stopped early); JSON has no inf, so the file says null.
    from scissorfab.core.model.examples import lazy_tong
    from scissorfab.io.structure_file import read_structure, write_structure

    structure = lazy_tong(2).with_records(metrics={"E_conn": float("inf"), "D_max": 0.5,
                                                   "by_t": [float("nan"), 1.0]})
    path = write_structure(structure, tmp_path / "s.json")
    assert "Infinity" not in path.read_text() and "NaN" not in path.read_text()
    assert dict(read_structure(path).metrics) == {"E_conn": None, "D_max": 0.5,
                                                  "by_t": [None, 1.0]}


def test_the_time_limit_bounds_the_whole_design_step_not_only_the_optimiser(monkeypatch):
    """The optimiser is given what construction and the first dense check left of
    [optimize] time_limit, less one more dense check for its own result."""
    import importlib

    optimize_module = importlib.import_module("scissorfab.core.optimisation.optimize")
    given = {}

    class Stop(Exception):
        pass

    def capture(structure, **kwargs):
        given["time_limit"] = kwargs["time_limit"]
        raise Stop

    monkeypatch.setattr(optimize_module, "optimize", capture)
    text = RING + "\n[optimize]\nsamples = 20\ntime_limit = 30\n"
    t0 = time.perf_counter()
    with pytest.raises(Stop):
        design_structure(parse_design(text, path=Path("ring.toml")), optimize=True)
    spent = time.perf_counter() - t0
    assert 0 < given["time_limit"] <= 30 - spent
