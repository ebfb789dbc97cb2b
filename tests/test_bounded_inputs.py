"""Nothing a user types makes a command run for ever or read without end: every input is
bounded and refused up front in one line, exit 2.

Commands that could hang are run in a subprocess with a timeout, so that a regression
fails the test instead of stopping the suite; "up front" is shown by the expensive step
never being reached, not by a stopwatch."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from scissorfab.cli import main

ROOT = Path(__file__).resolve().parents[1]
RING = ROOT / "designs" / "hoberman-ring.structure.json"
SQUARE_TO_CIRCLE = """[source]
closed = true
points = [[0, 0], [60, 0], [60, 60], [0, 60]]
[target]
shape = "circle"
radius = 120
"""


def _run(args, timeout=60):
    return subprocess.run([sys.executable, "-m", "scissorfab", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def _one_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_a_fifo_as_the_design_is_refused_at_once(tmp_path):
    fifo = tmp_path / "design.toml"
    os.mkfifo(fifo)
    done = _run(["design", str(fifo), "-o", str(tmp_path / "s.json")], timeout=30)
    assert done.returncode == 2
    assert "is a FIFO, not a design file" in _one_line(done.stderr)


def test_dev_zero_as_the_design_is_refused_at_once(tmp_path):
    done = _run(["design", "/dev/zero", "-o", str(tmp_path / "s.json")], timeout=30)
    assert done.returncode == 2
    assert "/dev/zero: is a device, not a design file" in _one_line(done.stderr)


def test_a_design_file_larger_than_the_cap_is_refused_unread(tmp_path, capsys):
    big = tmp_path / "big.toml"
    big.write_text(SQUARE_TO_CIRCLE + "# " + "x" * (10 * 2**20) + "\n")
    assert main(["design", str(big), "-o", str(tmp_path / "s.json")]) == 2
    assert "larger than the 10.0 MB a design file may be" in _one_line(capsys.readouterr().err)


def _use_bomb(levels: int, fan: int = 10) -> str:
    defs = ['<path id="l0" d="M0 0 L10 0 L10 10 Z"/>']
    for k in range(1, levels + 1):
        uses = "".join(f'<use href="#l{k - 1}"/>' for _ in range(fan))
        defs.append(f'<g id="l{k}">{uses}</g>')
    return ('<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
            f'viewBox="0 0 100 100"><defs>{"".join(defs)}</defs>'
            f'<use href="#l{levels}"/><path d="M0 0 L50 0 L50 50 Z"/></svg>')


def test_a_use_bomb_is_refused_before_it_is_expanded(tmp_path, capsys, monkeypatch):
    import svgelements

    def expand(*args, **kwargs):
        raise AssertionError("the document was parsed and its clones expanded")

    monkeypatch.setattr(svgelements.SVG, "parse", expand)
    (tmp_path / "bomb.svg").write_text(_use_bomb(6))        # a million clones
    design = tmp_path / "d.toml"
    design.write_text('[source]\nsvg = "bomb.svg"\n' + SQUARE_TO_CIRCLE.partition("[target]")[1]
                      + SQUARE_TO_CIRCLE.partition("[target]")[2])
    assert len((tmp_path / "bomb.svg").read_bytes()) < 2000
    assert main(["design", str(design), "-o", str(tmp_path / "s.json")]) == 2
    assert "<use> clones expand to" in _one_line(capsys.readouterr().err)


def test_a_few_use_clones_still_read(tmp_path):
    from scissorfab.io.svg import read_svg_curve

    (tmp_path / "ok.svg").write_text(_use_bomb(1, fan=3))
    curve = read_svg_curve(tmp_path / "ok.svg", tolerance=0.1, element_id=None)
    assert len(curve.points) >= 3


def test_a_dotted_key_of_fifty_thousand_parts_is_refused_before_parsing(tmp_path, capsys,
                                                                        monkeypatch):
    import scissorfab.io.design_file as design_file

    def parse(text):
        raise AssertionError("the TOML reader was given the file")

    monkeypatch.setattr(design_file.tomllib, "loads", parse)
    design = tmp_path / "d.toml"
    design.write_text(SQUARE_TO_CIRCLE + "[topology]\n" + "a" + ".a" * 50_000 + " = 1\n")
    assert main(["design", str(design), "-o", str(tmp_path / "s.json")]) == 2
    assert "a dotted key of more than 16 parts" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("command", [
    ["simulate", str(RING)],
    ["fabricate", str(RING), "--out", "{tmp}/f"],
    ["build", "--out", "{tmp}/b"],
    ["design", str(ROOT / "designs" / "line-arc.toml"), "-o", "{tmp}/s.json"],
])
def test_samples_beyond_the_design_files_cap_are_refused(tmp_path, capsys, command):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in command] + ["--samples", "10000000"]
    assert main(argv) == 2
    assert "--samples: must be at most 10,000" in _one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


def _ring(tmp_path, change, name="s.json") -> Path:
    data = json.loads(RING.read_text())
    change(data)
    path = tmp_path / name
    path.write_text(json.dumps(data) if isinstance(data, dict) else data)
    return path


def _refused(capsys, path, words):
    assert main(["simulate", str(path)]) == 2
    assert words in _one_line(capsys.readouterr().err)


def test_a_structure_of_too_many_arms_is_refused_before_it_is_read_through(tmp_path, capsys):
    def many(d):
        d["arms"] = [copy.deepcopy(d["arms"][0]) for _ in range(10_002)]

    _refused(capsys, _ring(tmp_path, many), "10,002 arms, more than the 10,000 of 5,000 units")


def test_a_400_digit_integer_is_refused_by_name(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(RING.read_text().replace('"unit": 1,', '"unit": 1' + "0" * 400 + ",", 1))
    _refused(capsys, path, "unit: must be a non-negative integer below 2^31")


def test_a_zero_length_anchor_is_a_user_error(tmp_path, capsys):
    def zero(d):
        d["anchor"]["t1"][1] = d["anchor"]["t1"][0]

    _refused(capsys, _ring(tmp_path, zero), "anchor.t1: its two pins coincide")


@pytest.mark.parametrize("arm_id, words", [
    ("S01\nU01A2", "must be 1 to 32 letters"),
    ("=HYPERLINK(1)", "must be 1 to 32 letters"),
    ("S01U01A1", "is also the id of arm 0"),
])
def test_arm_ids_are_unique_and_engravable(tmp_path, capsys, arm_id, words):
    def rename(d):
        d["arms"][1]["id"] = arm_id

    _refused(capsys, _ring(tmp_path, rename), words)


def test_a_ring_marked_closed_that_is_open_is_refused(tmp_path, capsys):
    def cut(d):
        d["connections"] = d["connections"][:-3]

    _refused(capsys, _ring(tmp_path, cut), "closed: is true, but the chain is open")


def test_a_nan_svg_transform_is_named(tmp_path, capsys):
    (tmp_path / "nan.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
        'viewBox="0 0 100 100"><path transform="matrix(NaN 0 0 1 0 0)" '
        'd="M0 0 L50 0 L50 50 Z"/></svg>')
    design = tmp_path / "d.toml"
    design.write_text('[source]\nsvg = "nan.svg"\n[target]\nshape = "circle"\nradius = 200\n')
    assert main(["design", str(design), "-o", str(tmp_path / "s.json")]) == 2
    assert "has a transform whose numbers are not all finite" in _one_line(
        capsys.readouterr().err)


def test_numpy_warnings_do_not_reach_the_user(tmp_path):
    design = tmp_path / "d.toml"
    design.write_text(SQUARE_TO_CIRCLE + "[topology]\nu0 = 5e-324\n")
    done = _run(["design", str(design), "-o", str(tmp_path / "s.json")])
    assert done.returncode == 2
    assert "RuntimeWarning" not in done.stderr
    _one_line(done.stderr)


TONG = ROOT / "designs" / "lazy-tong.structure.json"


@pytest.mark.parametrize("flags, words", [
    (["--plate", "1", "1"], "--plate: part S01U01A1 (66.0 x 6.0 mm) does not fit"),
    (["--process", "wood", "--sheet", "10", "10"], "--sheet: S01U01A1 needs 66.2 x 6.2 mm"),
    (["--thickness", "1e-9", "--engrave-depth", "0"], "--thickness: must be at least 0.4 mm"),
])
def test_fabricate_refuses_bad_flags_before_simulating_in_one_line(tmp_path, flags, words):
    out = tmp_path / "out"
    done = _run(["fabricate", str(TONG), "--out", str(out), *flags])
    assert done.returncode == 2
    assert words in _one_line(done.stderr)            # no progress line before it
    assert done.stdout == "" and not out.exists()
