"""``graspkit gripper init URDF``: a gripper.yaml measured from the URDF and its meshes.

Forward kinematics (yourdfpy) of the hand's subtree, driven over the finger joints' range:

* the two **pad links** are the links with collision geometry that approach each other most;
* the **closing axis** runs between them, the **approach axis** from the root link's origin
  towards the pads, orthogonal to it;
* the **opening** is the distance between the pads' facing surfaces along the closing axis,
  tabulated over the drive and fitted as ``offset + sum(gain * q)`` (gripper.yaml version 1);
  a drive whose opening is not linear within 0.5 mm (linkages such as the Robotiq 2F-85) is
  refused with that reason: version 2 (FK tables) is not there yet;
* the **TCP** is the middle of the pads' contact patches (where they face each other) at the
  widest opening; the **box model** covers the fingers' and the palm's collision geometry;
* **actuation** is the URDF's effort and velocity limits (often not the rated grip force: the
  report says so).
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["GripperInitError", "MeasuredGripper", "measure_gripper", "description_yaml", "write_description",
           "subtree_links"]

LINEAR_TOL = 5e-4  # m: largest deviation of the measured opening from the linear fit
SAMPLES = 11


class GripperInitError(ValueError):
    """The URDF cannot be described automatically (the message says why and what to do)."""


@dataclass
class MeasuredGripper:
    name: str
    urdf: Path
    root_link: str
    joints: list[tuple[str, float]]  # (name, gain)
    offset: float
    opening_range: tuple[float, float]
    tcp: np.ndarray  # (4, 4) root link -> grasp frame
    box: dict
    force: float
    speed: float
    pads: tuple[str, str]
    report: list[str] = field(default_factory=list)


def _link_points(robot, link, urdf_dir: Path) -> np.ndarray | None:
    """Collision geometry vertices (N, 3) of a link, in the link frame (None: none)."""
    import trimesh

    from assembly.meshes import resolve_mesh_path

    pts = []
    for col in robot.link_map[link].collisions:
        g = col.geometry
        m = None
        if g.box is not None:
            m = trimesh.creation.box(extents=g.box.size)
        elif g.cylinder is not None:
            m = trimesh.creation.cylinder(radius=g.cylinder.radius, height=g.cylinder.length)
        elif g.sphere is not None:
            m = trimesh.creation.icosphere(subdivisions=2, radius=g.sphere.radius)
        elif g.mesh is not None:
            path = resolve_mesh_path(g.mesh.filename, urdf_dir)
            if path is None:
                raise GripperInitError(f"link {link!r}: collision mesh {g.mesh.filename!r} not found")
            m = trimesh.load(str(path), force="mesh", process=False, skip_materials=True)
            if g.mesh.scale is not None:
                m.apply_scale(np.broadcast_to(np.asarray(g.mesh.scale, float), (3,)))
        if m is None or not len(m.vertices):
            continue
        T = col.origin if col.origin is not None else np.eye(4)
        pts.append(np.asarray(m.vertices) @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(pts) if pts else None


def subtree_links(robot, root: str) -> list[str]:
    """The link ``root`` of a yourdfpy URDF and every link below it."""
    kids: dict[str, list[str]] = {}
    for j in robot.joint_map.values():
        kids.setdefault(j.parent, []).append(j.child)
    out, stack = [], [root]
    while stack:
        n = stack.pop()
        out.append(n)
        stack += kids.get(n, [])
    return out


def _rpy(R: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    return [float(a) for a in Rotation.from_matrix(R).as_euler("xyz")]


def measure_gripper(urdf_path: str | os.PathLike, root_link: str | None = None, name: str | None = None) -> MeasuredGripper:
    """Measure a parallel gripper from its URDF (see the module docstring)."""
    import yourdfpy

    urdf = Path(urdf_path).absolute()
    if not urdf.is_file():
        raise GripperInitError(f"URDF {str(urdf)!r} does not exist")
    try:
        robot = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False,
                                   filename_handler=yourdfpy.filename_handler_null)  # meshes: resolved here
    except Exception as exc:  # yourdfpy raises many kinds
        raise GripperInitError(f"{urdf}: yourdfpy cannot read it ({type(exc).__name__}: {exc})") from exc
    root = root_link or robot.base_link
    if root not in robot.link_map:
        raise GripperInitError(f"{urdf}: no link {root!r}; links: {sorted(robot.link_map)}")
    sub = subtree_links(robot, root)
    report = [f"URDF {urdf}, hand subtree under {root!r} ({len(sub)} links)"]
    inside = {n for n, j in robot.joint_map.items() if j.parent in sub and j.child in sub}
    driven = [n for n in robot.actuated_joint_names
              if n in inside and robot.joint_map[n].type in ("prismatic", "revolute")]
    if not driven:
        raise GripperInitError(f"{urdf}: no prismatic or revolute joint below {root!r}; give --root-link of the hand")
    followers = [j for n, j in robot.joint_map.items() if j.mimic is not None and j.mimic.joint in driven and n in inside]
    for j in followers:
        if abs(j.mimic.multiplier - 1.0) > 1e-9 or abs(j.mimic.offset or 0.0) > 1e-12:
            raise GripperInitError(
                f"{urdf}: joint {j.name!r} mimics {j.mimic.joint!r} with multiplier {j.mimic.multiplier} and offset "
                f"{j.mimic.offset}: a linkage; gripper.yaml version 1 can only describe fingers that move alike "
                "(version 2, FK tables, is still to come)")
    lims = {}
    for n in driven:
        lim = robot.joint_map[n].limit
        if lim is None or lim.lower is None or lim.upper is None or not lim.upper > lim.lower:
            raise GripperInitError(f"{urdf}: joint {n!r} has no usable <limit lower upper>")
        lims[n] = (float(lim.lower), float(lim.upper))
    points = {ln: p for ln in sub if (p := _link_points(robot, ln, urdf.parent)) is not None}
    bare = [robot.joint_map[n].child for n in driven
            if not any(ln in points for ln in subtree_links(robot, robot.joint_map[n].child))]
    if bare:
        raise GripperInitError(
            f"{urdf}: the finger link(s) {bare} moved by {driven} have no collision geometry: a gripper body sold "
            "without fingertips? Attach the fingertips' URDF to them (graspkit assemble, as sensors or parts) and run "
            "init on the assembled URDF")
    if len(points) < 2:
        raise GripperInitError(f"{urdf}: fewer than two links with collision geometry below {root!r}")
    ts = np.linspace(0.0, 1.0, SAMPLES)

    def pose_all(t: float) -> dict[str, np.ndarray]:
        robot.update_cfg({n: lo + t * (hi - lo) for n, (lo, hi) in lims.items()})
        return {ln: robot.get_transform(ln, root) for ln in points}

    poses = [pose_all(t) for t in ts]
    centre = {ln: np.array([P[ln][:3, :3] @ points[ln].mean(0) + P[ln][:3, 3] for P in poses]) for ln in points}
    moving = [ln for ln in points if np.ptp(centre[ln], axis=0).max() > 1e-4]
    best, pair = 0.0, None
    for i, a in enumerate(moving):
        for b in moving[i + 1:]:
            d = np.linalg.norm(centre[a] - centre[b], axis=1)
            if np.ptp(d) > best:
                best, pair = float(np.ptp(d)), (a, b)
    if pair is None:
        raise GripperInitError(f"{urdf}: no two links approach each other when {driven} move; is it a parallel gripper?")
    a, b = pair
    k_open = int(np.argmax(np.linalg.norm(centre[a] - centre[b], axis=1)))
    k_closed = int(np.argmin(np.linalg.norm(centre[a] - centre[b], axis=1)))
    # the closing axis is the pads' relative motion (the joint axis for prismatic jaws), not the
    # line between their centroids (finger meshes are rarely symmetric)
    x = (centre[b][k_open] - centre[b][k_closed]) - (centre[a][k_open] - centre[a][k_closed])
    if np.linalg.norm(x) < 1e-9:
        x = centre[b][k_open] - centre[a][k_open]
    x /= np.linalg.norm(x)
    if x[int(np.argmax(np.abs(x)))] < 0:  # deterministic: the closing axis along the root's positive axis
        a, b, x = b, a, -x
    mid = 0.5 * (centre[a][k_open] + centre[b][k_open])
    z = mid - (mid @ x) * x
    if np.linalg.norm(z) < 1e-6:
        raise GripperInitError(f"{urdf}: the pads {pair} sit at the root link's origin; cannot tell the approach axis")
    z /= np.linalg.norm(z)
    y = np.cross(z, x)

    def world(ln: str, k: int) -> np.ndarray:
        P = poses[k][ln]
        return points[ln] @ P[:3, :3].T + P[:3, 3]

    openings = []
    for k in range(SAMPLES):
        pa, pb = world(a, k) @ x, world(b, k) @ x
        openings.append(float(pb.min() - pa.max()))
    openings = np.array(openings)
    qs = np.array([[lo + t * (hi - lo) for (lo, hi) in lims.values()] for t in ts])  # (S, D)
    joints = list(lims) + [j.name for j in followers]
    qsum = qs.sum(1) + np.array([sum(q[driven.index(j.mimic.joint)] for j in followers) for q in qs])
    A = np.stack([np.ones(SAMPLES), qsum], axis=1)
    (offset, slope), *_ = np.linalg.lstsq(A, openings, rcond=None)
    resid = float(np.abs(A @ [offset, slope] - openings).max())
    if resid > LINEAR_TOL:
        raise GripperInitError(
            f"{urdf}: the opening between pads {a!r} and {b!r} is not linear in the drive (off by {resid * 1000:.1f} mm): "
            "a linkage gripper; gripper.yaml version 1 cannot describe it (version 2, FK tables, is still to come)")
    # one gain per joint: all move alike, so each carries its share of the slope
    same_q = all(abs(lims[n][0] - lims[driven[0]][0]) < 1e-12 and abs(lims[n][1] - lims[driven[0]][1]) < 1e-12 for n in driven)
    if not same_q:
        raise GripperInitError(f"{urdf}: the finger joints {driven} have different ranges; version 1 moves them alike")
    gain = float(slope) * (qsum[-1] - qsum[0]) / (len(joints) * (qs[-1, 0] - qs[0, 0]))
    lo_open, hi_open = float(openings.min()), float(openings.max())
    report.append(f"measured: pads {a!r} and {b!r}; drive {driven}" + (f" with mimics {[j.name for j in followers]}" if followers else ""))
    report.append(f"measured: opening {lo_open * 1000:.1f} .. {hi_open * 1000:.1f} mm, linear within {resid * 1000:.2f} mm "
                  f"(offset {offset:.4f} m, gain {gain:+.4f} per joint)")
    if lo_open < 0:
        report.append(f"guessed: the pads overlap by {-lo_open * 1000:.1f} mm when closed; the range starts at 0")
        lo_open = 0.0
    # TCP: middle of the pads' facing patches (within 2 mm of their inner surfaces) at the widest opening
    k = int(np.argmax(openings))
    pa, pb = world(a, k), world(b, k)
    patch_a = pa[pa @ x > (pa @ x).max() - 0.002]
    patch_b = pb[pb @ x < (pb @ x).min() + 0.002]
    patch = np.concatenate([patch_a, patch_b])
    origin_x = 0.5 * ((pa @ x).max() + (pb @ x).min())
    origin_z = 0.5 * ((patch @ z).min() + (patch @ z).max())
    origin_y = 0.5 * ((patch @ y).min() + (patch @ y).max())
    R = np.stack([x, y, z], axis=1)
    tcp = np.eye(4)
    tcp[:3, :3] = R
    tcp[:3, 3] = origin_x * x + origin_y * y + origin_z * z
    report.append(f"measured: TCP at the middle of the pad patches, {np.round(tcp[:3, 3], 4).tolist()} m in {root!r}")
    # box model in the grasp frame
    fingers = np.concatenate([world(ln, k) for ln in moving]) - tcp[:3, 3]
    still = [ln for ln in points if ln not in moving]
    palm = np.concatenate([world(ln, k) for ln in still]) - tcp[:3, 3] if still else None
    fz, fy = fingers @ z, fingers @ y
    half = max(fz.max(), -fz.min() if palm is None else min(-fz.min(), -(palm @ z).max()))
    finger_length = 2.0 * float(max(fz.max(), half))
    x_thickness = float(max((pa @ x).max() - (pa @ x).min(), (pb @ x).max() - (pb @ x).min()))
    x_thickness = min(x_thickness, 0.05)
    y_thickness = float(np.ptp(fy))
    if palm is not None:
        pz = palm @ z
        root_z_width = float(max(-finger_length / 2 - pz.min(), 0.005))
        root_x_width, root_y_thickness = float(np.ptp(palm @ x)), float(np.ptp(palm @ y))
    else:
        root_z_width, root_x_width, root_y_thickness = 0.01, None, None
        report.append("guessed: no palm geometry; a 1 cm palm box")
    box = {"max_open_length": round(float(hi_open), 6), "finger_length": round(finger_length, 6),
           "y_thickness": round(y_thickness, 6), "x_thickness": round(x_thickness, 6),
           "root_z_width": round(root_z_width, 6), "point_sample_dense": 0.01, "max_decomposition_hulls": 16,
           "open_check_margin": 0.01}
    if root_x_width is not None:
        box["root_x_width"], box["root_y_thickness"] = round(root_x_width, 6), round(root_y_thickness, 6)
    report.append(f"measured: box model covering the fingers and the palm: {box}")
    lim0 = robot.joint_map[driven[0]].limit
    force = float(lim0.effort) if lim0.effort else 20.0
    velocity = float(lim0.velocity) if lim0.velocity else 0.05
    speed = float(abs(gain) * velocity)
    report.append(f"from the URDF: {force:g} N per finger (<limit effort>) and {speed:.3g} m/s; URDF efforts are often "
                  "not the rated grip force: edit actuation.max_finger_force if the datasheet says otherwise")
    return MeasuredGripper(name=name or urdf.stem, urdf=urdf, root_link=root,
                           joints=[(n, gain) for n in joints], offset=float(offset),
                           opening_range=(round(float(lo_open), 6), round(float(hi_open), 6)), tcp=tcp, box=box,
                           force=force, speed=round(speed, 6), pads=(a, b), report=report)


def description_yaml(m: MeasuredGripper, out_dir: Path) -> str:
    """The gripper.yaml text for ``m`` (URDF path relative to ``out_dir`` when it can be)."""
    import yaml

    try:
        import pybullet_data

        pb = Path(pybullet_data.getDataPath()).absolute()
    except ImportError:  # pragma: no cover
        pb = None
    if pb is not None and pb in m.urdf.parents:
        urdf = "pybullet_data://" + m.urdf.relative_to(pb).as_posix()
    else:
        try:
            urdf = os.path.relpath(m.urdf, out_dir.absolute())
        except ValueError:
            urdf = str(m.urdf)
    data = {
        "name": m.name, "urdf": urdf, "root_link": m.root_link,
        "fingers": {"joints": [{"name": n, "gain": round(float(g), 9)} for n, g in m.joints],
                    "opening_offset": round(float(m.offset), 9) + 0.0, "opening_range": list(m.opening_range)},
        "tcp": {"xyz": [round(float(v), 6) for v in m.tcp[:3, 3]], "rpy": [round(a, 9) for a in _rpy(m.tcp[:3, :3])]},
        "box_model": m.box,
        "actuation": {"max_finger_force": m.force, "speed": m.speed},
    }
    head = "".join(f"# {line}\n" for line in ["Written by `graspkit gripper init`; check it with `graspkit gripper check`.",
                                               *m.report])
    return head + yaml.safe_dump(data, sort_keys=False)


def write_description(m: MeasuredGripper, out_dir: str | os.PathLike, force: bool = False) -> Path:
    """Write ``out_dir/gripper.yaml`` (nothing else); refuses to overwrite unless ``force``."""
    from graspkit.fileio import atomic_write_text

    out = Path(out_dir)
    path = out / "gripper.yaml"
    if path.exists() and not force:
        raise GripperInitError(f"{path} exists; pass --force to replace it")
    return atomic_write_text(path, description_yaml(m, out))
