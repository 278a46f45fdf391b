"""Completing ``<inertial>`` elements that give a mass but no ``<inertia>``.

URDF requires ``<inertia>``; yourdfpy tolerates its absence, MuJoCo refuses the file
("missing element: 'inertia'").  The assembly writes one computed from the link's collision
geometry (boxes, cylinders, spheres and meshes, at the given mass, uniform density), expressed
in the ``<inertial>`` frame, and says so with a warning; a link without collision geometry gets
the inertia of a 1 cm sphere of that mass.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Callable

import numpy as np
from lxml import etree

from assembly.transforms import matrix_from_xyz_rpy

logger = logging.getLogger(__name__)

__all__ = ["complete_inertials", "collision_inertia"]

FALLBACK_RADIUS = 0.01  # m: the sphere used for a link without collision geometry


def _origin(el: etree._Element | None) -> np.ndarray:
    o = el.find("origin") if el is not None else None
    if o is None:
        return np.eye(4)
    xyz = [float(t) for t in (o.get("xyz") or "0 0 0").split()]
    rpy = [float(t) for t in (o.get("rpy") or "0 0 0").split()]
    return matrix_from_xyz_rpy(xyz, rpy)


def _geometry_mesh(geom: etree._Element, mesh_source: Callable[[str], Path | None]):
    import trimesh

    box, cyl, sph, mesh = (geom.find(t) for t in ("box", "cylinder", "sphere", "mesh"))
    if box is not None:
        return trimesh.creation.box(extents=[float(t) for t in box.get("size", "0 0 0").split()])
    if cyl is not None:
        return trimesh.creation.cylinder(radius=float(cyl.get("radius", 0)), height=float(cyl.get("length", 0)))
    if sph is not None:
        return trimesh.creation.icosphere(subdivisions=3, radius=float(sph.get("radius", 0)))
    if mesh is not None:
        path = mesh_source(mesh.get("filename", ""))
        if path is None or not path.is_file():
            return None
        m = trimesh.load(str(path), force="mesh", process=False, skip_materials=True)
        if not isinstance(m, trimesh.Trimesh) or not len(m.faces):
            return None
        scale = [float(t) for t in (mesh.get("scale") or "1 1 1").split()]
        m.apply_scale(scale if len(scale) == 3 else scale[0])
        return m
    return None


def collision_inertia(link: etree._Element, mass: float, mesh_source: Callable[[str], Path | None]) -> np.ndarray:
    """Inertia tensor (3, 3) about the link's ``<inertial>`` origin, in that frame, of its
    collision geometry at ``mass`` (each piece's convex hull where it is not watertight)."""
    import trimesh

    parts = []
    for col in link.findall("collision"):
        geom = col.find("geometry")
        m = _geometry_mesh(geom, mesh_source) if geom is not None else None
        if m is None:
            continue
        if not m.is_volume:
            m = m.convex_hull
        m.apply_transform(_origin(col))
        if m.volume > 0:
            parts.append(m)
    T = _origin(link.find("inertial"))
    if not parts:
        return np.eye(3) * 0.4 * mass * FALLBACK_RADIUS ** 2
    union = trimesh.util.concatenate(parts)
    vol = sum(p.volume for p in parts)
    union.density = mass / vol
    inv = np.linalg.inv(T)
    union.apply_transform(inv)  # into the inertial frame
    com = union.center_mass
    d = -com  # from the centre of mass to the inertial origin
    I = np.asarray(union.moment_inertia) + mass * (d @ d * np.eye(3) - np.outer(d, d))
    return 0.5 * (I + I.T)


def complete_inertials(robot: etree._Element, mesh_source: Callable[[str], Path | None], source: str) -> list[str]:
    """Add the missing ``<inertia>`` of every link whose ``<inertial>`` has a ``<mass>``; returns
    the links completed (one warning lists them)."""
    done = []
    for link in robot.findall("link"):
        inertial = link.find("inertial")
        if inertial is None or inertial.find("inertia") is not None:
            continue
        mass_el = inertial.find("mass")
        try:
            mass = float(mass_el.get("value")) if mass_el is not None else None
        except (TypeError, ValueError):
            mass = None
        if mass is None or not mass > 0:
            continue
        I = collision_inertia(link, mass, mesh_source)
        etree.SubElement(inertial, "inertia", {k: f"{v:.9g}" for k, v in zip(
            ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), (I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]))})
        done.append(str(link.get("name")))
    if done:
        logger.warning("%s: link(s) %s give a mass but no <inertia>; wrote one computed from their collision "
                       "geometry at that mass (MuJoCo needs it)", source, done)
    return done
