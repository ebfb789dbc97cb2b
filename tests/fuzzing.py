"""Property fuzzing of the whole design path (issue 8), shared by tests/test_fuzz.py and
bench/fuzz.py.

:func:`designs` draws a random design: two simple curves (open or closed, 3 to 15
vertices, overall size 0.1 mm to 1 m, the target 0.3 to 3 times the source's size, placed
and turned at random), written as a design file. :func:`run_case` takes it through the
pipeline the user runs (design file -> :func:`scissorfab.pipeline.design_structure`:
topology construction, the dense deployment check and, when asked, the optimiser with a
small iteration cap and time limit), then checks what came back against issue 3's bar
with the plain simulator, on the structure file as written and read back.

Every run must end in exactly one of two ways:

* ``"ok"``: a structure whose re-simulation reaches t = 1 without a lock, reproduces the
  constructed pins at both ends (deflection <= 1e-6 mm at t = 0 and t = 1; at every t for
  an open structure), deflects no more than the pipeline reported, whose envelope follows
  both shapes (E_shape <= 2 % and coverage <= 5 % of the bounding-box diagonal) and whose
  file holds no NaN. An optimised closed structure spreads its misfit over the whole
  deployment (issue 4), so its end deflection is measured and named in the outcome
  (``"ok (optimised, status 1, ends within 1e-4 x arm)"``), not judged;
* ``"refused: <ErrorClass>"``: a :class:`~scissorfab.errors.ScissorfabError` subclass with
  a one-line message.

Anything else is a failure (:attr:`Outcome.failure`): an unhandled exception, a NaN or
infinity in the written file, or a "success" that the plain simulator or the bar
contradicts.
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import threading
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from scissorfab.core.model.bars import ENVELOPE_COVERAGE, ENVELOPE_SHAPE, EXACT_DEFLECTION
from scissorfab.core.model.geometry import curve_problems
from scissorfab.core.model.metrics import coverage, shape_error
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.errors import ScissorfabError
from scissorfab.io.design_file import read_design
from scissorfab.io.structure_file import read_structure, write_structure
from scissorfab.pipeline import design_structure
from strategies import place_curve

__all__ = ["FuzzDesign", "Outcome", "designs", "curves", "run_case", "design_text",
           "RESIMULATE_SAMPLES"]

#: Issue 4's target for optimised closed structures, as a fraction of the longest arm.
OPTIMISED_ENDS = 1e-4
#: Relative slack between the reported D_max and the re-simulated one.
REPORT_SLACK = 0.01
#: Samples of the plain re-simulation of what was written (they lie on the pipeline's
#: 1,001-sample grid).
RESIMULATE_SAMPLES = 201
#: A run (design and checks) longer than this, in seconds, is a failure: a hang guard.
SLOW = 300.0
#: Optimiser runs in the fuzz: a small iteration cap and a time limit (s).
FUZZ_ITERATIONS = 3
FUZZ_TIME_LIMIT = 10.0
FUZZ_SAMPLES = 20
#: About one drawn design in this many goes through the optimiser (it costs the most).
OPTIMIZE_ONE_IN = 6


@dataclass(frozen=True)
class FuzzDesign:
    """A drawn design: the two curves' points and flags, and the options."""

    source: tuple          # ((x, y), ...)
    source_closed: bool
    target: tuple
    target_closed: bool
    optimize: bool

    def describe(self) -> str:
        kinds = f"{'closed' if self.source_closed else 'open'} -> " \
                f"{'closed' if self.target_closed else 'open'}"
        return (f"{kinds}, {len(self.source)} -> {len(self.target)} vertices"
                f"{', optimised' if self.optimize else ''}")


@dataclass(frozen=True)
class Outcome:
    """How one run ended: ``kind`` is "ok", "refused: <class>" or "FAIL: <what>"."""

    kind: str
    detail: str = ""
    failure: str | None = None
    #: the first problem of a refusal (a :class:`scissorfab.errors.Problem`)
    problem: object = None

    @property
    def ok(self) -> bool:
        return self.failure is None


# -- strategies ---------------------------------------------------------------------------
@st.composite
def _star_shaped(draw, n: int) -> np.ndarray:
    """n vertices at strictly increasing angles about a centre: simple by construction."""
    gaps = np.array(draw(st.lists(st.floats(0.15, 1.0), min_size=n, max_size=n)))
    angles = np.cumsum(gaps / gaps.sum() * 2 * math.pi)
    radii = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    return np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)


@st.composite
def _walk(draw, n: int) -> np.ndarray:
    """An open random walk with turns up to 150 degrees either way."""
    turns = np.radians(draw(st.lists(st.floats(-150.0, 150.0), min_size=n - 2,
                                     max_size=n - 2)))
    lengths = np.array(draw(st.lists(st.floats(0.1, 1.0), min_size=n - 1, max_size=n - 1)))
    heading = np.concatenate([[0.0], np.cumsum(turns)])
    steps = lengths[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    return np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])


@st.composite
def curves(draw, *, closed: bool, size: float) -> np.ndarray:
    """A simple curve of 3 to 15 vertices and bounding-box diagonal ``size`` (mm).

    Closed: star-shaped polygons (convex ones and deeply concave ones). Open: a random walk
    (kept when simple), or a star-shaped polygon with one edge left out. Either way round.
    """
    n = draw(st.integers(3, 15))
    if closed:
        pts = draw(_star_shaped(n))
    elif draw(st.booleans()):
        pts = draw(_walk(n))
        assume(not curve_problems(pts, False))
    else:
        ring = draw(_star_shaped(n + 1))
        cut = draw(st.integers(0, n))
        pts = np.roll(ring, -cut - 1, axis=0)[:n]
    if draw(st.booleans()):
        pts = pts[::-1]        # clockwise as often as counter-clockwise
    unit = st.floats(0.0, 1.0)
    pts = place_curve(pts, size, draw(unit) * 2 * math.pi, (draw(unit) - 0.5, draw(unit) - 0.5))
    # Rounded as a user's file would be, to 9 significant digits of the size.
    digits = max(0, 9 - int(math.floor(math.log10(size))))
    return np.round(pts, digits)


@st.composite
def designs(draw, *, optimize=None) -> FuzzDesign:
    """A random design; ``optimize`` None lets hypothesis choose (about one in
    ``OPTIMIZE_ONE_IN``)."""
    size = 10.0 ** draw(st.floats(-1.0, 3.0))
    grow = draw(st.floats(0.3, 3.0))
    source_closed, target_closed = draw(st.booleans()), draw(st.booleans())
    source = draw(curves(closed=source_closed, size=size))
    target = draw(curves(closed=target_closed, size=size * grow))
    # The target's placement is relative to the source's size.
    target = target + np.asarray(draw(st.tuples(st.floats(-1, 1), st.floats(-1, 1)))) * size
    if optimize is None:
        # The last value, not the first: hypothesis favours small draws and shrinks to 0.
        optimize = draw(st.integers(0, OPTIMIZE_ONE_IN - 1)) == OPTIMIZE_ONE_IN - 1
    return FuzzDesign(tuple(map(tuple, source.tolist())), source_closed,
                      tuple(map(tuple, target.tolist())), target_closed, bool(optimize))


def design_text(d: FuzzDesign) -> str:
    """The design file of ``d`` (points written exactly: repr of each float)."""
    def pts(p):
        return "[" + ", ".join(f"[{x!r}, {y!r}]" for x, y in p) + "]"

    text = (f'name = "fuzz"\n\n[source]\nclosed = {str(d.source_closed).lower()}\n'
            f"points = {pts(d.source)}\n\n[target]\nclosed = {str(d.target_closed).lower()}\n"
            f"points = {pts(d.target)}\n")
    if d.optimize:
        text += (f"\n[optimize]\nsamples = {FUZZ_SAMPLES}\n"
                 f"max_iterations = {FUZZ_ITERATIONS}\ntime_limit = {FUZZ_TIME_LIMIT}\n")
    return text


# -- one run ------------------------------------------------------------------------------
def _finite_json(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite_json(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite_json(v) for v in value)
    return True


def _bar(structure, samples: int, *, optimised: bool, reported: float):
    """``(problems, ends)``: every way ``structure`` misses the bar under the plain
    simulator, and its largest deflection at t = 0 and t = 1 (mm).

    An optimised closed structure trades exact closure at the ends for closure all along
    (issue 4 spreads the misfit over t), so for it the ends are measured, not judged.
    ``reported`` is the D_max the pipeline recorded on its dense grid, which contains the
    samples re-simulated here.
    """
    dep = simulate(structure, samples=samples)
    problems = []
    if dep.locks:
        problems.append(f"locks: {dep.locks[0].describe()}")
    if dep.times[-1] != 1.0:
        problems.append(f"stops at t = {dep.times[-1]:.4g}: {dep.message}")
        return problems, math.inf
    last = len(dep.times) - 1
    d0, d1 = float(dep.deflections[0].max()), float(dep.deflections[last].max())
    if not (optimised and structure.closed) and not (d0 <= EXACT_DEFLECTION
                                                     and d1 <= EXACT_DEFLECTION):
        problems.append(f"deflection at the ends {d0:.3g} / {d1:.3g} mm")
    if not structure.closed and not dep.D_max <= EXACT_DEFLECTION:
        problems.append(f"open structure deflects by {dep.D_max:.3g} mm at t = {dep.D_max_t:.3g}")
    # Solves from different starting poses agree to round-off, far below the bar.
    if not dep.D_max <= reported * (1 + REPORT_SLACK) + 0.1 * EXACT_DEFLECTION:
        problems.append(f"D_max {dep.D_max:.6g} mm over {samples} samples, but the pipeline "
                        f"reported {reported:.6g} mm over its denser grid")
    for k, curve, name in ((0, structure.source, "t = 0"), (last, structure.target, "t = 1")):
        pins = dep.arm_pins(structure.pins, k)
        e = shape_error(structure, pins, curve) / curve.diagonal
        c = coverage(structure, pins, curve) / curve.diagonal
        if not e <= ENVELOPE_SHAPE:
            problems.append(f"E_shape at {name} is {e:.2%} of the diagonal")
        if not c <= ENVELOPE_COVERAGE:
            problems.append(f"coverage at {name} is {c:.2%} of the diagonal")
    return problems, max(d0, d1)


class _Slow(BaseException):
    """The watchdog fired (a BaseException, so that no ``except Exception`` hides it)."""


@contextlib.contextmanager
def _watchdog(seconds):
    if (seconds is None or not hasattr(signal, "setitimer")
            or threading.current_thread() is not threading.main_thread()):
        yield
        return

    def fire(signum, frame):
        raise _Slow

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run_case(d: FuzzDesign, folder: Path, *, samples: int = RESIMULATE_SAMPLES,
             timeout: float | None = SLOW) -> Outcome:
    """Take ``d`` through the design path and classify the result (module notes).

    A run longer than ``timeout`` seconds (all of it: design, checks) is a failure too:
    a design must not run for an hour. It is a guard against hangs, not a benchmark.
    """
    try:
        with _watchdog(timeout):
            return _run_case(d, Path(folder), samples)
    except _Slow:
        return Outcome("FAIL: slow", f"over {timeout:g} s",
                       failure=f"the run took over {timeout:g} s:\n" + traceback.format_exc())


def _run_case(d: FuzzDesign, folder: Path, samples: int) -> Outcome:
    design_path = folder / "fuzz.toml"
    design_path.write_text(design_text(d), encoding="utf-8")
    out = folder / "fuzz.structure.json"
    try:
        design = read_design(design_path)
        outcome = design_structure(design, optimize=d.optimize)
        write_structure(outcome.structure, out)
    except ScissorfabError as exc:
        msg = str(exc)
        if "\n" in msg or not msg:
            return Outcome(f"FAIL: {type(exc).__name__} message", msg,
                           failure=f"{type(exc).__name__} without a one-line message: {msg!r}")
        # The message names the design: its file, or (after the design was read) its name.
        if not msg.startswith((f"{design_path}: ", "fuzz: ")):
            return Outcome(f"FAIL: {type(exc).__name__} names no design", msg,
                           failure=f"{type(exc).__name__} that names no design: {msg!r}")
        return Outcome(f"refused: {type(exc).__name__}", msg, problem=exc.problems[0])
    except Exception as exc:  # noqa: BLE001 - any other exception is the failure we look for
        return Outcome(f"FAIL: {type(exc).__name__}", str(exc),
                       failure="unhandled exception:\n" + traceback.format_exc())
    data = json.loads(out.read_text(encoding="utf-8"), parse_constant=lambda c: float("nan"))
    if not _finite_json(data):
        return Outcome("FAIL: NaN in the file", str(out), failure="NaN or infinity in " + str(out))
    written = read_structure(out)
    result = outcome.optimization
    optimised = result is not None and result.status in (0, 1)
    reported = written.metrics.get("D_max")
    if not isinstance(reported, float):
        return Outcome("FAIL: no D_max", str(reported), failure="the file records no D_max")
    problems, ends = _bar(written, samples, optimised=optimised, reported=reported)
    if problems:
        return Outcome("FAIL: contradicted", "; ".join(problems),
                       failure="success that the plain simulator contradicts: "
                               + "; ".join(problems))
    if not optimised:
        return Outcome("ok", f"{written.n_units} units")
    closure = ("ends within 1e-6 mm" if ends <= EXACT_DEFLECTION else
               "ends within 1e-4 x arm" if ends <= OPTIMISED_ENDS * written.max_arm_length
               else "ends above 1e-4 x arm")
    kind = f"ok (optimised, status {result.status}, {closure})" if written.closed else \
        f"ok (optimised, status {result.status})"
    return Outcome(kind, f"{written.n_units} units, end deflection {ends:.3g} mm")
