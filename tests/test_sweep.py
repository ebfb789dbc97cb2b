"""Design sweeps: the grid, the records, the outputs, and the same records from a local
cluster and from a real Dask scheduler with two worker processes on this machine."""

from __future__ import annotations

import csv
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from scissorfab.cli import main
from scissorfab.errors import DesignError
from scissorfab.io.design_file import parse_design, read_design
from scissorfab.sweep import (RECORD_FIELDS, design_data, grid_candidates, pareto_front,
                              parse_vary, random_candidates, run_sweep)
from scissorfab.sweep.grid import toml_text
from scissorfab.sweep.report import csv_text

ROOT = Path(__file__).resolve().parents[1]
CHAIR = ROOT / "designs" / "line-chair.toml"
#: Four cheap candidates of the wooden chair (about 2 s each): some build, some collide.
CHAIR_VARIES = ("fabrication.arm_width=20,30", "topology.u0=150,250")


# --- the grid -----------------------------------------------------------------------------

def test_a_range_gives_evenly_spaced_values_with_both_ends():
    v = parse_vary("topology.u0=8:20:7")
    assert v.key == "topology.u0" and v.values == (8, 10, 12, 14, 16, 18, 20)
    assert all(isinstance(x, int) for x in v.values) and v.span == (8.0, 20.0)
    assert parse_vary("topology.ratio=2:3:3").values == (2, 2.5, 3)
    assert parse_vary("topology.ratio=2.0:3.0:2").values == (2.0, 3.0)


def test_a_list_takes_toml_values_and_bare_words():
    assert parse_vary("topology.ratio=2,2.5,3").values == (2, 2.5, 3)
    assert parse_vary("fabrication.process=print,wood").values == ("print", "wood")
    assert parse_vary("optimize.straight_arms=true,false").values == (True, False)
    assert parse_vary("fabrication.plate=[[220, 220], [256, 256]]").values == (
        [220, 220], [256, 256])


@pytest.mark.parametrize("spec, words", [
    ("topology.uo=8:20:7", "did you mean topology.u0"),
    ("fabrication.arm_widht=3", "did you mean fabrication.arm_width"),
    ("u0=8", "not a design key"),
    ("topology.u0=8:20:0", "COUNT must be 1"),
    ("topology.u0=a:b:3", "must be numbers"),
    ("topology.u0", "KEY=START:STOP:COUNT"),
    ("topology.u0=[1,", "not a TOML value"),
])
def test_a_bad_vary_is_refused_naming_the_option(spec, words):
    with pytest.raises(DesignError, match="--vary") as err:
        parse_vary(spec)
    assert words in str(err.value)


def test_the_grid_is_every_combination_last_key_fastest():
    data = design_data(CHAIR)
    cands = grid_candidates(data, [parse_vary(v) for v in CHAIR_VARIES])
    assert [c.values for c in cands] == [
        {"fabrication.arm_width": w, "topology.u0": u} for w in (20, 30) for u in (150, 250)]
    assert [c.index for c in cands] == [1, 2, 3, 4]
    assert len({c.key for c in cands}) == 4
    for c in cands:
        design = parse_design(c.text)
        assert design.fabrication.arm_width == c.values["fabrication.arm_width"]
        assert design.topology["u0"] == c.values["topology.u0"]
        assert design.name == f"line-chair-{c.index:03d}"


def test_a_grid_too_large_is_refused_before_anything_runs():
    data = design_data(CHAIR)
    with pytest.raises(DesignError, match="more than 10,000"):
        grid_candidates(data, [parse_vary("topology.u0=100:300:200"),
                               parse_vary("fabrication.arm_width=10:30:100")])


def test_random_candidates_stay_in_their_ranges_and_repeat_with_the_seed():
    data = design_data(CHAIR)
    varies = [parse_vary("topology.u0=150.0:250.0:2"), parse_vary("topology.units_per_edge=1:3:3"),
              parse_vary("fabrication.process=wood")]
    a = random_candidates(data, varies, 20, seed=7)
    assert [c.values for c in a] == [c.values for c in random_candidates(data, varies, 20,
                                                                          seed=7)]
    assert [c.values for c in a] != [c.values for c in random_candidates(data, varies, 20,
                                                                          seed=8)]
    for c in a:
        assert 150.0 <= c.values["topology.u0"] <= 250.0
        assert c.values["topology.units_per_edge"] in (1, 2, 3)
        assert c.values["fabrication.process"] == "wood"


def test_scale_multiplies_both_shapes():
    data = design_data(CHAIR)
    base = read_design(CHAIR)
    (c,) = grid_candidates(data, [parse_vary("scale=2")])
    scaled = parse_design(c.text)
    assert scaled.source.points == pytest.approx(2 * base.source.points)
    assert scaled.target.points == pytest.approx(2 * base.target.points)


@pytest.mark.parametrize("path", sorted((ROOT / "designs").glob("*.toml")), ids=lambda p: p.stem)
def test_candidate_text_reads_back_as_the_same_design(path):
    data = design_data(path)
    assert tomllib.loads(toml_text(data)) == data
    same, original = parse_design(toml_text(data)), read_design(path)
    assert same.source.points == pytest.approx(original.source.points, abs=0)
    assert same.target.points == pytest.approx(original.target.points, abs=0)
    assert dict(same.topology) == dict(original.topology)
    assert same.fabrication == original.fabrication


def test_toml_text_escapes_what_toml_must_escape():
    data = {"name": 'a "quoted"\\ name\twith\ncontrol \u0007 and é', "x": float("inf"),
            "t": {"odd key": [1, 2.5, True], "nested": {"a": 1}}}
    assert tomllib.loads(toml_text(data)) == data


# --- records and reports ------------------------------------------------------------------

def _record(status="built", **kw):
    r = dict.fromkeys(RECORD_FIELDS)
    r.update(status=status, **kw)
    return r


def test_the_pareto_front_keeps_only_candidates_no_other_beats_everywhere():
    records = {
        1: _record(E_shape=1.0, distinct_parts=10, diagonal=500.0),
        2: _record(E_shape=0.5, distinct_parts=20, diagonal=500.0),
        3: _record(E_shape=1.0, distinct_parts=12, diagonal=500.0),   # beaten by 1
        4: _record(E_shape=2.0, distinct_parts=8, diagonal=900.0),
        5: _record(E_shape=0.5, distinct_parts=20, diagonal=600.0),   # beaten by 2
        6: _record(status="refused", reason="collides"),
    }
    assert pareto_front(records) == [2, 1, 4]


def test_csv_cells_cannot_run_as_spreadsheet_formulas():
    data = design_data(CHAIR)
    cands = grid_candidates(data, [parse_vary('fabrication.material="=HYPERLINK(x)",oak')])
    text = csv_text(cands, {1: _record("refused", reason="=cmd|' /C calc'!A0")},
                    ["fabrication.material"])
    rows = list(csv.reader(text.splitlines()))
    assert rows[1][1] == "'=HYPERLINK(x)" and rows[1][rows[0].index("reason")].startswith("'=")
    assert rows[2][rows[0].index("status")] == "not run"


def test_sweep_command_refuses_an_unknown_key_in_one_line_and_writes_nothing(tmp_path,
                                                                           capsys):
    out = tmp_path / "sweep"
    status = main(["sweep", str(CHAIR), "--vary", "topology.u00=1,2", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert "--vary topology.u00=1,2" in err and "did you mean topology.u0" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_sweep_command_refuses_a_sweep_whose_every_candidate_is_invalid(tmp_path, capsys):
    status = main(["sweep", str(CHAIR), "--vary", "fabrication.arm_width=-1,-2",
                   "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert "no candidate is a valid design" in err and "fabrication.arm_width" in err


# --- running on Dask ----------------------------------------------------------------------

def _rows(path: Path) -> list:
    """sweep.csv rows without build_time_s, which is a measurement, not a result."""
    rows = list(csv.DictReader(path.read_text().splitlines()))
    for r in rows:
        r.pop("build_time_s")
    return rows


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "sweep"
    argv = ["sweep", str(CHAIR), "--workers", "2", "--out", str(out), "--quiet"]
    for v in CHAIR_VARIES:
        argv += ["--vary", v]
    assert main(argv) == 0
    return out


def test_a_local_sweep_writes_every_candidate_the_front_and_the_best_designs(local_sweep):
    rows = list(csv.DictReader((local_sweep / "sweep.csv").read_text().splitlines()))
    assert [r["candidate"] for r in rows] == ["1", "2", "3", "4"]
    assert set(rows[0]) == {"candidate", "fabrication.arm_width", "topology.u0",
                            *RECORD_FIELDS}
    built = [r for r in rows if r["status"] == "built"]
    refused = [r for r in rows if r["status"] == "refused"]
    assert built and refused, "the chair grid has candidates of both kinds"
    for r in built:
        assert int(r["units"]) > 0 and int(r["collisions"]) == 0 and float(r["least_gap"]) > 0
        assert float(r["E_shape"]) >= 0 and int(r["distinct_parts"]) >= 1
    for r in refused:
        assert "colliding" in r["reason"] or "not built" in r["reason"]
    svg = ET.parse(local_sweep / "pareto.svg").getroot()
    filled = [c for c in svg.iter("{http://www.w3.org/2000/svg}circle")
              if c.get("fill") != "none"]
    assert 1 <= len(filled) <= len(built)
    best = sorted(local_sweep.glob("best-*.toml"))
    assert best and len(best) == len(filled[:3])
    design = read_design(best[0])
    best_row = min(built, key=lambda r: float(r["E_shape"]))
    assert design.fabrication.arm_width == float(best_row["fabrication.arm_width"])


@pytest.fixture
def dask_cluster():
    """A real scheduler and two single-threaded worker processes on 127.0.0.1, stopped at
    the end of the test."""
    from scissorfab.sweep.processes import local_processes

    with local_processes(2, start_timeout=60) as address:
        yield address


def test_a_sweep_through_a_scheduler_gives_the_local_sweeps_rows(local_sweep, dask_cluster,
                                                                  tmp_path):
    from distributed import Client

    with Client(dask_cluster, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
    out = tmp_path / "remote"
    argv = ["sweep", str(CHAIR), "--scheduler", dask_cluster, "--out", str(out), "--quiet"]
    for v in CHAIR_VARIES:
        argv += ["--vary", v]
    assert main(argv) == 0
    assert _rows(out / "sweep.csv") == _rows(local_sweep / "sweep.csv")
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in local_sweep.iterdir())
    for best in local_sweep.glob("best-*.toml"):
        assert (out / best.name).read_text() == best.read_text()


def test_an_unreachable_scheduler_is_one_clear_error():
    cands = grid_candidates(design_data(CHAIR), [parse_vary("topology.u0=150")])
    from scissorfab.sweep import SweepError
    from scissorfab.sweep.processes import free_port

    with pytest.raises(SweepError, match="--scheduler tcp://127.0.0.1:.*cannot connect"):
        run_sweep(cands, scheduler=f"tcp://127.0.0.1:{free_port()}", connect_timeout=2)


@pytest.mark.slow
def test_ctrl_c_stops_the_sweep_and_writes_what_finished(tmp_path):
    import signal
    import subprocess

    out = tmp_path / "sweep"
    argv = [sys.executable, "-m", "scissorfab", "sweep", str(CHAIR), "--workers", "1",
            "--out", str(out), "--vary", "fabrication.arm_width=16,20,24",
            "--vary", "topology.u0=150:300:4"]
    # SIGINT as a user's terminal gives it: a test run started in the background (or after
    # a test that ended on an interrupt) hands it down ignored, and Python then never
    # raises KeyboardInterrupt
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        for line in proc.stderr:              # not a terminal: one progress line each
            if line.startswith("[") and " 2/12 done" in line:
                proc.send_signal(signal.SIGINT)
                break
        rest_out, rest_err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert "interrupted; the candidates that finished are written" in rest_err
    rows = list(csv.DictReader((out / "sweep.csv").read_text().splitlines()))
    statuses = [r["status"] for r in rows]
    assert len(rows) == 12 and statuses.count("not run") >= 1
    assert all(s in ("built", "refused") for s in statuses[:2])
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]


def test_a_design_that_is_not_a_regular_file_is_refused_like_build_refuses_it(tmp_path,
                                                                            capsys):
    import os

    fifo = tmp_path / "d.toml"
    os.mkfifo(fifo)
    assert main(["sweep", str(fifo), "--vary", "topology.u0=1,2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a FIFO, not a design file" in err
