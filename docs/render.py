"""Render a fabrication run's plate and assembly to PNG, with Pillow only.

A tiny software rasteriser: orthographic view, back faces culled, long triangles bisected
until every edge is a few pixels (so that sorting by depth is right almost everywhere),
drawn far to near (painter's algorithm) with Lambert shading, at twice the size and scaled
down for smooth edges. Documentation tooling, not part of the package.

    scissorfab fabricate designs/hoberman-ring.structure.json --out output/hoberman-ring
    python docs/render.py output/hoberman-ring docs
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw

BACKGROUND = (246, 246, 242)
TOP = np.array([230, 140, 50])       # A1 arms
BOTTOM = np.array([60, 120, 200])    # A2 arms
JOINT = np.array([150, 150, 150])    # pins, caps, hardware
BED = np.array([200, 200, 195])      # the build plate


def view_matrix(azimuth: float, elevation: float) -> np.ndarray:
    """Rows: screen x, screen y (up), towards the viewer."""
    az, el = np.radians(azimuth), np.radians(elevation)
    forward = -np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    return np.stack([right, true_up, -forward])


def render(vertices, faces, colours, *, azimuth, elevation, size=(1600, 1000), margin=40):
    """Shaded image of triangles (F, 3) with per-face colours (F, 3)."""
    view = view_matrix(azimuth, elevation)
    v = vertices @ view.T
    tri = v[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    visible = normal[:, 2] > 0
    tri, normal, colours = tri[visible], normal[visible], colours[visible]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    light = np.array([-0.4, 0.5, 0.77])
    light /= np.linalg.norm(light)
    shade = 0.35 + 0.65 * np.clip(normal @ light, 0, 1)
    rgb = np.clip(colours * shade[:, None], 0, 255).astype(np.uint8)
    scale_up = 2
    w, h = size[0] * scale_up, size[1] * scale_up
    lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
    s = min((w - 2 * margin * scale_up) / max(hi[0] - lo[0], 1e-9),
            (h - 2 * margin * scale_up) / max(hi[1] - lo[1], 1e-9))
    centre = (lo + hi) / 2
    xy = (tri[:, :, :2] - centre) * s
    xy[:, :, 0] += w / 2
    xy[:, :, 1] = h / 2 - xy[:, :, 1]
    pts = np.concatenate([xy, tri[:, :, 2:]], axis=2)
    pts, rgb = _bisect(pts, rgb, 6.0 * scale_up)
    xy = pts[:, :, :2]
    order = np.argsort(pts[:, :, 2].mean(axis=1))      # far first
    img = Image.new("RGB", (w, h), BACKGROUND)
    draw = ImageDraw.Draw(img)
    for k in order:
        draw.polygon([tuple(p) for p in xy[k]], fill=tuple(int(c) for c in rgb[k]))
    return img.resize(size, Image.LANCZOS)


def _bisect(tri: np.ndarray, rgb: np.ndarray, longest: float):
    """Split triangles (F, 3, 3) at the middle of their longest edge until all edges
    (in x, y) are at most ``longest``."""
    done_t, done_c = [], []
    while len(tri):
        edges = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]],
                         axis=1)
        length = np.hypot(edges[..., 0], edges[..., 1])
        big = length.max(axis=1) > longest
        done_t.append(tri[~big])
        done_c.append(rgb[~big])
        tri, rgb, length = tri[big], rgb[big], length[big]
        e = length.argmax(axis=1)              # edge e runs from vertex e to vertex e + 1
        n = np.arange(len(tri))
        a, b, c = tri[n, e], tri[n, (e + 1) % 3], tri[n, (e + 2) % 3]
        m = (a + b) / 2
        tri = np.concatenate([np.stack([a, m, c], 1), np.stack([m, b, c], 1)])
        rgb = np.concatenate([rgb, rgb])
    return np.concatenate(done_t), np.concatenate(done_c)


def _plate_colours(path: Path, plate):
    scene = trimesh.load(path, force="scene")
    w, d = plate
    # the build plate itself, a hair below the parts
    verts = [np.array([[0, 0, -0.05], [w, 0, -0.05], [w, d, -0.05], [0, d, -0.05]])]
    faces = [np.array([[0, 1, 2], [0, 2, 3]])]
    cols = [np.tile(BED, (2, 1))]
    offset = 4
    for name, geom in scene.geometry.items():
        kind = TOP if name.endswith("A1") else BOTTOM if name.endswith("A2") else JOINT
        mesh = geom
        verts.append(mesh.vertices)
        faces.append(mesh.faces + offset)
        cols.append(np.tile(kind, (len(mesh.faces), 1)))
        offset += len(mesh.vertices)
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(cols).astype(float)


def _assembly_colours(path: Path, structure_path: Path):
    mesh = trimesh.load(path, force="mesh")
    fab = json.loads(structure_path.read_text())["fabrication"]
    t, g = fab["thickness"], fab["layer_gap"]
    # a face belongs to a layer when its whole triangle lies in that layer's slab
    zmin = mesh.vertices[mesh.faces][:, :, 2].min(axis=1)
    zmax = mesh.vertices[mesh.faces][:, :, 2].max(axis=1)
    cols = np.tile(JOINT, (len(mesh.faces), 1)).astype(float)
    bottom = (zmin >= -1e-6) & (zmax <= t + 1e-6)
    top = (zmin >= t + g - 1e-6) & (zmax <= 2 * t + g + 1e-6)
    cols[bottom] = BOTTOM
    cols[top] = TOP
    return mesh.vertices, mesh.faces, cols


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="output folder of `scissorfab fabricate`")
    ap.add_argument("docs", type=Path, help="where plate.png and assembly.png go")
    args = ap.parse_args(argv)
    args.docs.mkdir(parents=True, exist_ok=True)
    fab = json.loads((args.run / "structure.json").read_text())["fabrication"]
    v, f, c = _plate_colours(args.run / "plate.3mf", fab["plate"])
    render(v, f, c, azimuth=-90, elevation=60, size=(1400, 1400)).save(args.docs / "plate.png")
    v, f, c = _assembly_colours(args.run / "assembly.stl", args.run / "structure.json")
    render(v, f, c, azimuth=-60, elevation=35, size=(1600, 1200)).save(args.docs / "assembly.png")
    print(f"wrote {args.docs / 'plate.png'} and {args.docs / 'assembly.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
