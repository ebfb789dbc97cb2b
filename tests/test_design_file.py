"""Design files (docs/formats.md §1): what a valid file gives, and how a bad one is refused.

Every bad-input case of tests/bad/ is also checked, message for message, by
tests/test_bad_inputs.py; the tests here pin behaviour that a single message cannot show.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scissorfab.core.model import shapes
from scissorfab.core.model.geometry import Curve, point_polyline_distance
from scissorfab.errors import Code, DesignError
from scissorfab.fab.params import FabricationParams
from scissorfab.io.design_file import (MAX_VERTICES, OPTIMIZE_KEYS, PRIMITIVES, TOPOLOGY_KEYS,
                                       parse_design, read_design)
from scissorfab.io.svg import read_svg_curve, simplify_polyline

FIXTURES = Path(__file__).parent / "fixtures"
SQUARE = "points = [[0, 0], [40, 0], [40, 40], [0, 40]]\nclosed = true\n"
BIG_SQUARE = "points = [[0, 0], [100, 0], [100, 100], [0, 100]]\nclosed = true\n"


def design(source: str = SQUARE, target: str = BIG_SQUARE, extra: str = "") -> str:
    return f"{extra}\n[source]\n{source}\n[target]\n{target}\n"


def refuse(text: str, *, path=None) -> DesignError:
    with pytest.raises(DesignError) as info:
        parse_design(text, path=path)
    return info.value


def signed_area(p: np.ndarray) -> float:
    q = np.roll(p, -1, axis=0)
    return 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


# --- the minimal file and its defaults -------------------------------------------------

def test_minimal_file_reads_with_every_default(tmp_path):
    path = tmp_path / "square-grow.toml"
    path.write_text(design())
    d = read_design(path)
    assert d.name == "square-grow" and d.path == path
    np.testing.assert_array_equal(d.source.points, [[0, 0], [40, 0], [40, 40], [0, 40]])
    assert d.source.closed and d.target.closed
    assert dict(d.topology) == {"correspondence": "auto", "u0": None, "e0": None, "ratio": 2.0,
                                "method": "scissor", "units_per_edge": 1}
    assert dict(d.optimize) == {"samples": 100, "weight": 0.001, "straight_arms": False,
                                "optimizer": "fast", "max_iterations": 200,
                                "time_limit": 300.0, "part_tolerance": 1.0,
                                "part_slack": 0.1, "part_play": None, "part_fit": None}
    assert d.fabrication == FabricationParams()


def test_design_is_immutable():
    d = parse_design(design())
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.name = "other"
    with pytest.raises(TypeError):
        d.topology["u0"] = 3.0
    assert not d.source.points.flags.writeable


def test_every_documented_key_has_a_default_in_the_mappings():
    d = parse_design(design())
    assert set(d.topology) == set(TOPOLOGY_KEYS)
    assert set(d.optimize) == set(OPTIMIZE_KEYS)


def test_name_key_and_stemless_text():
    assert parse_design(design(extra='name = "my design"')).name == "my design"
    assert parse_design(design()).name == "design"


def test_options_are_read_and_typed():
    d = parse_design(design(extra="") + """
[topology]
correspondence = [[0, 0], [1, 1], [2, 2], [3, 3]]
u0 = 4
e0 = 3.5
ratio = 1.5

[optimize]
samples = 20
weight = 0
straight_arms = true
optimizer = "paper"
max_iterations = 7
time_limit = 12
part_tolerance = 0.5
part_slack = 0
part_play = 0.02
part_fit = 1.5

[fabrication]
process = "wood"
arm_width = 20.0
thickness = 6.0
plate = [200, 180]
""")
    assert d.topology["correspondence"] == ((0, 0), (1, 1), (2, 2), (3, 3))
    assert all(type(i) is int for pair in d.topology["correspondence"] for i in pair)
    assert (d.topology["u0"], d.topology["e0"], d.topology["ratio"]) == (4.0, 3.5, 1.5)
    assert type(d.topology["u0"]) is float
    assert dict(d.optimize) == {"samples": 20, "weight": 0.0, "straight_arms": True,
                                "optimizer": "paper", "max_iterations": 7, "time_limit": 12.0,
                                "part_tolerance": 0.5, "part_slack": 0.0,
                                "part_play": 0.02, "part_fit": 1.5}
    assert d.fabrication.process == "wood" and d.fabrication.arm_width == 20.0
    assert d.fabrication.plate == (200, 180)


def test_closed_curve_may_repeat_its_first_point():
    d = parse_design(design(source="points = [[0, 0], [40, 0], [40, 40], [0, 0]]\n"
                                   "closed = true"))
    np.testing.assert_array_equal(d.source.points, [[0, 0], [40, 0], [40, 40]])


def test_open_polyline_reads_as_given():
    d = parse_design(design(source="points = [[0, 0], [10, 0], [20, 5]]\nclosed = false"))
    assert not d.source.closed and len(d.source.points) == 3


# --- built-in shapes ---------------------------------------------------------------------

PRIMITIVE_CASES = {
    "circle": ('shape = "circle"\nradius = 30', 12, True),
    "circle-24": ('shape = "circle"\nradius = 30\nvertices = 24', 24, True),
    "ellipse": ('shape = "ellipse"\nrx = 30\nry = 10\nvertices = 16', 16, True),
    "polygon": ('shape = "polygon"\nvertices = 6\nradius = 25', 6, True),
    "star": ('shape = "star"\nouter = 40\ninner = 15', 10, True),
    "star-7": ('shape = "star"\ntips = 7\nouter = 40\ninner = 15', 14, True),
    "rectangle": ('shape = "rectangle"\nwidth = 60\nheight = 20', 4, True),
    "line": ('shape = "line"\nlength = 100', 8, False),
    "line-3": ('shape = "line"\nlength = 100\nvertices = 3', 3, False),
    "arc": ('shape = "arc"\nradius = 50\nangle = 3.0', 8, False),
}


@pytest.mark.parametrize("case", sorted(PRIMITIVE_CASES))
def test_primitive_from_toml_is_a_valid_curve(case):
    text, n, closed = PRIMITIVE_CASES[case]
    d = parse_design(design(target=text))
    c = d.target
    assert len(c.points) == n and c.closed == closed
    assert c.problems() == []
    if closed:
        assert signed_area(c.points) > 0  # counter-clockwise


def test_primitive_geometry():
    c = shapes.circle(30, n=12)
    np.testing.assert_allclose(np.linalg.norm(c.points, axis=1), 30)
    np.testing.assert_allclose(c.points[0], [0, 30], atol=1e-12)  # starts at the top
    np.testing.assert_allclose(c.edge_lengths, 2 * 30 * math.sin(math.pi / 12))

    e = shapes.ellipse(30, 10, n=16)
    np.testing.assert_allclose((e.points[:, 0] / 30) ** 2 + (e.points[:, 1] / 10) ** 2, 1)

    p = shapes.regular_polygon(6, 25)
    np.testing.assert_allclose(p.edge_lengths, 25)  # a hexagon's side is its circumradius

    s = shapes.star(5, 40, 15)
    np.testing.assert_allclose(np.linalg.norm(s.points, axis=1), [40, 15] * 5)
    np.testing.assert_allclose(s.points[0], [0, 40], atol=1e-12)  # a tip points up

    r = shapes.rectangle(60, 20, center=(5, 5))
    np.testing.assert_allclose(r.points.min(0), [-25, -5])
    np.testing.assert_allclose(r.points.max(0), [35, 15])

    ln = shapes.line(100, n=5)
    np.testing.assert_allclose(ln.points[:, 0], [-50, -25, 0, 25, 50])
    np.testing.assert_allclose(ln.points[:, 1], 0)

    a = shapes.arc(50, math.pi / 2, n=3)
    np.testing.assert_allclose(a.points, [[50, 0], [50 / math.sqrt(2)] * 2, [0, 50]],
                               atol=1e-12)


@pytest.mark.parametrize("call, key", [
    (lambda: shapes.circle(0), "radius"),
    (lambda: shapes.circle(5, n=2), "vertices"),
    (lambda: shapes.star(5, 10, 10), "inner"),
    (lambda: shapes.star(2, 10, 5), "tips"),
    (lambda: shapes.arc(5, 2 * math.pi), "angle"),
    (lambda: shapes.line(5, n=1), "vertices"),
    (lambda: shapes.rectangle(5, float("nan")), "height"),
])
def test_primitive_functions_name_the_bad_parameter(call, key):
    with pytest.raises(DesignError, match=f"^{key}: "):
        call()


def test_transforms_scale_then_rotate_then_offset():
    base = parse_design(design(target='shape = "rectangle"\nwidth = 20\nheight = 10')).target
    moved = parse_design(design(target='shape = "rectangle"\nwidth = 20\nheight = 10\n'
                                       'scale = 2\nrotate_degrees = 90\noffset = [100, 0]'))
    expected = (2 * base.points) @ np.array([[0, -1], [1, 0]]).T + [100, 0]
    np.testing.assert_allclose(moved.target.points, expected, atol=1e-12)
    radians = parse_design(design(target='shape = "rectangle"\nwidth = 20\nheight = 10\n'
                                         f'scale = 2\nrotate = {math.pi / 2}\n'
                                         'offset = [100, 0]'))
    np.testing.assert_allclose(radians.target.points, expected, atol=1e-12)


def test_recenter_moves_the_bounding_box_centre_to_the_origin():
    d = parse_design(design(source="points = [[100, 100], [140, 100], [140, 120]]\n"
                                   "closed = true\nrecenter = true"))
    np.testing.assert_allclose(d.source.points, [[-20, -10], [20, -10], [20, 10]])


# --- SVG ---------------------------------------------------------------------------------

def svg_design(tmp_path, svg_keys: str, *, files=("transformed.svg",)) -> Path:
    for f in files:
        shutil.copy(FIXTURES / f, tmp_path / f)
    path = tmp_path / "from-svg.toml"
    path.write_text(design(source=svg_keys))
    return path


def test_svg_first_path_with_transforms_units_and_y_flip(tmp_path, monkeypatch):
    path = svg_design(tmp_path, 'svg = "transformed.svg"')
    monkeypatch.chdir(FIXTURES.parent)  # relative svg paths start at the design file
    d = read_design(path)
    # The first <path> (after a <rect>), rotated 90 degrees and translated in a mm page,
    # with y flipped: (x, y) in the SVG is (x, -y) here.
    np.testing.assert_allclose(d.source.points, [[20, -30], [20, -40], [10, -40], [10, -30]],
                               atol=1e-9)
    assert d.source.closed


def test_svg_user_units_are_px_at_96_per_inch():
    c = read_svg_curve(FIXTURES / "px-scaled.svg")
    np.testing.assert_allclose(c.points, [[0, 0], [25.4, 0], [25.4, -25.4], [0, -25.4]],
                               atol=1e-9)


def test_svg_inch_document(tmp_path):
    f = tmp_path / "inch.svg"
    f.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="2in" height="1in" '
                 'viewBox="0 0 2 1"><path d="M 0 0 H 1 V 1 Z"/></svg>')
    np.testing.assert_allclose(read_svg_curve(f).points,
                               [[0, 0], [25.4, 0], [25.4, -25.4]], rtol=1e-6, atol=1e-9)


def _exact_disc(theta: np.ndarray) -> np.ndarray:
    """The fixture's <circle id="disc"> under translate(60,40) skewX(20) scale(2,1), in mm."""
    x, y = 10 * np.cos(theta), 10 * np.sin(theta)
    x, y = 2 * x, y
    x = x + math.tan(math.radians(20)) * y
    return np.stack([x + 60, -(y + 40)], axis=1)


@pytest.mark.parametrize("tol", [0.5, 0.1, 0.01])
def test_svg_flattening_stays_within_the_tolerance(tol):
    c = read_svg_curve(FIXTURES / "transformed.svg", element_id="disc", tolerance=tol)
    assert c.closed and c.problems() == []
    dense = _exact_disc(np.linspace(0, 2 * np.pi, 20001))
    assert point_polyline_distance(dense, c).max() <= tol
    # Every vertex lies on the drawn ellipse: map back through the inverse transform.
    x, y = c.points[:, 0] - 60, -c.points[:, 1] - 40
    x = x - math.tan(math.radians(20)) * y
    np.testing.assert_allclose(np.hypot(x / 2, y), 10, atol=1e-5)


def test_svg_finer_tolerance_gives_more_vertices():
    counts = [len(read_svg_curve(FIXTURES / "transformed.svg", element_id="disc",
                                 tolerance=t).points) for t in (1.0, 0.1, 0.01)]
    assert counts[0] < counts[1] < counts[2]


def test_svg_collinear_points_are_simplified():
    mid = read_svg_curve(FIXTURES / "transformed.svg", element_id="midpoints")
    np.testing.assert_allclose(mid.points, [[80, -10], [100, -10], [100, -30], [80, -30]],
                               atol=1e-9)
    straight = read_svg_curve(FIXTURES / "transformed.svg", element_id="straight-cubic")
    assert not straight.closed
    np.testing.assert_allclose(straight.points, [[0, -70], [60, -70]], atol=1e-9)


def test_svg_path_that_returns_to_its_start_is_closed_without_a_repeat():
    loop = read_svg_curve(FIXTURES / "transformed.svg", element_id="loop")
    assert loop.closed
    np.testing.assert_allclose(loop.points, [[10, -50], [20, -50], [20, -60], [10, -60]],
                               atol=1e-9)


def test_svg_subpath_picks_one_piece(tmp_path):
    d = read_design(svg_design(tmp_path, 'svg = "transformed.svg"\nsvg_id = "rings"\n'
                                         'svg_subpath = 1'))
    np.testing.assert_allclose(d.source.points, [[90, -50], [100, -50], [100, -60], [90, -60]],
                               atol=1e-9)
    with pytest.raises(DesignError, match=r"source\.svg_subpath: .* has 2 subpaths"):
        read_design(svg_design(tmp_path, 'svg = "transformed.svg"\nsvg_id = "rings"\n'
                                         'svg_subpath = 2'))


def test_svg_id_of_a_layer_or_clone_takes_the_path_inside():
    layer = read_svg_curve(FIXTURES / "transformed.svg", element_id="layer")
    np.testing.assert_allclose(layer.points, [[100, -65], [110, -65], [110, -75]], atol=1e-9)
    clone = read_svg_curve(FIXTURES / "transformed.svg", element_id="clone")
    np.testing.assert_allclose(clone.points, [[105, -60], [115, -60], [115, -70]], atol=1e-9)


def test_svg_closed_key_overrides_the_path(tmp_path):
    d = read_design(svg_design(tmp_path, 'svg = "transformed.svg"\nclosed = false'))
    assert not d.source.closed and len(d.source.points) == 4
    wave = read_design(svg_design(tmp_path, 'svg = "transformed.svg"\nsvg_id = "wave"'))
    assert not wave.source.closed and wave.source.problems() == []


def test_svg_shape_takes_the_transform_keys(tmp_path):
    d = read_design(svg_design(tmp_path, 'svg = "transformed.svg"\nrecenter = true\n'
                                         'scale = 2'))
    np.testing.assert_allclose(d.source.points, [[10, 10], [10, -10], [-10, -10], [-10, 10]],
                               atol=1e-9)


def test_simplify_polyline_keeps_corners_and_drops_collinear_points():
    pts = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [0, 2], [0, 1]], float)
    np.testing.assert_array_equal(simplify_polyline(pts, True, 1e-9),
                                  [[0, 0], [2, 0], [2, 2], [0, 2]])
    np.testing.assert_array_equal(simplify_polyline(pts[:4], False, 1e-9),
                                  [[0, 0], [2, 0], [2, 1]])
    # A closed curve whose vertex 0 is itself collinear loses it.
    start_mid = np.array([[1, 0], [2, 0], [2, 2], [0, 2], [0, 0]], float)
    np.testing.assert_array_equal(simplify_polyline(start_mid, True, 1e-9),
                                  [[2, 0], [2, 2], [0, 2], [0, 0]])


# --- refusals: one line naming file, key and rule -----------------------------------------

def test_error_names_the_file_key_and_rule(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(design(source="points = [[0, 0], [40, 40], [40, 0], [0, 40]]\n"
                                  "closed = true"))
    with pytest.raises(DesignError) as info:
        read_design(path)
    assert str(info.value) == (f"{path}: source.points: edges 0 and 2 cross: "
                               "the curve must be simple")
    assert "\n" not in str(info.value)


def test_every_problem_is_collected_and_the_first_leads():
    e = refuse(design(target='shape = "circle"\nradus = 3', extra='nmae = "x"')
               + "\n[optimize]\nsamples = 1\nweight = -1\n")
    assert e.problems == (
        "<design>: nmae: unknown key at the top level; did you mean 'name'?",
        "<design>: target.radus: unknown key for shape = 'circle'; did you mean 'radius'?",
        "<design>: target.radius: missing: shape = 'circle' needs radius",
        "<design>: optimize.samples: must be at least 2, got 1",
        "<design>: optimize.weight: must be zero or positive, got -1",
    )
    assert str(e) == e.problems[0] + " (and 4 more problems)"


@pytest.mark.parametrize("where, key, suggestion", [
    ("source", "raduis", "radius"),
    ("source", "vertice", "vertices"),
    ("source", "translate", "offset"),
    ("topology", "ratoi", "ratio"),
    ("optimize", "straight_arm", "straight_arms"),
    ("fabrication", "hole_clearence", "hole_clearance"),
])
def test_unknown_keys_suggest_the_nearest_known_key(where, key, suggestion):
    text = design(source='shape = "circle"\nradius = 10\n' + (
        f"{key} = 1" if where == "source" else ""))
    if where != "source":
        text += f"\n[{where}]\n{key} = 1\n"
    e = refuse(text)
    assert f"{where}.{key}: unknown key" in str(e)
    assert f"did you mean {suggestion!r}?" in str(e)


def test_toml_syntax_error_gives_the_line():
    e = refuse("[source]\n" + SQUARE + "closed false\n[target]\n" + BIG_SQUARE)
    assert str(e).startswith("<design>: line 4, column 8: TOML syntax error: ")
    assert [p.code for p in e.problems] == [Code.SYNTAX]


@pytest.mark.parametrize("literal", ["nan", "inf", "-inf", "+nan"])
def test_nan_and_infinity_are_refused_everywhere(literal):
    for text in [
        design(source=f"points = [[0, 0], [40, {literal}], [40, 40]]\nclosed = true"),
        design(source=SQUARE + f"scale = {literal}"),
        design(source=SQUARE + f"offset = [0, {literal}]"),
        design() + f"\n[topology]\nu0 = {literal}\n",
        design() + f"\n[optimize]\nweight = {literal}\n",
        design() + f"\n[fabrication]\nthickness = {literal}\n",
    ]:
        e = refuse(text)
        assert "finite" in str(e) or "positive number" in str(e), str(e)


@pytest.mark.parametrize("text, key", [
    (design(target=f'shape = "circle"\nradius = 1{"0" * 400}'), "target.radius"),
    (design(target=f'shape = "circle"\nradius = 5\nvertices = 1{"0" * 400}'), "target.vertices"),
    (design(source=f"points = [[0, 0], [1{'0' * 400}, 0], [0, 9]]\nclosed = true"),
     "source.points[1]"),
    (design(source=SQUARE + f"offset = [1{'0' * 400}, 0]"), "source.offset"),
    (design() + f"\n[optimize]\ntime_limit = 1{'0' * 400}\n", "optimize.time_limit"),
])
def test_integers_too_large_for_a_float_are_refused(text, key):
    # TOML integers have no size limit in tomllib; float() of these overflows.
    assert str(refuse(text)).startswith(f"<design>: {key}: ")


def test_closed_flag_contradicting_the_points():
    e = refuse(design(source="points = [[0, 0], [40, 0], [40, 40], [0, 0]]\nclosed = false"))
    assert str(e) == ("<design>: source.closed: is false, but the last point repeats the "
                      "first: the curve is closed, so say closed = true")


def test_manual_correspondence_is_checked_against_both_curves():
    text = design(target='shape = "line"\nlength = 100\nvertices = 4')
    e = refuse(text + "\n[topology]\ncorrespondence = [[0, 0], [4, 3]]\n")
    assert str(e) == ("<design>: topology.correspondence[1]: source vertex 4 is out of range: "
                      "the source has 4 vertices, 0 to 3")
    e = refuse(text + "\n[topology]\ncorrespondence = [[0, 0], [true, 3]]\n")
    assert "topology.correspondence[1]: must be [source_vertex, target_vertex]" in str(e)
    # Open target: two pairs are enough.
    ok = parse_design(text + "\n[topology]\ncorrespondence = [[0, 0], [3, 3]]\n")
    assert ok.topology["correspondence"] == ((0, 0), (3, 3))


def test_correspondence_feeds_the_core_matcher():
    from scissorfab.core.construction.correspondence import correspond

    d = parse_design(design(target='shape = "polygon"\nvertices = 8\nradius = 90')
                     + "\n[topology]\ncorrespondence = [[0, 1]]\n")
    assert d.topology["correspondence"] == ((0, 1),)  # one anchor is enough
    match = correspond(d.source, d.target, correspondence=d.topology["correspondence"])
    assert match.n_vertices >= 8
    auto = correspond(d.source, d.target, correspondence="auto")
    assert auto.n_vertices >= 8


def test_too_many_vertices_is_refused_up_front():
    n = MAX_VERTICES + 1
    pts = json.dumps([[math.cos(a), math.sin(a)] for a in np.linspace(0, 6, n)])
    e = refuse(design(source=f"points = {pts}\nclosed = true"))
    assert f"source.points: {n} vertices: at most {MAX_VERTICES}" in str(e)


def test_utf8_byte_order_mark_and_crlf_line_ends_are_accepted(tmp_path):
    path = tmp_path / "notepad.toml"
    path.write_bytes(b"\xef\xbb\xbf" + design().replace("\n", "\r\n").encode())
    assert len(read_design(path).source.points) == 4


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(DesignError, match="nope.toml: file not found$"):
        read_design(tmp_path / "nope.toml")
    with pytest.raises(DesignError, match="is a folder"):
        read_design(tmp_path)


def test_keys_belonging_to_another_shape_kind_are_unknown():
    e = refuse(design(source=SQUARE + "radius = 3"))
    assert str(e).startswith("<design>: source.radius: unknown key for a shape given by points")
    e = refuse(design(source='shape = "circle"\nradius = 3\nclosed = true'))
    assert "source.closed: not used with shape = 'circle'" in str(e)


# --- fuzz: whatever the values, a DesignError or a Design, never another exception --------

def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.integers()
    | st.floats(allow_nan=True)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner,
                                                                 max_size=3),
    max_leaves=12,
).filter(lambda v: v is not None)
SHAPE_KEYS = sorted({"points", "closed", "svg", "svg_id", "svg_subpath", "svg_tolerance",
                     "shape", "scale", "rotate", "rotate_degrees", "offset", "recenter"}
                    | {k for spec in PRIMITIVES.values() for k in spec})


def _has_none(v) -> bool:
    if v is None:
        return True
    if isinstance(v, list):
        return any(_has_none(x) for x in v)
    if isinstance(v, dict):
        return any(_has_none(x) for x in v.values())
    return False


# SCISSORFAB_FUZZ_EXAMPLES=5000 for a long run on demand.
@settings(max_examples=int(os.environ.get("SCISSORFAB_FUZZ_EXAMPLES", "300")), deadline=None)
@given(table=st.sampled_from(["source", "topology", "optimize", "fabrication", "top"]),
       key=st.sampled_from(SHAPE_KEYS + sorted(TOPOLOGY_KEYS) + sorted(OPTIMIZE_KEYS)
                           + [f.name for f in dataclasses.fields(FabricationParams)]),
       value=VALUES)
def test_any_value_for_any_key_gives_a_design_or_a_design_error(table, key, value):
    if _has_none(value):
        return
    line = f"{key} = {toml_value(value)}\n"
    if table == "source":
        text = f'[source]\nshape = "circle"\nradius = 10\n{line}\n[target]\n{BIG_SQUARE}'
    elif table == "top":
        text = line + design()
    else:
        text = design() + f"\n[{table}]\n{line}"
    try:
        d = parse_design(text)
    except DesignError as e:
        assert "\n" not in str(e) and str(e).startswith("<design>: ")
    else:
        assert isinstance(d.source, Curve) and np.all(np.isfinite(d.source.points))
