"""One test per upstream API that scissorfab relies on.

Each test calls the library the way our code does, on a tiny input, and checks the answer,
so that an upstream release that changes an API fails one test named after that API
instead of dozens scattered over the suite. The versions installed are printed by
``python -m pytest -q tests/test_dependencies.py -rA`` (see ``test_versions_are_within_bounds``).

The last tests check the package's own import graph, in the order of its layers: no import
cycle anywhere; the core imports nothing of the package but itself and the exception
classes (``scissorfab.errors``, which imports nothing of the package); the pictures
(``scissorfab.viz``) never import the fabrication layer; and ``scissorfab.fab`` does not
import ``scissorfab.io``. Every import counts, those inside functions too
(they only put a cycle off until the call); those under ``if TYPE_CHECKING:`` do not run,
so they do not.
"""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import io
import re
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])  # counter-clockwise


def _circle(x, y, r, n=32):
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])


def _requirements() -> dict:
    """pyproject's dependencies as {name: specifier text}."""
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    out = {}
    for dep in deps:
        spec = dep.split(";")[0].strip()
        name = re.match(r"[A-Za-z0-9_.-]+", spec).group(0)
        out[name.lower()] = spec[len(name):].strip()
    return out


def _version_tuple(text: str) -> tuple:
    return tuple(int(p) for p in re.findall(r"\d+", text)[:3])


def test_versions_are_within_bounds():
    """Every installed dependency satisfies pyproject's bounds (what pip was asked for)."""
    for name, spec in _requirements().items():
        if name == "tomli" and sys.version_info >= (3, 11):
            continue
        have = _version_tuple(metadata.version(name))
        for clause in filter(None, (c.strip() for c in spec.split(","))):
            op, bound = re.match(r"(>=|<=|==|<|>)\s*(.+)", clause).groups()
            want = _version_tuple(bound)
            ok = {">=": have >= want, "<": have < want, "<=": have <= want,
                  ">": have > want, "==": have == want}[op]
            assert ok, f"{name} {metadata.version(name)} is outside {spec}"


def test_the_cad_libraries_have_an_upper_bound():
    """manifold3d and trimesh broke APIs at majors, build123d at 0.x minors."""
    reqs = _requirements()
    for name in ("manifold3d", "trimesh", "build123d", "ezdxf", "numpy"):
        assert "<" in reqs[name], f"{name} has no upper bound in pyproject.toml"


# --- manifold3d -------------------------------------------------------------------------

def test_manifold3d_cross_section_unites_overlapping_contours():
    """``CrossSection(contours)`` fills with the Positive rule (manifold3d 4 dropped the
    FillRule argument; our arm outlines are overlapping counter-clockwise capsules)."""
    import manifold3d as m3d
    a = m3d.CrossSection([SQUARE, SQUARE + [5.0, 0.0]])
    assert a.area() == pytest.approx(150.0)
    assert a.num_contour() == 1


def test_manifold3d_cross_section_difference_and_extrude():
    import manifold3d as m3d
    bar = m3d.CrossSection([SQUARE])
    hole = m3d.CrossSection([_circle(5.0, 5.0, 2.0)])
    solid = (bar - hole).extrude(3.0)
    assert solid.status() == m3d.Error.NoError
    disc = np.pi * 4.0 * np.sin(2 * np.pi / 32) * 32 / (2 * np.pi)  # the 32-gon's area
    assert solid.volume() == pytest.approx((100.0 - disc) * 3.0, rel=1e-9)
    assert solid.genus() == 1


def test_manifold3d_revolve_batch_hull_and_circle():
    import manifold3d as m3d
    profile = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [0.0, 2.0]])
    pin = m3d.CrossSection([profile]).revolve(48)
    assert pin.status() == m3d.Error.NoError
    assert pin.volume() == pytest.approx(np.pi * 2.0, rel=0.01)
    hull = m3d.CrossSection.batch_hull([m3d.CrossSection.circle(1.0, 64),
                                        m3d.CrossSection.circle(1.0, 64).translate((4.0, 0.0))])
    assert hull.area() == pytest.approx(np.pi + 8.0, rel=0.01)


def test_manifold3d_booleans_report_status():
    import manifold3d as m3d
    a = m3d.Manifold.cube((10.0, 10.0, 3.0))
    b = m3d.Manifold.cube((10.0, 10.0, 3.0)).translate((5.0, 0.0, 0.0))
    assert (a ^ b).volume() == pytest.approx(150.0)
    assert (a - b).volume() == pytest.approx(150.0)
    assert (a + b).volume() == pytest.approx(450.0)
    assert all(s.status() == m3d.Error.NoError for s in (a ^ b, a - b, a + b))


def test_manifold3d_min_gap():
    import manifold3d as m3d
    a = m3d.Manifold.cube((1.0, 1.0, 1.0))
    b = m3d.Manifold.cube((1.0, 1.0, 1.0)).translate((1.5, 0.0, 0.0))
    assert a.min_gap(b, 2.0) == pytest.approx(0.5)
    assert a.min_gap(b, 0.1) == pytest.approx(0.1)  # capped at the search length


def test_manifold3d_triangulate_and_mesh64_round_trip():
    import manifold3d as m3d
    tris = np.asarray(m3d.triangulate([SQUARE]))
    assert tris.shape == (2, 3)
    solid = m3d.Manifold.cube((2.0, 3.0, 4.0))
    mesh = solid.to_mesh64()
    # Fresh C-ordered float64 and uint64 arrays, as our solids pass them.
    back = m3d.Manifold(m3d.Mesh64(
        vert_properties=np.array(mesh.vert_properties, dtype=np.float64, order="C"),
        tri_verts=np.array(mesh.tri_verts, dtype=np.uint64, order="C")))
    assert back.status() == m3d.Error.NoError
    assert back.volume() == pytest.approx(24.0)


# --- trimesh ----------------------------------------------------------------------------

def _box_mesh(offset=0.0):
    import trimesh
    return trimesh.creation.box(extents=(10.0, 20.0, 3.0)).apply_translation((offset, 0, 0))


def test_trimesh_3mf_export_and_load_keep_named_objects():
    import trimesh
    import networkx  # noqa: F401 - trimesh needs it for 3MF
    import lxml  # noqa: F401 - trimesh needs it for 3MF
    scene = trimesh.Scene()
    for k, name in enumerate(("S01U01A1", "S01U01A2")):
        scene.add_geometry(_box_mesh(30.0 * k), geom_name=name, node_name=name)
    data = scene.export(file_type="3mf", compression=zipfile.ZIP_STORED)
    assert "3D/3dmodel.model" in zipfile.ZipFile(io.BytesIO(data)).namelist()
    back = trimesh.load(io.BytesIO(data), file_type="3mf", force="scene")
    assert sorted(back.geometry) == ["S01U01A1", "S01U01A2"]
    assert sum(g.volume for g in back.geometry.values()) == pytest.approx(1200.0)


def test_trimesh_stl_export_and_load():
    import trimesh
    data = trimesh.util.concatenate([_box_mesh(), _box_mesh(30.0)]).export(file_type="stl")
    back = trimesh.load(io.BytesIO(data), file_type="stl", process=False)
    assert len(back.faces) == 24
    back.merge_vertices()
    assert back.is_watertight and back.volume == pytest.approx(1200.0)


# --- build123d --------------------------------------------------------------------------

def test_build123d_step_export_and_read_back(tmp_path):
    import build123d as bd
    plate = bd.Solid.make_box(10.0, 20.0, 3.0)
    plate.label = "S01U01A1"
    pin = bd.Solid.make_cylinder(1.5, 6.0, bd.Plane.XY.move(bd.Location((5.0, 10.0, -1.0))))
    pin.label = "J001"
    path = tmp_path / "a.step"
    drilled = plate.cut(pin)
    assert drilled.volume == pytest.approx(600.0 - np.pi * 1.5 ** 2 * 3.0, rel=1e-6)
    assert bd.export_step(bd.Compound(children=[drilled, pin]), str(path),
                          unit=bd.Unit.MM, write_pcurves=False, timestamp=None)
    text = path.read_text(errors="replace")
    assert "MILLI" in text and "S01U01A1" in text
    solids = bd.import_step(str(path)).solids()
    assert len(solids) == 2 and all(s.is_valid for s in solids)
    assert sorted(s.volume for s in solids) == pytest.approx(
        sorted([drilled.volume, pin.volume]), rel=1e-6)


def test_build123d_faces_wires_and_edges_as_our_arms_use_them():
    import build123d as bd
    outline = (bd.Pos(5.0, 0.0) * bd.SlotCenterToCenter(10.0, 4.0)).faces()[0].outer_wire()
    hole = bd.Wire([bd.Edge.make_circle(1.0, bd.Plane.XY.move(bd.Location((5.0, 0.0, 0.0))))])
    face = bd.Face(outline, [hole])
    solid = bd.Solid.extrude(face, (0, 0, 3.0))
    assert solid.is_valid
    assert solid.volume == pytest.approx((40.0 + np.pi * 4.0 - np.pi) * 3.0, rel=1e-6)
    hexagon = bd.RegularPolygon(3.0, 6)
    assert bd.Solid.extrude(hexagon.faces()[0], (0, 0, 1.0)).is_valid


# --- ezdxf ------------------------------------------------------------------------------

def test_ezdxf_r2010_in_millimetres_writes_and_audits_clean(tmp_path):
    import ezdxf
    from ezdxf.enums import TextEntityAlignment

    doc = ezdxf.new("R2010", setup=True)
    doc.units = ezdxf.units.MM
    doc.layers.add("CUT", color=1)
    msp = doc.modelspace()
    msp.add_lwpolyline(SQUARE.tolist(), close=True, dxfattribs={"layer": "CUT"})
    msp.add_circle((5.0, 5.0), 1.6, dxfattribs={"layer": "CUT"})
    msp.add_text("P1", height=2.0).set_placement((1.0, 1.0),
                                                align=TextEntityAlignment.MIDDLE_LEFT)
    auditor = doc.audit()
    assert not auditor.has_errors
    path = tmp_path / "a.dxf"
    doc.saveas(path)
    back = ezdxf.readfile(path)
    assert back.dxfversion == "AC1024" and back.header["$INSUNITS"] == 4
    assert [e.dxftype() for e in back.modelspace()] == ["LWPOLYLINE", "CIRCLE", "TEXT"]


def test_ezdxf_audit_errors_carry_a_message():
    """Our cut-list writer reports ``auditor.errors[0].message``."""
    import ezdxf
    from ezdxf.audit import Auditor

    auditor = Auditor(ezdxf.new("R2010"))
    auditor.fixed_error(code=1, message="a test entry")
    assert auditor.fixes[0].message == "a test entry"
    assert hasattr(auditor, "errors") and hasattr(auditor, "has_errors")


# --- svgelements ------------------------------------------------------------------------

def test_svgelements_parses_paths_with_units_and_transforms(tmp_path):
    import svgelements as se
    path = tmp_path / "s.svg"
    path.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
                    'viewBox="0 0 100 100"><g transform="translate(10 0)">'
                    '<path id="p" d="M 0 0 L 50 0 Q 60 10 50 20 A 5 5 0 0 1 40 20 Z"/>'
                    '</g></svg>')
    svg = se.SVG.parse(str(path), reify=False, ppi=25.4)
    assert isinstance(svg, se.SVG)
    element = svg.get_element_by_id("p")
    kinds = [type(seg).__name__ for seg in element]
    assert kinds == ["Move", "Line", "QuadraticBezier", "Arc", "Close"]
    assert element.transform.point_in_matrix_space((0.0, 0.0)) == pytest.approx((10.0, 0.0))
    arc = list(element)[3]
    assert np.asarray(arc.npoint([0.0, 1.0])) == pytest.approx(np.array([[50.0, 20.0],
                                                                         [40.0, 20.0]]))


# -- the package's own import graph ---------------------------------------------------------

def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _runtime_imports(tree: ast.Module):
    """Every import statement of ``tree`` that runs: anywhere but under TYPE_CHECKING."""
    typing_only = {id(node) for branch in ast.walk(tree) if isinstance(branch, ast.If)
                   and "TYPE_CHECKING" in ast.unparse(branch.test)
                   for statement in branch.body for node in ast.walk(statement)}
    return [node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))
            and id(node) not in typing_only]


def _import_graph() -> dict:
    """{module: the package's modules it imports}, for every module of scissorfab."""
    paths = {_module_name(p): p for p in sorted((ROOT / "scissorfab").rglob("*.py"))}
    graph = {}
    for name, path in paths.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found = set()
        for node in _runtime_imports(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
                continue
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            for a in node.names:     # ``from . import x`` imports the module x
                found.add(f"{base}.{a.name}" if f"{base}.{a.name}" in paths else base)
        graph[name] = {m for m in found if m in paths and m != name}
    return graph


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while not component or component[-1] != v:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_the_cycle_finder_finds_a_cycle_through_three_modules_and_not_a_chain():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_import_graph_sees_imports_inside_functions():
    # bom imports pins only inside _stacked_hardware
    assert "scissorfab.fab.pins" in _import_graph()["scissorfab.fab.bom"]


def test_fab_has_no_import_cycle():
    graph = {m: {d for d in deps if d.startswith("scissorfab.fab.")}
             for m, deps in _import_graph().items() if m.startswith("scissorfab.fab.")}
    assert _cycles(graph) == []


def test_fab_does_not_import_io():
    found = {m: sorted(d for d in deps if d == "scissorfab.io" or d.startswith("scissorfab.io."))
             for m, deps in _import_graph().items()
             if m == "scissorfab.fab" or m.startswith("scissorfab.fab.")}
    assert {m: d for m, d in found.items() if d} == {}


def test_the_package_has_no_import_cycle():
    assert _cycles(_import_graph()) == []


def _inside(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def test_the_core_imports_only_itself_and_the_exceptions():
    graph = _import_graph()
    assert graph["scissorfab.errors"] == set()
    found = {m: sorted(d for d in deps if not _inside(d, "scissorfab.core")
                       and d not in ("scissorfab", "scissorfab.errors"))
             for m, deps in graph.items() if _inside(m, "scissorfab.core")}
    assert {m: d for m, d in found.items() if d} == {}


def test_the_pictures_do_not_import_the_fabrication_layer():
    found = {m: sorted(d for d in deps if _inside(d, "scissorfab.fab"))
             for m, deps in _import_graph().items() if _inside(m, "scissorfab.viz")}
    assert {m: d for m, d in found.items() if d} == {}


#: The core's stages in the paper's order, each allowed to import only those before it
#: (optimisation §6-7 needs no construction: it starts from any structure).
CORE_STAGES = {"model": set(), "kinematics": {"model"}, "construction": {"model", "kinematics"},
               "optimisation": {"model", "kinematics"}}


def test_each_stage_of_the_core_imports_only_the_stages_before_it():
    def stage(module):
        parts = module.split(".")
        return parts[2] if len(parts) > 2 and parts[:2] == ["scissorfab", "core"] else None

    assert sorted(p.name for p in (ROOT / "scissorfab" / "core").iterdir()
                  if p.is_dir() and (p / "__init__.py").exists()) == sorted(CORE_STAGES)
    found = {m: sorted({stage(d) for d in deps if stage(d) not in (None, stage(m))}
                       - CORE_STAGES[stage(m)])
             for m, deps in _import_graph().items() if stage(m) in CORE_STAGES}
    assert {m: d for m, d in found.items() if d} == {}
