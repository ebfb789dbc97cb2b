"""``[fabrication] printer``, the PrusaSlicer settings in plate.3mf, and the slicer's estimate
in the BOM."""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import trimesh

from scissorfab.cli import main
from scissorfab.core.model.examples import lazy_tong
from scissorfab.errors import DesignError, FabricationError
from scissorfab.fab.bom import write_bom
from scissorfab.fab.printed.mesh_export import PRUSASLICER_CONFIG
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.printed.print_job import fabricate_print
from scissorfab.fab.printers import PRINTERS, filament_for
from scissorfab.fab.printed.slicer import (SLICER_ENV, PlateEstimate, PrintEstimate, estimate_lines,
                                   estimate_plates, parse_duration, parse_gcode_estimate,
                                   project_config, slice_for_bom)
from scissorfab.io.design_file import parse_design
from scissorfab.io.structure_file import read_structure, write_structure

ROOT = Path(__file__).resolve().parent.parent
PRUSA_SLICER = shutil.which("prusa-slicer")
DESIGN = (ROOT / "scissorfab" / "data" / "default.toml").read_text()


def _design(fabrication: str):
    return parse_design(DESIGN + "\n[fabrication]\n" + fabrication, path=Path("d.toml"))


def _config(path: Path) -> dict:
    """The PrusaSlicer settings a 3MF carries: key -> value."""
    with zipfile.ZipFile(path) as z:
        text = z.read(PRUSASLICER_CONFIG).decode()
    return dict(line[2:].split(" = ", 1) for line in text.splitlines() if " = " in line)


@pytest.fixture(scope="module")
def mini_tong(tmp_path_factory):
    """A two-unit lazy tong laid out for a Prusa MINI (12 parts on one plate)."""
    out = tmp_path_factory.mktemp("mini")
    params = FabricationParams(printer="prusa-mini")
    return params, out, fabricate_print(lazy_tong(2), params, out, samples=3)


# -- the printer table and the key ------------------------------------------------------

def test_the_table_holds_the_common_printers_with_their_beds():
    beds = {"prusa-mk4": (250, 210), "prusa-mk4s": (250, 210), "prusa-mini": (180, 180),
            "prusa-core-one": (250, 220), "prusa-xl": (360, 360), "bambu-x1": (256, 256),
            "bambu-p1": (256, 256), "bambu-a1": (256, 256), "bambu-a1-mini": (180, 180),
            "creality-ender-3": (220, 220)}
    for name, bed in beds.items():
        assert PRINTERS[name].bed == bed, name
        assert PRINTERS[name].nozzle == 0.4 and PRINTERS[name].max_height >= 180
    assert "custom" not in PRINTERS


def test_a_named_printer_sets_the_plate_and_custom_keeps_plate_and_its_default():
    assert FabricationParams().printer == "custom"
    assert FabricationParams().plate == (220.0, 220.0)
    assert FabricationParams(printer="prusa-xl").plate == (360.0, 360.0)
    assert FabricationParams(printer="custom", plate=(300.0, 200.0)).plate == (300.0, 200.0)
    assert _design('printer = "bambu-a1-mini"').fabrication.plate == (180.0, 180.0)
    assert _design("plate = [200, 180]").fabrication.printer == "custom"


def test_an_unknown_printer_is_refused_in_one_line_listing_the_choices():
    with pytest.raises(DesignError) as exc:
        _design('printer = "mk4"')
    line = str(exc.value)
    assert "\n" not in line
    assert line.startswith("d.toml: fabrication.printer: must be one of ")
    assert "'custom'" in line and "'prusa-mk4'" in line and "'bambu-a1-mini'" in line
    assert line.endswith("got 'mk4'")
    with pytest.raises(DesignError, match=r"fabrication\.printer: .* got 3$"):
        _design("printer = 3")


def test_a_plate_other_than_the_named_printers_bed_is_refused_naming_both_keys():
    with pytest.raises(DesignError) as exc:
        _design('printer = "prusa-mk4"\nplate = [220, 220]')
    line = str(exc.value)
    assert line.startswith("d.toml: fabrication.plate: 220 x 220 mm is not the 250 x 210 mm "
                           "bed of printer 'prusa-mk4'")
    assert 'printer = "custom"' in line
    # the printer's own bed, given again, is no conflict: a structure's record holds both
    assert _design('printer = "prusa-mk4"\nplate = [250, 210]').fabrication.plate == (250, 210)


def test_the_record_keeps_the_printer_and_a_new_printer_or_plate_replaces_both():
    params = FabricationParams(printer="prusa-mk4")
    record = params.to_dict()
    assert record["printer"] == "prusa-mk4" and record["plate"] == [250.0, 210.0]
    assert FabricationParams.from_mapping(record) == params
    other = FabricationParams.from_mapping(record, printer="prusa-xl")
    assert (other.printer, other.plate) == ("prusa-xl", (360.0, 360.0))
    own = FabricationParams.from_mapping(record, plate=(300.0, 300.0))
    assert (own.printer, own.plate) == ("custom", (300.0, 300.0))
    with pytest.raises(FabricationError, match=r"^fabrication\.plate: .* printer 'prusa-xl'"):
        FabricationParams.from_mapping(record, printer="prusa-xl", plate=(300.0, 300.0))


def test_fabricate_names_the_printer_flag_of_an_unknown_printer(tmp_path, capsys):
    path = tmp_path / "tong.structure.json"
    write_structure(lazy_tong(2), path)
    code = main(["fabricate", str(path), "--out", str(tmp_path / "out"), "--printer", "x1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "--printer: must be one of" in err[0] and "'bambu-x1'" in err[0]


# -- the project settings in plate.3mf --------------------------------------------------

def test_filaments_are_found_by_the_type_the_material_names():
    assert filament_for("PLA") == (filament_for("Silk PLA")[0], True)
    assert filament_for("PETG-CF")[0].type == "PETG"
    assert filament_for("nylon")[0].type == "PA"
    pla, named = filament_for("unobtainium")
    assert pla.type == "PLA" and not named


def test_the_project_settings_follow_the_printer_and_the_material():
    config = project_config(FabricationParams(printer="prusa-core-one", material="PETG",
                                              density=1.27, spacing=4.0))
    lines = config.splitlines()
    assert all(line.startswith("; ") for line in lines)
    values = dict(line[2:].split(" = ", 1) for line in lines[1:])
    assert values["bed_shape"] == "0x0,250x0,250x220,0x220"
    assert values["max_print_height"] == "270" and values["nozzle_diameter"] == "0.4"
    assert values["filament_type"] == "PETG" and values["temperature"] == "240"
    assert values["filament_density"] == "1.27"
    assert values["layer_height"] == "0.2" and values["perimeters"] == "3"
    assert values["duplicate_distance"] == "4"       # the command line's arrangement gap


def test_every_plate_carries_the_settings_with_its_bed_and_parts_on_it(mini_tong):
    params, out, result = mini_tong
    values = _config(out / "plate.3mf")
    assert values["bed_shape"] == "0x0,180x0,180x180,0x180"
    assert values["filament_type"] == "PLA" and values["first_layer_temperature"] == "215"
    scene = trimesh.load(str(out / "plate.3mf"), force="scene")
    assert len(scene.geometry) == result.n_parts
    for name, mesh in scene.geometry.items():
        (x0, y0, _), (x1, y1, _) = mesh.bounds
        assert 0 <= x0 and x1 <= 180 and 0 <= y0 and y1 <= 180, name


def test_a_material_of_no_known_filament_type_is_a_warning(tmp_path):
    params = FabricationParams(material="mystery blend")
    result = fabricate_print(lazy_tong(1), params, tmp_path, samples=1)
    assert any(w.startswith("material: 'mystery blend'") for w in result.warnings)
    assert _config(tmp_path / "plate.3mf")["filament_type"] == "PLA"


# -- the estimate -----------------------------------------------------------------------

GCODE_END = """G1 X10 Y10
M84 ; disable motors
; filament used [mm] = 1793.44
; filament used [cm3] = 4.31
; filament used [g] = 5.35
; filament cost = 0.00
; total filament used [g] = 5.35
; total layers count = 38
; estimated printing time (normal mode) = 1d 2h 3m 4s
; estimated printing time (silent mode) = 1d 3h 0m 0s

; prusaslicer_config = begin
; bed_shape = 0x0,180x0,180x180,0x180
; prusaslicer_config = end
"""


def test_the_estimate_is_read_from_the_gcode_comments():
    found = parse_gcode_estimate(GCODE_END)
    assert found == {"time_text": "1d 2h 3m 4s", "seconds": 93784.0, "filament_mm": 1793.44,
                     "filament_cm3": 4.31, "filament_g": 5.35}
    assert parse_gcode_estimate("G28\n")["seconds"] is None
    assert parse_gcode_estimate("; filament used [mm] = 10.5, 2.5\n")["filament_mm"] == 13.0


def test_durations_in_prusaslicers_format():
    assert parse_duration("45s") == 45 and parse_duration("2h 0m 1s") == 7201
    with pytest.raises(ValueError):
        parse_duration("about an hour")


def test_the_bom_gets_each_plates_time_and_filament_and_the_totals(tmp_path):
    params = FabricationParams()
    estimate = PrintEstimate((PlateEstimate("plate.3mf", 5400.0, "1h 30m 0s", 3000.0, 7.2,
                                            8.9, 12.0),
                              PlateEstimate("plate-2.3mf", 1800.0, "30m 0s", 1000.0, 2.4,
                                            3.0, 9.0)), "", "PrusaSlicer-2.5.0")
    extra = estimate_lines(estimate, params, n_plates=2)
    bom = write_bom(lazy_tong(2), params, tmp_path, extra_lines=extra)
    rows = list(csv.DictReader((tmp_path / "bom.csv").open()))
    times = {r["size"]: r for r in rows if r["item"] == "print time"}
    assert times["plate.3mf"]["qty"] == "1.5" and times["plate.3mf"]["unit"] == "h"
    assert "PrusaSlicer-2.5.0" in times["plate.3mf"]["note"]
    assert times["all 2 plates"]["qty"] == "2" and times["all 2 plates"]["note"] == "2h 00m"
    grams = {r["size"]: r["qty"] for r in rows if r["item"] == "filament"}
    assert grams == {"plate.3mf: PLA 1.75 mm": "8.9", "plate-2.3mf: PLA 1.75 mm": "3",
                     "all 2 plates: PLA 1.75 mm": "11.9"}
    assert "| print time | all 2 plates | 2 | h |" in (tmp_path / "bom.md").read_text()
    assert "all 2 plates" in bom.table


def _fake_slicer(tmp_path: Path, body: str) -> str:
    script = tmp_path / "fake-slicer"
    script.write_text(f"#!{sys.executable}\nimport sys, time\n{body}\n")
    script.chmod(0o755)
    return str(script)


def test_a_missing_failing_or_slow_slicer_is_a_note_and_no_error(tmp_path, monkeypatch):
    plate = tmp_path / "plate.3mf"
    plate.write_bytes(b"not read")
    params = FabricationParams()
    monkeypatch.setenv(SLICER_ENV, str(tmp_path / "no-such-program"))
    (missing,) = slice_for_bom([plate], params)
    assert missing.note.startswith("prusa-slicer not found") and missing.qty == 1
    failing = _fake_slicer(tmp_path, "print('error: Objects could not fit on the bed')\n"
                                     "sys.exit(3)")
    monkeypatch.setenv(SLICER_ENV, failing)
    (failed,) = slice_for_bom([plate], params)
    assert ("failed on plate.3mf (exit 3): error: Objects could not fit on the bed"
            in failed.note)
    slow = _fake_slicer(tmp_path, "time.sleep(30)")
    estimate = estimate_plates([plate], program=slow, timeout=0.5)
    assert estimate.plates == () and "took over 0.5 s on plate.3mf" in estimate.note
    monkeypatch.setenv(SLICER_ENV, "")
    assert slice_for_bom([plate], params) == []          # turned off: no row at all


def test_fabricate_slices_unless_told_not_to_and_goes_on_when_slicing_fails(tmp_path,
                                                                          monkeypatch):
    path = tmp_path / "tong.structure.json"
    write_structure(lazy_tong(1), path)
    marker = tmp_path / "sliced"
    monkeypatch.setenv(SLICER_ENV, _fake_slicer(
        tmp_path, f"open({str(marker)!r}, 'a').write('x')\nsys.exit(1)"))
    assert main(["fabricate", str(path), "--out", str(tmp_path / "a"), "--samples", "1",
                 "--no-slice"]) == 0
    assert not marker.exists()
    assert "print time" not in (tmp_path / "a" / "bom.csv").read_text()
    assert main(["fabricate", str(path), "--out", str(tmp_path / "b"), "--samples", "1"]) == 0
    assert marker.exists()
    rows = list(csv.DictReader((tmp_path / "b" / "bom.csv").open()))
    assert rows[-1]["item"] == "print time" and "failed on plate.3mf" in rows[-1]["note"]
    assert read_structure(tmp_path / "b" / "structure.json").fabrication["printer"] == "custom"


@pytest.mark.external
@pytest.mark.skipif(PRUSA_SLICER is None, reason="needs prusa-slicer")
def test_prusaslicer_slices_the_plate_with_no_option_and_estimates_it(mini_tong, tmp_path):
    params, out, result = mini_tong
    gcode = tmp_path / "x.gcode"
    run = subprocess.run([PRUSA_SLICER, "--export-gcode", str(out / "plate.3mf"), "-o",
                          str(gcode)], capture_output=True, text=True, timeout=300,
                         stdin=subprocess.DEVNULL)
    assert run.returncode == 0, run.stderr[-2000:]
    text = gcode.read_text(errors="replace")
    assert text.count("\nG1 ") > 1000
    assert "; bed_shape = 0x0,180x0,180x180,0x180" in text
    assert "; filament_type = PLA" in text and "; temperature = 210" in text
    estimate = estimate_plates([out / "plate.3mf"], program=PRUSA_SLICER)
    assert estimate.note == "" and estimate.program.startswith("PrusaSlicer-")
    (plate,) = estimate.plates
    assert 60 < plate.seconds < 6 * 3600
    # 40 % infill and a skirt: less filament than the solid parts, but most of it
    solid_g = sum(m.volume for m in trimesh.load(str(out / "plate.3mf"), force="scene")
                  .geometry.values()) / 1000 * params.density
    assert 0.4 * solid_g < plate.filament_g < 1.2 * solid_g


def test_build_puts_the_slicers_estimate_of_every_plate_into_the_bom(tmp_path, monkeypatch):
    from scissorfab import build

    # A stand-in slicer that writes what PrusaSlicer writes at the end of a G-code.
    monkeypatch.setenv(SLICER_ENV, _fake_slicer(tmp_path, (
        "out = sys.argv[sys.argv.index('-o') + 1]\n"
        "open(out, 'w').write('; generated by PrusaSlicer 2.5.0+linux on 2026\\n'\n"
        f"                    + {GCODE_END!r})")))
    result = build(ROOT / "tests" / "fixtures" / "square-ring.toml", out=tmp_path / "ring",
                   optimize=False, allow_collisions=True, pictures=False)
    plates = sorted(p.name for p in result.paths if p.suffix == ".3mf")
    rows = [ln for ln in result.bom.lines if ln.item == "print time"]
    assert [ln.size for ln in rows[:len(plates)]] == plates
    assert rows[0].qty == round(93784 / 3600, 2) and "PrusaSlicer-2.5.0" in rows[0].note
    assert "print time" in (tmp_path / "ring" / "bom.md").read_text()
