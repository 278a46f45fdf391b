"""Completing ``<inertial>`` elements that give a mass but no ``<inertia>``, giving massless
moving links a small mass, and making inertias that are not positive definite so.

URDF requires ``<inertia>``; yourdfpy tolerates its absence, MuJoCo refuses the file
("missing element: 'inertia'").  The assembly writes one computed from the link's collision
geometry (boxes, cylinders, spheres and meshes, at the given mass, uniform density), expressed
in the ``<inertial>`` frame, and says so with a warning; a link without collision geometry gets
the inertia of a 1 cm sphere of that mass.

A link a moving joint drives must have mass in MuJoCo ("mass and inertia of moving bodies must be
larger than mjMINVAL"): MuJoCo fuses the links fixed to it into its body, so where that whole
group has no mass (the EGK40's finger mounts), :func:`complete_moving_masses` gives the driven
link :data:`MOVING_LINK_MASS` with the inertia of its collision geometry, and warns naming it.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Callable

import numpy as np
from lxml import etree

from assembly.transforms import matrix_from_xyz_rpy

logger = logging.getLogger(__name__)

__all__ = ["complete_inertials", "complete_moving_masses", "repair_inertias", "collision_inertia", "MOVING_LINK_MASS"]

FALLBACK_RADIUS = 0.01  # m: the sphere used for a link without collision geometry
MOVING_LINK_MASS = 0.01  # kg given to a massless moving link: a small finger mount's order of magnitude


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


_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")  # <inertia>'s attributes, the tensor's upper triangle


def _inertia_attrs(I: np.ndarray) -> dict[str, str]:
    """``<inertia>``'s attributes for the tensor ``I (3, 3)``."""
    return {k: f"{v:.9g}" for k, v in zip(_INERTIA_KEYS, (I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]))}


def _add_inertia(inertial: etree._Element, I: np.ndarray) -> None:
    """Append ``<inertia>`` with the tensor ``I (3, 3)`` to ``inertial``."""
    etree.SubElement(inertial, "inertia", _inertia_attrs(I))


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
        _add_inertia(inertial, collision_inertia(link, mass, mesh_source))
        done.append(str(link.get("name")))
    if done:
        logger.warning("%s: link(s) %s give a mass but no <inertia>; wrote one computed from their collision "
                       "geometry at that mass (MuJoCo needs it)", source, done)
    return done


MIN_EIGEN_SHARE = 1e-4  # an inertia's principal moments are raised to at least this share of the largest


def repair_inertias(robot: etree._Element, source: str) -> list[str]:
    """Make every ``<inertia>`` that is not safely positive definite (a CAD export's thin disc with
    one moment of 1e-15 and off-diagonal terms larger than it: hello-robot's Stretch RE1
    ``link_puller``, smallest principal moment 1e-8 of the others) so: its principal moments below
    :data:`MIN_EIGEN_SHARE` of the largest are raised to that, about the same principal axes
    (MuJoCo refuses the model otherwise: "inertia must have positive eigenvalues").  Returns the links repaired (one
    warning names them)."""
    done = []
    for link in robot.findall("link"):
        el = link.find("inertial/inertia")
        if el is None:
            continue
        try:
            xx, xy, xz, yy, yz, zz = (float(el.get(k, "0")) for k in _INERTIA_KEYS)
        except ValueError:
            continue
        I = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        if not np.isfinite(I).all():
            continue
        w, V = np.linalg.eigh(I)
        if w.max() <= 0 or w.min() > MIN_EIGEN_SHARE * w.max():
            continue
        J = V @ np.diag(np.maximum(w, MIN_EIGEN_SHARE * w.max())) @ V.T
        for k, v in _inertia_attrs(0.5 * (J + J.T)).items():
            el.set(k, v)
        done.append(str(link.get("name")))
    if done:
        logger.warning("%s: the <inertia> of link(s) %s is not positive definite or nearly so (a principal moment "
                       "below %g of the largest); raised those moments to it about the same axes (MuJoCo refuses it "
                       "otherwise)",
                       source, done, MIN_EIGEN_SHARE)
    return done


def _mass(link: etree._Element) -> float:
    mass_el = link.find("inertial/mass")
    try:
        m = float(mass_el.get("value")) if mass_el is not None else 0.0
    except (TypeError, ValueError):
        return 0.0
    return m if np.isfinite(m) and m > 0 else 0.0


def complete_moving_masses(robot: etree._Element, mesh_source: Callable[[str], Path | None], source: str,
                           mass: float = MOVING_LINK_MASS) -> list[str]:
    """Give every link driven by a moving (non-fixed) joint whose group (the link and the links
    fixed to it, which MuJoCo fuses into one body) has no mass an ``<inertial>`` of ``mass`` with
    its collision geometry's inertia; returns those links (one warning names them)."""
    links = {str(l.get("name")): l for l in robot.findall("link")}
    fixed_children: dict[str, list[str]] = {}
    driven = []
    for j in robot.findall("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            continue
        if j.get("type", "fixed") == "fixed":
            fixed_children.setdefault(str(parent.get("link")), []).append(str(child.get("link")))
        else:
            driven.append(str(child.get("link")))

    def group_mass(name: str, seen: set) -> float:
        if name in seen or name not in links:
            return 0.0
        seen.add(name)
        return _mass(links[name]) + sum(group_mass(c, seen) for c in fixed_children.get(name, ()))

    done = []
    for name in dict.fromkeys(driven):
        if name not in links or group_mass(name, set()) > 0:
            continue
        link = links[name]
        inertial = link.find("inertial")
        if inertial is None:
            inertial = etree.Element("inertial")
            link.insert(0, inertial)
        for tag in ("mass", "inertia"):
            for el in inertial.findall(tag):
                inertial.remove(el)
        etree.SubElement(inertial, "mass", {"value": f"{mass:.9g}"})
        _add_inertia(inertial, collision_inertia(link, mass, mesh_source))
        done.append(name)
    if done:
        logger.warning("%s: moving link(s) %s have no mass (nor do the links fixed to them); gave each %g kg with the "
                       "inertia of its collision geometry (MuJoCo needs mass on every moving body)", source, done, mass)
    return done
