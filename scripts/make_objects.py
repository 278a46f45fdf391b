#!/usr/bin/env python3
"""Generate the project-made object meshes into ``data/objects/``.

Objects: mug (with handle), bottle, box, cylinder, bowl, L-bracket.

Every mesh is in metres, watertight, a single connected body with outward
normals, sits with its lowest point at z=0 and is centred in x,y (the mug's
cup axis is at x=y=0; its handle sticks out in +x). Output is deterministic:
running the script twice writes byte-identical files.

Usage::

    python scripts/make_objects.py [--out data/objects]
    make objects
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

# Number of segments around a full circle for round objects.
SECTIONS = 64
ENGINE = "manifold"


# --------------------------------------------------------------------------- helpers


def _finish(mesh: trimesh.Trimesh, centre_xy: bool = True) -> trimesh.Trimesh:
    """Clean up a mesh, make normals outward, put min z at 0 and centre x,y."""
    mesh = trimesh.Trimesh(vertices=np.asarray(mesh.vertices, dtype=np.float64),
                           faces=np.asarray(mesh.faces, dtype=np.int64), process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    mesh.merge_vertices()
    if mesh.volume < 0:
        mesh.invert()
    lo, hi = mesh.bounds
    shift = np.zeros(3)
    shift[2] = -lo[2]
    if centre_xy:
        shift[:2] = -(lo[:2] + hi[:2]) / 2.0
    mesh.apply_translation(shift)
    return mesh


def _check(name: str, mesh: trimesh.Trimesh) -> None:
    """Fail loudly if a generated mesh breaks the object contract."""
    problems = []
    if not mesh.is_watertight:
        problems.append("not watertight")
    if not mesh.is_winding_consistent:
        problems.append("inconsistent winding")
    if not mesh.volume > 0:
        problems.append(f"volume {mesh.volume}")
    if len(mesh.split(only_watertight=False)) != 1:
        problems.append("more than one body")
    ext = mesh.extents
    if ext.min() < 0.03 - 1e-9 or ext.max() > 0.15 + 1e-9:
        problems.append(f"extents {ext}")
    if abs(mesh.bounds[0, 2]) > 1e-9:
        problems.append(f"min z {mesh.bounds[0, 2]}")
    if len(mesh.faces) > 5000:
        problems.append(f"{len(mesh.faces)} faces")
    if problems:
        raise RuntimeError(f"{name}: " + ", ".join(problems))


def _revolve(profile: np.ndarray) -> trimesh.Trimesh:
    """Revolve a closed (radius, z) profile that starts and ends on the axis."""
    profile = np.asarray(profile, dtype=np.float64)
    assert profile[0, 0] == 0.0 and profile[-1, 0] == 0.0
    return trimesh.creation.revolve(profile, sections=SECTIONS)


def _arc(centre, radius, a0, a1, n):
    """Points on a circle arc in the (r, z) plane, angles in radians, endpoints included."""
    t = np.linspace(a0, a1, n)
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


def _cylinder(radius, z0, z1, sections=SECTIONS):
    c = trimesh.creation.cylinder(radius=radius, height=z1 - z0, sections=sections)
    c.apply_translation([0.0, 0.0, (z0 + z1) / 2.0])
    return c


# --------------------------------------------------------------------------- objects


def make_mug() -> trimesh.Trimesh:
    """Cup of outer radius 4 cm, height 9.5 cm, 6 mm wall and bottom, torus handle in +x."""
    r_out, height, wall = 0.04, 0.095, 0.006
    tube, ring = 0.006, 0.028          # handle tube radius, handle ring (major) radius
    ring_x = r_out + 0.012             # ring centre: the ring passes through the wall
    outer = _cylinder(r_out, 0.0, height)
    handle = trimesh.creation.torus(major_radius=ring, minor_radius=tube,
                                    major_sections=48, minor_sections=16)
    # torus axis z -> y, so the ring lies in the x-z plane
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([ring_x, 0.0, height / 2.0])
    body = trimesh.boolean.union([outer, handle], engine=ENGINE)
    # the cavity also removes the part of the handle ring inside the cup
    cavity = _cylinder(r_out - wall, wall, height + 0.01)
    mug = trimesh.boolean.difference([body, cavity], engine=ENGINE)
    return _finish(mug, centre_xy=False)


def make_bottle() -> trimesh.Trimesh:
    """Bottle of radius 3.5 cm, height 15 cm, neck radius 1.4 cm (solid)."""
    r, h, r_neck = 0.035, 0.15, 0.014
    fillet = 0.005                     # rounded bottom edge
    body_top = 0.095                   # start of shoulder
    neck_start = 0.125                 # end of shoulder, start of neck
    lip = 0.0025                       # small lip at the mouth
    pts = [[0.0, 0.0], [r - fillet, 0.0]]
    pts += _arc((r - fillet, fillet), fillet, -np.pi / 2, 0.0, 6)[1:].tolist()
    pts += [[r, body_top]]
    # shoulder: smooth cosine blend from body radius to neck radius
    t = np.linspace(0.0, 1.0, 12)[1:]
    rs = r_neck + (r - r_neck) * 0.5 * (1.0 + np.cos(np.pi * t))
    zs = body_top + (neck_start - body_top) * t
    pts += np.column_stack([rs, zs]).tolist()
    pts += [[r_neck, h - 0.012], [r_neck + lip, h - 0.010], [r_neck + lip, h - 0.004],
            [r_neck, h - 0.002], [r_neck, h], [0.0, h]]
    return _finish(_revolve(np.array(pts)))


def make_box() -> trimesh.Trimesh:
    """Box 5 x 8 x 12 cm (narrow side along x, tall along z)."""
    return _finish(trimesh.creation.box(extents=[0.05, 0.08, 0.12]))


def make_cylinder() -> trimesh.Trimesh:
    """Solid cylinder of radius 3 cm, height 10 cm."""
    return _finish(_cylinder(0.03, 0.0, 0.10))


def make_bowl() -> trimesh.Trimesh:
    """Bowl: spherical shell, rim radius 7 cm, height 5 cm, 6 mm wall, flat foot and floor."""
    rim_r, h, wall, foot_r = 0.07, 0.05, 0.006, 0.025
    # outer sphere (centre on the axis at zc) through the foot edge (foot_r, 0)
    # and the outer rim (rim_r, h)
    zc = (rim_r ** 2 + h ** 2 - foot_r ** 2) / (2.0 * h)
    R = np.hypot(foot_r, zc)
    Ri = R - wall
    inner_rim_r = np.sqrt(Ri ** 2 - (h - zc) ** 2)
    floor_r = np.sqrt(Ri ** 2 - (zc - wall) ** 2)   # flat inner floor at z=wall
    a_foot = np.arctan2(-zc, foot_r)
    a_rim = np.arctan2(h - zc, rim_r)
    a_inner_rim = np.arctan2(h - zc, inner_rim_r)
    a_floor = np.arctan2(wall - zc, floor_r)
    pts = [[0.0, 0.0]]
    pts += _arc((0.0, zc), R, a_foot, a_rim, 16).tolist()                 # outer wall, up
    pts += _arc((0.0, zc), Ri, a_inner_rim, a_floor, 16).tolist()         # inner wall, down
    pts += [[0.0, wall]]
    return _finish(_revolve(np.array(pts)))


def make_l_bracket() -> trimesh.Trimesh:
    """L-bracket: two 8 x 3 x 1 cm plates joined at a right angle along an edge."""
    length, width, thick = 0.08, 0.03, 0.01
    base = trimesh.creation.box(extents=[length, width, thick])
    base.apply_translation([length / 2.0, width / 2.0, thick / 2.0])
    upright = trimesh.creation.box(extents=[thick, width, length])
    upright.apply_translation([thick / 2.0, width / 2.0, length / 2.0])
    bracket = trimesh.boolean.union([base, upright], engine=ENGINE)
    return _finish(bracket)


OBJECTS = {
    "mug": make_mug,
    "bottle": make_bottle,
    "box": make_box,
    "cylinder": make_cylinder,
    "bowl": make_bowl,
    "l_bracket": make_l_bracket,
}


# --------------------------------------------------------------------------- output


def _readme(meshes: dict[str, trimesh.Trimesh]) -> str:
    lines = [
        "# Project-made object meshes",
        "",
        "Generated by `scripts/make_objects.py`; do not edit by hand. Regenerate with",
        "",
        "    make objects",
        "    # or",
        "    python scripts/make_objects.py --out data/objects",
        "",
        "All meshes are in metres, watertight, one connected body with outward normals,",
        "resting with their lowest point at z=0 and centred in x,y (the mug's cup axis is",
        "at x=y=0 and its handle points in +x). Output is deterministic.",
        "",
        "| file | object | extents x, y, z (m) | faces | volume (cm^3) |",
        "|---|---|---|---|---|",
    ]
    for name, mesh in meshes.items():
        ext = ", ".join(f"{e:.3f}" for e in mesh.extents)
        doc = (OBJECTS[name].__doc__ or "").strip().splitlines()[0]
        lines.append(f"| `{name}.obj` | {doc} | {ext} | {len(mesh.faces)} | "
                     f"{mesh.volume * 1e6:.1f} |")
    lines.append("")
    return "\n".join(lines)


def build_all() -> dict[str, trimesh.Trimesh]:
    meshes = {}
    for name, fn in OBJECTS.items():
        mesh = fn()
        _check(name, mesh)
        meshes[name] = mesh
    return meshes


def write_all(out: Path) -> dict[str, trimesh.Trimesh]:
    out.mkdir(parents=True, exist_ok=True)
    meshes = build_all()
    for name, mesh in meshes.items():
        text = trimesh.exchange.obj.export_obj(
            mesh, include_normals=False, include_color=False, include_texture=False,
            digits=9, header=None)
        (out / f"{name}.obj").write_text(text)
    (out / "README.md").write_text(_readme(meshes))
    return meshes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("data/objects"),
                    help="output directory (default: data/objects)")
    args = ap.parse_args(argv)
    meshes = write_all(args.out)
    for name, mesh in meshes.items():
        ext = " x ".join(f"{e * 100:.1f}" for e in mesh.extents)
        print(f"{name:10s} {ext} cm  {len(mesh.faces):5d} faces  -> {args.out / (name + '.obj')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
