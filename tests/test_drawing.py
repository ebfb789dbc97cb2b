"""Pictures of structures and deployments: SVG frames, GIF motion, deflection plot."""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from scissorfab.viz.drawing import interpolated_pins, structure_svg
from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.errors import StructureError
from scissorfab.viz import PICTURES, write_pictures
from scissorfab.viz.deployment import deployment_gif, deployment_svg, gif_times, \
    with_envelope_curves
from scissorfab.viz.plots import deflection_svg, nice_ticks

SVG = "{http://www.w3.org/2000/svg}"


@pytest.fixture(scope="module")
def ring():
    s = hoberman_ring(12)
    dep = simulate(s, samples=41)
    return with_envelope_curves(s, dep), dep


@pytest.fixture(scope="module")
def tong():
    s = lazy_tong(8)
    dep = simulate(s, samples=41)
    return with_envelope_curves(s, dep), dep


@pytest.fixture(scope="module")
def jammed():
    """A ring of straight arms: not a mechanism, its simulation stops early."""
    s = hoberman_ring(12, straight=True)
    dep = simulate(s, samples=41)
    assert dep.times[-1] < 0.5
    return s, dep


def arms_of(node):
    return [e for e in node.iter(f"{SVG}path") if "arm" in e.get("class", "").split()]


def points_of(path) -> np.ndarray:
    return np.array(re.findall(r"(-?[\d.]+) (-?[\d.]+)", path.get("d")), float)


def frames_of(root):
    return [g for g in root.iter(f"{SVG}g") if "frame" in g.get("class", "").split()]


# -- one pose ------------------------------------------------------------------------

def test_structure_svg_draws_every_arm_once_coloured_by_layer(ring):
    s, _ = ring
    root = ET.fromstring(structure_svg(s))
    arms = arms_of(root)
    assert sorted(a.get("data-id") for a in arms) == sorted(s.topology.ids)
    colour = {a.get("data-id"): a.get("stroke") for a in arms}
    side = dict(zip(s.topology.ids, s.topology.arm_side))
    top = {colour[i] for i in colour if side[i] == 1}
    bottom = {colour[i] for i in colour if side[i] == 2}
    assert len(top) == 1 and len(bottom) == 1 and top != bottom
    # the top layer is drawn last, so it covers the bottom layer where they cross
    order = [side[a.get("data-id")] for a in arms]
    assert order == sorted(order, reverse=True)


def test_structure_svg_is_an_undistorted_mirror_of_the_pose(ring):
    """One scale for every arm and y turned down: pixel lengths are proportional to mm
    lengths and every bend changes its turning sense."""
    s, _ = ring
    arms = {a.get("data-id"): points_of(a) for a in arms_of(ET.fromstring(structure_svg(s)))}
    px = np.stack([arms[i] for i in s.topology.ids])
    world = s.pins
    ratio = (np.linalg.norm(px[:, [0, 2]] - px[:, [1]], axis=2)
             / np.linalg.norm(world[:, [0, 2]] - world[:, [1]], axis=2))
    assert np.allclose(ratio, ratio.mean(), rtol=1e-3)

    def turn(p):
        a, b = p[:, 0] - p[:, 1], p[:, 2] - p[:, 1]
        return np.sign(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])

    assert np.all(turn(px) == -turn(world))


def test_structure_svg_marks_the_anchor_unit_and_shows_curves_only_when_given(ring):
    s, _ = ring
    root = ET.fromstring(structure_svg(s))
    halos = [e for e in root.iter(f"{SVG}path") if e.get("class") == "anchor-halo"]
    assert len(halos) == 2  # the two arms of the anchor unit
    anchor = [e for e in root.iter(f"{SVG}path") if e.get("class") == "anchor"]
    assert len(anchor) == 1
    arm_pts = {a.get("data-id"): points_of(a) for a in arms_of(root)}
    a, b = s.topology.anchor
    ends = points_of(anchor[0])
    assert np.allclose(ends[0], arm_pts[s.topology.ids[a // 3]][a % 3], atol=0.02)
    assert np.allclose(ends[1], arm_pts[s.topology.ids[b // 3]][b % 3], atol=0.02)
    classes = [e.get("class") for e in root.iter(f"{SVG}path")]
    assert "source" in classes and "target" in classes
    bare = ET.fromstring(structure_svg(lazy_tong(3)))
    assert not {"source", "target"} & {e.get("class") for e in bare.iter(f"{SVG}path")}


def test_an_ipython_session_shows_a_structure_as_its_t0_pose(tong, monkeypatch):
    """Importing scissorfab in IPython registers the drawing of a Structure (by name, so
    that the core never imports the pictures); outside IPython nothing is registered."""
    import importlib
    import sys
    import types

    import scissorfab

    registered = {}

    class Formatter:
        def for_type_by_name(self, module, name, func):
            registered[(module, name)] = func

    shell = types.SimpleNamespace(display_formatter=types.SimpleNamespace(
        formatters={"image/svg+xml": Formatter()}))
    monkeypatch.setitem(sys.modules, "IPython",
                        types.SimpleNamespace(get_ipython=lambda: shell))
    importlib.reload(scissorfab)
    s, _ = tong
    draw = registered[(type(s).__module__, type(s).__name__)]
    text = draw(s)
    assert text == structure_svg(s)
    assert ET.fromstring(text).tag == f"{SVG}svg"
    registered.clear()
    monkeypatch.setitem(sys.modules, "IPython", types.SimpleNamespace(get_ipython=lambda: None))
    importlib.reload(scissorfab)
    assert registered == {}


def test_structure_svg_refuses_pins_of_another_structure(ring):
    s, _ = ring
    with pytest.raises(StructureError, match="arm_pins"):
        structure_svg(s, np.zeros((3, 3, 2)))


# -- interpolation -------------------------------------------------------------------

def test_interpolated_pins_hit_samples_and_keep_arms_rigid(ring):
    s, dep = ring
    k = 7
    assert np.allclose(interpolated_pins(dep, s.pins, dep.times[k]), dep.arm_pins(s.pins, k))
    mid = interpolated_pins(dep, s.pins, (dep.times[3] + dep.times[4]) / 2)
    lengths = np.linalg.norm(mid[:, [0, 2]] - mid[:, [1]], axis=2)
    assert np.allclose(lengths, s.beam_lengths, atol=1e-9)


def test_interpolated_pins_is_none_after_the_simulation_stopped(jammed):
    s, dep = jammed
    assert interpolated_pins(dep, s.pins, dep.times[-1]) is not None
    assert interpolated_pins(dep, s.pins, 0.9) is None


# -- deployment frames ---------------------------------------------------------------

def test_deployment_svg_has_five_frames_of_every_arm_at_one_scale(ring):
    s, dep = ring
    root = ET.fromstring(deployment_svg(s, dep))
    frames = frames_of(root)
    assert len(frames) == 5
    labels = [" ".join(t.text for t in f.iter(f"{SVG}text")) for f in frames]
    assert labels == ["t = 0 (source)", "t = 0.25", "t = 0.5", "t = 0.75", "t = 1 (target)"]
    for f in frames:
        assert len(arms_of(f)) == s.n_arms
    # the ring grows between its joint radii 40 and 100 mm; one scale shows it growing
    spans = [np.ptp(np.concatenate([points_of(a) for a in arms_of(f)])[:, 1]) for f in frames]
    world = [np.ptp(interpolated_pins(dep, s.pins, t).reshape(-1, 2)[:, 1])
             for t in (0, 0.25, 0.5, 0.75, 1)]
    assert np.allclose(np.array(spans) / world, spans[0] / world[0], rtol=1e-3)
    assert spans[-1] > 1.5 * spans[0]
    # the source curve in the first frame, the target in the last
    kinds = [{e.get("class") for e in f.iter(f"{SVG}path")} & {"source", "target"}
             for f in frames]
    assert kinds == [{"source"}, set(), set(), set(), {"target"}]


def test_deployment_svg_stacks_a_long_structure_in_a_column(tong):
    s, dep = tong
    frames = frames_of(ET.fromstring(deployment_svg(s, dep)))
    boxes = [np.concatenate([points_of(a) for a in arms_of(f)]) for f in frames]
    tops = [b[:, 1].min() for b in boxes]
    assert all(b[:, 1].min() > prev[:, 1].max() for prev, b in zip(boxes, boxes[1:]))
    assert tops == sorted(tops)


def test_deployment_svg_says_which_times_a_jammed_structure_never_reached(jammed):
    s, dep = jammed
    root = ET.fromstring(deployment_svg(s, dep))
    frames = frames_of(root)
    drawn = [f for f in frames if arms_of(f)]
    missing = [f for f in frames if "missing" in f.get("class")]
    assert len(drawn) == 1 and len(missing) == 4
    assert all("not reached" in "".join(f.itertext()) for f in missing)


# -- GIF -------------------------------------------------------------------------------

def gif_frames(data: bytes):
    from PIL import Image

    im = Image.open(io.BytesIO(data))
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB")).copy())
    return im, out


def test_gif_goes_from_t0_to_t1_and_back(ring):
    s, dep = ring
    im, frames = gif_frames(deployment_gif(s, dep, frames=12, size=200))
    times = gif_times(dep, 12)
    assert len(frames) == len(times) == 22
    assert im.info.get("loop") == 0
    assert times[11] == dep.times[-1] and times[0] == 0
    # the way back shows the same poses as the way forward
    for k in range(1, 11):
        assert np.array_equal(frames[k], frames[len(frames) - k])
    # an A1 arm colour region grows from the compact ring to the open one
    blue = np.array([0x00, 0x72, 0xb2])

    def extent(f):
        ys, xs = np.nonzero(np.all(f == blue, axis=2))
        return np.ptp(xs) * np.ptp(ys)

    assert extent(frames[11]) > 2 * extent(frames[0])
    assert not np.array_equal(frames[0], frames[5])


def test_gif_of_a_jammed_structure_turns_where_the_simulation_stopped(jammed):
    s, dep = jammed
    _, frames = gif_frames(deployment_gif(s, dep, frames=6, size=160))
    assert len(frames) == 10
    assert np.isclose(gif_times(dep, 6).max(), dep.times[-1])


def test_gif_rejects_bad_options(ring):
    s, dep = ring
    with pytest.raises(StructureError, match="frames"):
        deployment_gif(s, dep, frames=1)
    with pytest.raises(StructureError, match="size"):
        deployment_gif(s, dep, size=10)


# -- deflection plot -------------------------------------------------------------------

def test_deflection_plot_before_and_after(ring, jammed):
    _, after = ring
    _, before = jammed
    root = ET.fromstring(deflection_svg(after, before=before))
    series = {e.get("class") for e in root.iter() if "series" in (e.get("class") or "")}
    assert series == {"series d_max before", "series d_max after",
                      "series energy before", "series energy after"}
    text = " ".join(root.itertext())
    assert "before optimisation" in text and "after optimisation" in text
    assert re.search(r"stops at t = 0\.1\d* \((jump|lock)\)", text)
    only = ET.fromstring(deflection_svg(after))
    assert {e.get("class") for e in only.iter() if "series" in (e.get("class") or "")} == {
        "series d_max after", "series energy after"}


def test_deflection_plot_peaks_where_the_deflection_peaks(jammed):
    _, dep = jammed
    root = ET.fromstring(deflection_svg(dep))
    line = next(e for e in root.iter(f"{SVG}path") if e.get("class") == "series d_max after")
    pts = points_of(line)
    assert len(pts) == len(dep.times)
    # pixel y is down: the highest point of the curve is the sample of D_max
    assert np.argmin(pts[:, 1]) == int(np.argmax(dep.deflections.max(axis=1)))
    # x spans [0, 1] linearly: sample times map onto pixel x by one affine map
    fit = np.polyfit(dep.times, pts[:, 0], 1)
    assert np.allclose(np.polyval(fit, dep.times), pts[:, 0], atol=0.02)


@settings(max_examples=60, deadline=None)
@given(st.floats(0, 1e3), st.floats(1e-9, 1e4))
def test_nice_ticks_cover_the_range_with_round_steps(lo, span):
    assume(span > 1e-6 * (1 + lo))  # finer ranges than this are below float resolution
    hi = lo + span
    ticks = nice_ticks(lo, hi)
    assert ticks[0] <= lo * (1 + 1e-9) + 1e-12 and ticks[-1] >= hi * (1 - 1e-9)
    assert 2 <= len(ticks) <= 12
    step = np.diff(ticks)
    assert np.allclose(step, step[0], rtol=1e-4)
    mant = step[0] / 10 ** np.floor(np.log10(step[0]) + 1e-9)
    assert any(np.isclose(mant, m, rtol=1e-4) for m in (1, 2, 2.5, 5, 10))


# -- the files -------------------------------------------------------------------------

def test_write_pictures_writes_the_four_files_and_nothing_else(ring, jammed, tmp_path):
    s, dep = ring
    paths = write_pictures(s, dep, tmp_path / "out", before=jammed)
    assert [p.name for p in paths] == list(PICTURES)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(PICTURES)
    assert (tmp_path / "out" / "deployment.gif").read_bytes()[:6] == b"GIF89a"
    for name in ("deployment.svg", "deflection.svg"):
        ET.fromstring((tmp_path / "out" / name).read_text())
    assert "before optimisation" in (tmp_path / "out" / "deflection.svg").read_text()


def test_write_pictures_names_a_bad_before(ring, tmp_path):
    s, dep = ring
    with pytest.raises(StructureError, match="before"):
        write_pictures(s, dep, tmp_path, before=dep)
    assert not any(tmp_path.iterdir())


def test_deflection_plot_takes_other_legend_names(ring, jammed):
    text = " ".join(ET.fromstring(deflection_svg(ring[1], before=jammed[1],
                                                 labels=("straight", "angulated"))).itertext())
    assert "straight: D_max" in text and "angulated: D_max" in text
    assert "optimisation" not in text
