"""Outputs never land on a device, an input or a folder of the user's own files, and each
command's outputs arrive together or not at all. Every refusal is one line, exit 2,
before any work."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from scissorfab.cli import main
from scissorfab.core.model.examples import lazy_tong
from scissorfab.io.structure_file import write_structure

ROOT = Path(__file__).resolve().parents[1]
LINE_ARC = ROOT / "designs" / "line-arc.toml"
TONG = """name = "tong"
[source]
closed = false
points = [[0, 0], [60, 0]]
[target]
closed = false
points = [[0, 0], [150, 0]]
"""


@pytest.fixture
def no_design_work(monkeypatch):
    """Fail if the run gets as far as constructing a structure."""
    import scissorfab.pipeline as pipeline

    def construct(*args, **kwargs):
        raise AssertionError("the output path was checked only after the design work")

    monkeypatch.setattr(pipeline, "design_structure", construct)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_a_device_as_the_structure_file_is_refused_and_stays_a_device(tmp_path, capsys,
                                                                      no_design_work):
    if os.geteuid() != 0:
        pytest.skip("making a device node needs root")
    null = tmp_path / "null"
    os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))   # a second /dev/null
    assert main(["design", str(LINE_ARC), "-o", str(null), "--no-optimize"]) == 2
    assert "is a device, not a file" in _one_line(capsys)
    assert stat.S_ISCHR(os.stat(null).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]


def test_a_fifo_as_the_structure_file_is_refused(tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert main(["design", str(LINE_ARC), "-o", str(fifo)]) == 2
    assert "is a FIFO" in _one_line(capsys)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_the_design_file_itself_is_never_the_output(tmp_path, capsys):
    design = tmp_path / "d.toml"
    design.write_text(TONG)
    assert main(["design", str(design), "-o", str(design)]) == 2
    assert "is an input of this run" in _one_line(capsys)
    assert design.read_text() == TONG


def test_a_structure_file_named_report_json_is_refused(tmp_path, capsys):
    design = tmp_path / "d.toml"
    design.write_text(TONG)
    assert main(["design", str(design), "-o", str(tmp_path / "out" / "report.json")]) == 2
    assert "report.json is written beside the structure file" in _one_line(capsys)
    assert not (tmp_path / "out").exists()


def test_design_names_both_files_it_writes_and_leaves_no_staging(tmp_path, capsys):
    design = tmp_path / "d.toml"
    design.write_text(TONG)
    out = tmp_path / "o" / "tong.json"
    assert main(["design", str(design), "-o", str(out), "--no-optimize"]) == 0
    text = capsys.readouterr().out
    assert f"wrote    {out} and {out.with_name('report.json')}" in text
    assert sorted(p.name for p in out.parent.iterdir()) == ["report.json", "tong.json"]


def test_build_into_the_designs_own_folder_is_refused_before_any_work(tmp_path, capsys,
                                                                       no_design_work):
    design = tmp_path / "d.toml"
    design.write_text(TONG)
    (tmp_path / "deployment.svg").write_text("<svg/>")       # the user's own picture
    assert main(["build", str(design), "--out", str(tmp_path)]) == 2
    assert "holds d.toml, an input of this run" in _one_line(capsys)
    assert (tmp_path / "deployment.svg").read_text() == "<svg/>"


def test_build_into_a_folder_of_other_files_is_refused_and_nothing_is_deleted(tmp_path,
                                                                             capsys):
    design = tmp_path / "d.toml"
    design.write_text(TONG)
    out = tmp_path / "mine"
    out.mkdir()
    for name in ("plate-7.stl", "holiday.jpg"):
        (out / name).write_text("mine")
    assert main(["build", str(design), "--out", str(out)]) == 2
    err = _one_line(capsys)
    assert "holds files that are not scissorfab's outputs (holiday.jpg)" in err
    assert sorted(p.name for p in out.iterdir()) == ["holiday.jpg", "plate-7.stl"]


def test_the_filesystem_root_is_never_an_output_folder(tmp_path, capsys):
    design = tmp_path / "d.toml"
    design.write_text(TONG)
    assert main(["build", str(design), "--out", "/"]) == 2
    assert "filesystem's root" in _one_line(capsys)


@pytest.mark.parametrize("name", ["..", ".", "a\u2028b", "a\u0085b", "evil\u202etxt.exe",
                                  "tab\there"])
def test_a_design_name_that_is_not_one_safe_folder_is_refused(tmp_path, capsys,
                                                              monkeypatch, name):
    design = tmp_path / "d.toml"
    escaped = "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in name)
    design.write_text(f'name = "{escaped}"\n' + TONG.partition("\n")[2])
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plate-7.stl").write_text("unrelated")
    assert main(["build", str(design)]) == 2
    assert "name: must be at most 120 characters, not '.' or '..'" in _one_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.toml", "plate-7.stl"]


def _tong_structure(tmp_path) -> Path:
    path = tmp_path / "tong.structure.json"
    write_structure(lazy_tong(3), path)
    return path


def test_fabricate_stages_its_outputs_so_a_failure_leaves_the_old_ones(tmp_path, capsys,
                                                                     monkeypatch):
    import scissorfab.fab.printed.print_job as print_job

    path = _tong_structure(tmp_path)
    out = tmp_path / "out"
    assert main(["fabricate", str(path), "--out", str(out), "--samples", "3"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert {"clearance.json", "plate.3mf", "assembly.step", "bom.md"} <= set(before)

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device", "assembly.step")

    monkeypatch.setattr(print_job, "write_step", broken)
    capsys.readouterr()
    assert main(["fabricate", str(path), "--out", str(out), "--samples", "3",
                 "--arm-width", "7"]) == 2
    last = capsys.readouterr().err.splitlines()[-1]     # after the progress lines
    assert last == "scissorfab fabricate: error: assembly.step: cannot be written (No space " \
                   "left on device)"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]


def test_fabricate_refuses_to_write_over_the_structure_it_reads(tmp_path, capsys):
    path = _tong_structure(tmp_path)
    assert main(["fabricate", str(path), "--out", str(tmp_path)]) == 2
    assert "an input of this run" in _one_line(capsys)
