"""Print outputs as a user gets them: plates, assembly, STEP, clearance report, command."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scissorfab.cli import main
from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.printed.print_job import fabricate_print
from scissorfab.io.structure_file import read_structure, write_structure

COLLIDING = dict(half=30.0, lines=(58.5, 59.8))   # see test_clearance: wide arms collide


@pytest.fixture(scope="module")
def tong(tmp_path_factory):
    structure = lazy_tong(2)
    params = FabricationParams()
    out = tmp_path_factory.mktemp("tong")
    return structure, params, out, fabricate_print(structure, params, out, samples=11)


def _objects(path: Path) -> dict:
    scene = trimesh.load(str(path), force="scene")
    return {name: geom for name, geom in scene.geometry.items()}


def test_every_output_is_written_and_the_parameters_are_recorded(tong):
    structure, params, out, result = tong
    assert result.success and result.status == 0
    names = {p.name for p in result.files}
    assert names == {"clearance.json", "plate.3mf", "plate.stl", "assembly.stl",
                     "assembly.step", "structure.json"}
    assert all((out / n).stat().st_size > 0 for n in names)
    back = read_structure(out / "structure.json")
    assert dict(back.fabrication) == params.to_dict()
    assert FabricationParams.from_mapping(dict(back.fabrication)) == params
    report = json.loads((out / "clearance.json").read_text())
    assert report["collisions"] == [] and report["samples"] == 13
    assert report["deflection_ratio"] == pytest.approx(report["D_max"] / params.hole_clearance)
    assert report["deflection_warning"] is False


def test_plate_holds_one_named_watertight_object_per_part_flat_and_apart(tong):
    structure, params, out, result = tong
    objects = _objects(out / "plate.3mf")
    n_joints = len(structure.topology.connections)
    expected = set(structure.topology.ids) | {f"J{k + 1:03d}" for k in range(n_joints)} | {
        f"J{k + 1:03d}C" for k in range(n_joints)}
    assert set(objects) == expected and result.n_parts == len(expected)
    boxes = []
    for name, mesh in objects.items():
        assert mesh.is_watertight, name
        (x0, y0, z0), (x1, y1, _) = mesh.bounds
        assert z0 == pytest.approx(0.0, abs=1e-9), name            # flat on the plate
        assert 0 <= x0 and x1 <= params.plate[0] and 0 <= y0 and y1 <= params.plate[1]
        boxes.append((x0, y0, x1, y1))
    b = np.array(boxes)
    apart = ((b[:, None, 2] + params.spacing - 1e-6 <= b[None, :, 0])
             | (b[None, :, 2] + params.spacing - 1e-6 <= b[:, None, 0])
             | (b[:, None, 3] + params.spacing - 1e-6 <= b[None, :, 1])
             | (b[None, :, 3] + params.spacing - 1e-6 <= b[:, None, 1]))
    np.fill_diagonal(apart, True)
    assert apart.all()
    stl = trimesh.load(str(out / "plate.stl"), process=False)
    assert stl.volume == pytest.approx(sum(m.volume for m in objects.values()), rel=1e-6)


def test_parts_go_on_several_plates_when_one_is_too_small(tmp_path):
    structure = lazy_tong(3)
    params = FabricationParams(plate=(76.0, 50.0))     # room for four 66 mm arms a plate
    result = fabricate_print(structure, params, tmp_path, samples=3)
    assert result.n_plates > 1
    files = sorted(tmp_path.glob("plate*.3mf"))
    assert {f.name for f in files} == {"plate.3mf"} | {f"plate-{k}.3mf"
                                                       for k in range(2, result.n_plates + 1)}
    assert len(list(tmp_path.glob("plate*.stl"))) == result.n_plates
    total = 0
    for f in files:
        for mesh in _objects(f).values():
            (x0, y0, _), (x1, y1, _) = mesh.bounds
            assert 0 <= x0 and x1 <= 76 and 0 <= y0 and y1 <= 50
            total += 1
    assert total == result.n_parts


def test_assembly_stl_is_every_part_at_t0_in_its_layer(tong):
    structure, params, out, result = tong
    mesh = trimesh.load(str(out / "assembly.stl"), process=False)
    plate_volume = sum(m.volume for m in _objects(out / "plate.3mf").values())
    assert mesh.volume == pytest.approx(plate_volume, rel=1e-6)   # the same parts, moved
    (x0, y0, z0), (x1, y1, z1) = mesh.bounds
    assert z0 == pytest.approx(-params.head_height)
    assert z1 == pytest.approx(params.stack_height + params.head_height)
    pins = structure.pin_positions
    assert x0 < pins[:, 0].min() and x1 > pins[:, 0].max()


def test_step_reads_back_one_valid_named_solid_per_part_with_exact_holes(tong):
    import build123d
    structure, params, out, result = tong
    shape = build123d.import_step(str(out / "assembly.step"))
    solids = shape.solids()
    n_joints = len(structure.topology.connections)
    assert len(solids) == structure.n_arms + 2 * n_joints
    assert all(s.is_valid for s in solids)
    labels = [c.label for c in shape.children]
    assert set(structure.topology.ids) <= set(labels) and len(set(labels)) == len(solids)
    r = params.hole_diameter / 2
    for child in shape.children:
        if child.label in structure.topology.ids:
            radii = [f.radius for f in child.faces()
                     if f.geom_type == build123d.GeomType.CYLINDER]
            assert sum(abs(x - r) < 1e-9 for x in radii) == 3, child.label


def _prusa(*args, timeout=300):
    return subprocess.run(["prusa-slicer", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.external
def test_prusaslicer_reads_the_plate_as_manifold_parts_and_slices_it(tong, tmp_path):
    if shutil.which("prusa-slicer") is None:
        pytest.skip("prusa-slicer is not installed (apt-get install prusa-slicer)")
    structure, params, out, result = tong
    info = _prusa("--info", out / "plate.3mf").stdout
    assert info.count("manifold = yes") == result.n_parts
    assert "manifold = no" not in info
    info = _prusa("--info", out / "plate.stl").stdout
    assert "manifold = yes" in info
    assert int(re.search(r"number_of_parts\s*=\s*(\d+)", info).group(1)) == result.n_parts
    w, d = params.plate
    gcode = tmp_path / "plate.gcode"
    done = _prusa("--export-gcode", out / "plate.3mf", "--bed-shape",
                  f"0x0,{w:g}x0,{w:g}x{d:g},0x{d:g}", "-o", gcode)
    assert done.returncode == 0, done.stderr[-2000:]
    assert gcode.stat().st_size > 10000 and "G1" in gcode.read_text()[:200000]


def test_a_collision_stops_the_build_unless_allowed(tmp_path):
    structure = lazy_tong(3, **COLLIDING)
    params = FabricationParams(arm_width=10.0)
    stopped = fabricate_print(structure, params, tmp_path / "a", samples=11)
    assert stopped.status == 1 and not stopped.success
    assert [p.name for p in stopped.files] == ["clearance.json"]
    # the STEP export started beside the check is stopped, and leaves nothing behind
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["clearance.json"]
    report = json.loads((tmp_path / "a" / "clearance.json").read_text())
    first = report["collisions"][0]
    assert first["kind"] == "arm-arm" and first["t"] > 0.45
    assert {first["a"], first["b"]} <= set(structure.topology.ids)
    built = fabricate_print(structure, params, tmp_path / "b", samples=11, allow_collisions=True)
    assert built.success and (tmp_path / "b" / "plate.3mf").exists()
    assert any(w.startswith("collisions:") for w in built.warnings)


def test_deflection_above_half_the_clearance_is_flagged(tmp_path):
    # straight arms cannot keep a ring closed: it deflects, then locks
    structure = hoberman_ring(12, straight=True)
    narrow = dict(arm_width=7.0, pin_diameter=2.5, head_diameter=6.0)
    tight = fabricate_print(structure, FabricationParams(hole_clearance=0.1, **narrow),
                            tmp_path / "tight", samples=11)
    loose = fabricate_print(structure, FabricationParams(hole_clearance=1.2, **narrow),
                            tmp_path / "loose", samples=11)
    for result, flagged in ((tight, True), (loose, False)):
        report = json.loads((result.out_dir / "clearance.json").read_text())
        ratio = report["D_max"] / report["hole_clearance"]
        assert report["deflection_ratio"] == pytest.approx(ratio)
        assert report["deflection_warning"] is flagged is (ratio > 0.5)
        assert any(w.startswith("deflection:") for w in result.warnings) is flagged


def test_m3_hardware_is_in_the_assembly_but_not_on_the_plate(tmp_path):
    structure = lazy_tong(2)
    result = fabricate_print(structure, FabricationParams(pin_kind="m3"), tmp_path, samples=3)
    assert set(_objects(tmp_path / "plate.3mf")) == set(structure.topology.ids)
    import build123d
    solids = build123d.import_step(str(tmp_path / "assembly.step")).solids()
    assert len(solids) == structure.n_arms + 4 * result.plan.n_joints


def test_fabricate_command_builds_and_prints_the_bill(tmp_path, capsys):
    path = tmp_path / "tong.structure.json"
    write_structure(lazy_tong(2), path)
    assert main(["fabricate", str(path), "--out", str(tmp_path / "out"), "--samples", "5",
                 "--hole-clearance", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "Bill of materials" in out and "plate.3mf" in out
    assert (tmp_path / "out" / "bom.csv").exists()
    record = read_structure(tmp_path / "out" / "structure.json").fabrication
    assert record["hole_clearance"] == 0.3


def test_fabricate_command_fails_on_collisions_listing_them(tmp_path, capsys):
    path = tmp_path / "tong.structure.json"
    write_structure(lazy_tong(3, **COLLIDING), path)
    code = main(["fabricate", str(path), "--out", str(tmp_path / "out"), "--samples", "11",
                 "--arm-width", "10"])
    captured = capsys.readouterr()
    assert code == 1
    assert "collide" in captured.err and "--allow-collisions" in captured.err
    assert re.search(r"S01U0\dA\d x S01U0\dA\d \(arm-arm\) from t = 0\.\d+", captured.out)
    assert not (tmp_path / "out" / "plate.3mf").exists()


def test_fabricate_command_refuses_bad_parameters_in_one_line(tmp_path, capsys):
    path = tmp_path / "tong.structure.json"
    write_structure(lazy_tong(2), path)
    code = main(["fabricate", str(path), "--out", str(tmp_path / "out"), "--arm-width", "4"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "fabrication.pin_diameter" in err[0] and "arm_width" in err[0]
    assert not (tmp_path / "out").exists()


def test_fabricate_command_hands_wood_to_the_wood_outputs(tmp_path, capsys):
    path = tmp_path / "tong.structure.json"
    write_structure(lazy_tong(2), path)
    assert main(["fabricate", str(path), "--out", str(tmp_path / "out"),
                 "--process", "wood"]) == 0
    written = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"bom.csv", "bom.md"} <= written and any(n.endswith(".dxf") for n in written)
    assert "plate.3mf" not in written


def test_coupon_command_writes_a_named_printable_coupon(tmp_path, capsys):
    assert main(["coupon", "--out", str(tmp_path), "--hole-clearance", "0.3"]) == 0
    assert "0.20, 0.25, 0.30, 0.35, 0.40" in capsys.readouterr().out
    assert set(_objects(tmp_path / "coupon.3mf")) == {"coupon", "pin", "cap"}
    assert all(m.is_watertight for m in _objects(tmp_path / "coupon.3mf").values())


def test_step_arms_have_the_volume_of_the_printed_arms(tmp_path):
    import build123d
    from scissorfab.core.model.examples import unit_structure
    from scissorfab.core.model.structure import Arm, ScissorUnit
    from scissorfab.fab.pins import plan_pins
    from scissorfab.fab.solids import arm_solid
    from scissorfab.fab.printed.step import arm_outline_edges, write_step

    # a 150 degree bend (plain outline) and a 15 degree one (the slots are united)
    unit = ScissorUnit(Arm.from_beams(30, np.radians(150), 30, heading=0.3),
                       Arm.from_beams(20, np.radians(15), 20, heading=2.0, bend=-1))
    structure = unit_structure(unit, left_line=20.0)
    assert arm_outline_edges(structure.pins[0], 3.0) is not None
    assert arm_outline_edges(structure.pins[1], 3.0) is None
    params = FabricationParams(engrave_depth=0.0)
    path = write_step(structure, params, plan_pins(structure, params), tmp_path / "a.step")
    shape = build123d.import_step(str(path))
    volumes = {c.label: c.volume for c in shape.children}
    for k, ident in enumerate(structure.topology.ids):
        mesh, _, _ = arm_solid(structure.pins[k], params)
        # exact arcs hold a little more than inscribed polygons
        assert volumes[ident] == pytest.approx(mesh.volume(), rel=2e-3)
        assert volumes[ident] >= mesh.volume()


def test_layout_keeps_parts_apart_on_the_plate_and_refuses_a_part_too_big():
    from scissorfab.errors import FabricationError
    from scissorfab.fab.printed.layout import EDGE, lay_out

    rng = np.random.default_rng(3)
    outlines, dims = [], []
    for _ in range(60):
        w, h, turn = rng.uniform(2, 40), rng.uniform(2, 12), rng.uniform(0, np.pi)
        dims.append(w * h)
        rect = np.array([[0, 0], [w, 0], [w, h], [0, h]]) - [w / 2, h / 2]
        c, s = np.cos(turn), np.sin(turn)
        outlines.append(rect @ np.array([[c, s], [-s, c]]) + rng.uniform(-50, 50, 2))
    layout = lay_out(outlines, [f"p{k}" for k in range(60)], plate=(100, 80), spacing=2.0)
    assert layout.n_plates >= 2
    for p in range(layout.n_plates):
        idx = layout.on_plate(p)
        placed = [outlines[k] @ layout.transforms[k][:2, :2].T + layout.transforms[k][:2, 3]
                  for k in idx]
        lo = np.array([q.min(axis=0) for q in placed])
        hi = np.array([q.max(axis=0) for q in placed])
        assert (lo >= EDGE - 1e-9).all() and (hi <= np.array([100, 80]) - EDGE + 1e-9).all()
        # each rectangle turned square to the plate: its box is no bigger than itself
        assert np.allclose(np.prod(hi - lo, axis=1), np.array(dims)[idx])
        g = 2 - 1e-9
        sep = ((hi[:, None, 0] + g <= lo[None, :, 0]) | (hi[None, :, 0] + g <= lo[:, None, 0])
               | (hi[:, None, 1] + g <= lo[None, :, 1]) | (hi[None, :, 1] + g <= lo[:, None, 1]))
        np.fill_diagonal(sep, True)
        assert sep.all()
    with pytest.raises(FabricationError, match=r"^fabrication\.plate: part big \(120\.0 x"):
        lay_out([np.array([[0, 0], [120, 0], [120, 5], [0, 5]])], ["big"], plate=(100, 80),
                spacing=2.0)


def test_the_step_written_beside_the_rest_is_the_one_written_in_turn(tong, tmp_path):
    """assembly.step comes from a forked process while the solids are made; it is the
    file a fresh process writes in turn, byte for byte (with a fixed header time). Both
    run in fresh interpreters: OpenCASCADE numbers its entities by what it exported
    before in the same process, and a process that has loaded it writes in turn."""
    structure, _, _, _ = tong
    write_structure(structure.with_records(fabrication=FabricationParams().to_dict()),
                    tmp_path / "s.json")
    common = ("from scissorfab.io.structure_file import read_structure\n"
              "from scissorfab.fab.params import FabricationParams\n"
              f"s = read_structure({str(tmp_path / 's.json')!r})\n"
              "p = FabricationParams.from_mapping(dict(s.fabrication))\n")
    beside = common + ("from scissorfab.fab.printed.print_job import fabricate_print\n"
                       f"assert fabricate_print(s, p, {str(tmp_path / 'fab')!r}, "
                       "samples=11).success\n")
    in_turn = common + ("from scissorfab.fab.pins import plan_pins\n"
                        "from scissorfab.fab.printed.step import write_step\n"
                        f"write_step(s, p, plan_pins(s, p), {str(tmp_path / 'turn.step')!r})\n")
    env = dict(os.environ, SOURCE_DATE_EPOCH="1700000000")
    for code in (beside, in_turn):
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=300, env=env)
        assert run.returncode == 0, run.stderr
    made = (tmp_path / "fab" / "assembly.step").read_bytes()
    assert made == (tmp_path / "turn.step").read_bytes()
    assert not [p for p in (tmp_path / "fab").iterdir() if p.name.startswith(".step")]


def test_fabrication_modules_leave_build123d_unimported_until_step():
    code = ("import sys, scissorfab.fab.printed.print_job, scissorfab.fab.printed.coupon, "
            "scissorfab.cli.fabricate;"
            "print('build123d' in sys.modules, 'OCP' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


def test_fabricate_command_refuses_wood_slats_that_collide(tmp_path, capsys):
    from test_build import _wood_tong

    from scissorfab.io.design_file import parse_design
    from scissorfab.pipeline import design_structure

    design = parse_design(_wood_tong(80.0, 20.0))     # 20 mm slats lying on each other
    path = tmp_path / "tong.structure.json"
    write_structure(design_structure(design).structure, path)
    out = tmp_path / "out"
    assert main(["fabricate", str(path), "--out", str(out), "--samples", "11"]) == 1
    err = capsys.readouterr().err
    assert "slats collide during the deployment" in err
    assert sorted(p.name for p in out.iterdir()) == [".scissorfab-outputs.json", "clearance.json"]
    assert json.loads((out / "clearance.json").read_text())["collisions"]
    assert main(["fabricate", str(path), "--out", str(out), "--samples", "11",
                 "--allow-collisions"]) == 0
    assert {"clearance.json", "cutlist.dxf", "bom.csv"} <= {p.name for p in out.iterdir()}
