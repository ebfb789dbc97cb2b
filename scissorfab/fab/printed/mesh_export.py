"""Mesh outputs through trimesh: ``plate.3mf`` and ``plate.stl``, ``assembly.stl``.

A 3MF holds one named object per part, in millimetres; an STL is one mesh of every part
(slicers split it back into its shells). PrusaSlicer 2.5 has one bed per project, so
when the parts need several plates the first is ``plate.3mf`` / ``plate.stl`` and the
others ``plate-2.3mf`` / ``plate-2.stl`` and so on. Each 3MF can carry PrusaSlicer's
project settings (``Metadata/Slic3r_PE.config``,
:func:`scissorfab.fab.printed.slicer.project_config`): its bed, nozzle and filament, so that
it opens, and slices, ready to print.
"""

from __future__ import annotations

import hashlib
import io
import re
import uuid
import zipfile
from pathlib import Path

import numpy as np
import trimesh

from ...atomic import write_bytes
from ...errors import Code, GeometryError, Problem
from .layout import PlateLayout

__all__ = ["PRUSASLICER_CONFIG", "to_trimesh", "plate_names", "write_plates",
           "write_assembly_stl", "assembly_meshes", "threemf_bytes"]

_UUID = re.compile(rb'UUID="[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}"')
_UUID_NAMESPACE = uuid.UUID("5c1550f0-fab0-4e1d-9c3a-2d9a3a6f0e01")
# trimesh writes every member with this date: no build time in the file.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
#: Where PrusaSlicer reads a project's settings in a 3MF ("; key = value" lines).
PRUSASLICER_CONFIG = "Metadata/Slic3r_PE.config"


def to_trimesh(solid, transform: np.ndarray | None = None, *, what: str = "part"):
    """A manifold3d solid as a watertight :class:`trimesh.Trimesh`, optionally moved."""
    mesh = solid.to_mesh64()
    verts = np.asarray(mesh.vert_properties, dtype=float)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    if not len(faces):
        raise GeometryError(Problem(what, "the solid is empty", Code.KERNEL))
    if transform is not None:
        verts = verts @ transform[:3, :3].T + transform[:3, 3]
    return trimesh.Trimesh(verts, faces, process=False)


def threemf_bytes(scene, *, config: str | None = None) -> bytes:
    """The 3MF of a trimesh ``scene``, the same bytes for the same parts.

    trimesh gives every object, build and item a random ``p:UUID``; the 3MF production
    extension needs them unique within the file, not random. Each is replaced by a
    name-based UUID of the model's content and the UUID's place in it. ``config`` is
    written as :data:`PRUSASLICER_CONFIG`.
    """
    raw = zipfile.ZipFile(io.BytesIO(scene.export(file_type="3mf",
                                                  compression=zipfile.ZIP_STORED)))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for info in raw.infolist():
            data = raw.read(info)
            if info.filename.endswith(".model"):
                digest = hashlib.sha256(_UUID.sub(b'UUID=""', data)).hexdigest()
                count = iter(range(len(data)))
                # sub() calls the lambda before the loop moves on
                data = _UUID.sub(lambda m: b'UUID="%s"' % str(uuid.uuid5(
                    _UUID_NAMESPACE, f"{digest}/{next(count)}")).encode(), data)  # noqa: B023
            member = zipfile.ZipInfo(info.filename, date_time=_ZIP_DATE)
            member.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(member, data, compresslevel=5)
        if config is not None:
            member = zipfile.ZipInfo(PRUSASLICER_CONFIG, date_time=_ZIP_DATE)
            member.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(member, config.encode("utf-8"), compresslevel=5)
    return out.getvalue()


def plate_names(n_plates: int, suffix: str) -> list:
    """``plate.<suffix>``, then ``plate-2.<suffix>``... for ``n_plates`` plates."""
    return [f"plate.{suffix}" if p == 0 else f"plate-{p + 1}.{suffix}" for p in range(n_plates)]


def write_plates(parts, layout: PlateLayout, out_dir, *, config: str | None = None) -> list:
    """Write every plate as 3MF (named objects) and STL; returns the paths written.

    Parameters
    ----------
    parts : sequence of Part
        The printed parts, in the order ``layout`` was made for.
    layout : PlateLayout
    out_dir : path
    config : str, optional
        PrusaSlicer project settings for every 3MF (:func:`threemf_bytes`).
    """
    out_dir = Path(out_dir)
    # Plates of an earlier run are the caller's to remove: the output folder's manifest
    # says which files an earlier run wrote (scissorfab.io.staging.move_in).
    paths = []
    for p, (name_3mf, name_stl) in enumerate(zip(plate_names(layout.n_plates, "3mf"),
                                                 plate_names(layout.n_plates, "stl"))):
        scene = trimesh.Scene()
        meshes = []
        for k in layout.on_plate(p):
            mesh = to_trimesh(parts[k].solid, layout.transforms[k], what=parts[k].id)
            scene.add_geometry(mesh, geom_name=parts[k].id, node_name=parts[k].id)
            meshes.append(mesh)
        paths.append(write_bytes(out_dir / name_3mf, threemf_bytes(scene, config=config)))
        paths.append(write_bytes(out_dir / name_stl,
                                 trimesh.util.concatenate(meshes).export(None, file_type="stl")))
    return paths


def assembly_meshes(parts) -> list:
    """Every part placed in the assembly at t = 0."""
    return [to_trimesh(p.solid, p.place, what=p.id) for p in parts]


def write_assembly_stl(parts, path) -> Path:
    """One STL of the assembled structure at t = 0 (both layers, joints, hardware)."""
    mesh = trimesh.util.concatenate(assembly_meshes(parts))
    return write_bytes(path, mesh.export(None, file_type="stl"))
