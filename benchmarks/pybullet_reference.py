"""A second engine for the dataset labels: the dataset trial protocol re-run in PyBullet.

Nothing here uses the project's simulator (``sim_eval.physics.scene`` / ``sim_eval.physics.trial``): the hand is
PyBullet's own Franka hand (the ``panda_hand`` link and its two fingers, rewritten from
``pybullet_data/franka_panda/panda.urdf`` into a small URDF of their own, the same collision meshes),
free-floating and moved by a fixed constraint to the world (``p.changeConstraint``); the object
is its own convex decomposition of the mesh (CoACD at threshold 0.02 without a hull limit: finer
than the project's 0.03 / 16 hulls of 48 vertices; or V-HACD, ``p.vhacd``; a convex mesh is its
own hull), cached on disk, with the dataset's mass, centre of mass, inertia and friction; the
floor is pybullet_data's ``plane.urdf``.  From the project it reads only the gripper description
(the TCP, the opening range, force and speed: ``graspkit.gripper``) and the protocol's numbers
(``GraspTrialCfg.dataset(fast=False)``, docs/design.md "The trial").

Contact model: Bullet's (sequential impulses, rigid contacts with error reduction, friction
anchors), the frictions combined so that pad-object and object-floor pairs get the protocol's
values (Bullet multiplies the two bodies' coefficients), torsional friction as Bullet's spinning
friction, collision margins of 0.1 mm instead of PyBullet's 1 mm (distances are reported
without them).

The protocol, as :class:`sim_eval.physics.trial.TrialRunner` runs it with ``shake_mode="grasp"``:

1. kinematic approach check: the open hand at ``approach_checks`` poses from ``pregrasp_distance``
   behind the grasp to the grasp; a hand-object or hand-floor penetration deeper than
   ``penetration_tolerance`` is ``collision_at_start`` (``p.getClosestPoints``);
2. close: both finger targets ramp closed at the gripper's speed from ``open_length +
   open_check_margin`` (clipped to the range), position control limited to the finger force
   (70 N per finger), the fingers coupled 1:1 (a gear constraint, as the URDF's ``<mimic>``),
   for ``close_duration`` and on until settled (both fingers touch, jaws and object slower than
   ``close_stall_speed``) or shut, at most the travel time plus ``close_settle_duration``;
   ``missed`` unless both fingers touch the object afterwards.  With ``support="free"`` there
   is no floor and the object floats weightless (its weight carried at its centre of mass by an
   external force) until the close ends, free to be pushed by the fingers;
3. lift ``lift_height`` along world +z (raised cosine over ``lift_duration``), hold;
4. the grasp-frame shake: along the approach (grasp z) and about the closing axis (grasp x,
   through the grasp point) at once, each a sine under a raised-cosine envelope, then a settle;
5. judge: ``dropped`` (the object rose less than ``lift_fraction`` of the lift and no finger
   touches it, or it left the hand early: no hand link touching and > ``max_drift_position``
   away from its place in the hand for two 20 ms checks in a row), ``slipped`` (rose too little
   while a finger touches, or moved more than ``max_drift_position`` / ``max_drift_angle``
   relative to the grasp frame since the end of the close), ``success``; ``unstable`` when a
   velocity is non-finite or above ``max_speed`` (the object's spin: ``max_spin``); ``timeout``
   past ``RefSettings.max_wall`` (not a MuJoCo outcome).

Each trial starts from an empty world (``p.resetSimulation``), so results do not depend on the
order the grasps run in.
"""
from __future__ import annotations

import atexit
import contextlib
import hashlib
import math
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["RefSettings", "RefResult", "PyBulletReference", "hand_urdf_text", "object_hulls", "protocol_from_project"]

HULL_CACHE_VERSION = 2


@contextlib.contextmanager
def _stdout_to_stderr():
    """C-level output (PyBullet's build banner, V-HACD's progress) goes to stderr while inside:
    a benchmark's stdout carries its JSON report only."""
    import ctypes

    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)


def _pb():
    """``pybullet``, imported with its banner on stderr."""
    if "pybullet" not in sys.modules:
        with _stdout_to_stderr():
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]


def _pybullet_data() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def hand_urdf_text(hand_mass: float = 0.73, finger_mass: float = 0.015) -> str:
    """The Franka hand as a free-floating URDF: ``panda_hand`` (base) and the two prismatic
    fingers of pybullet_data's panda.urdf (their frames, axes, limits and collision meshes),
    with plausible masses and inertias instead of the file's placeholders (0.1 kg m^2 per
    finger).  The hand's inertial frame is its link frame, so the base pose PyBullet reports is
    the link pose.  Link 0: left finger (+y), link 1: right finger (-y)."""
    mesh = _pybullet_data() / "franka_panda" / "meshes" / "collision"
    hx, hy, hz = 0.063, 0.204, 0.092  # the palm's extent (collision/hand.obj)
    ih = (hand_mass / 12 * (hy ** 2 + hz ** 2), hand_mass / 12 * (hx ** 2 + hz ** 2), hand_mass / 12 * (hx ** 2 + hy ** 2))
    fx, fy, fz = 0.021, 0.026, 0.054  # a finger's extent (collision/finger.obj)
    i_f = (finger_mass / 12 * (fy ** 2 + fz ** 2), finger_mass / 12 * (fx ** 2 + fz ** 2), finger_mass / 12 * (fx ** 2 + fy ** 2))

    def inertial(m, xyz, i):
        return (f'<inertial><origin xyz="{xyz}" rpy="0 0 0"/><mass value="{m}"/>'
                f'<inertia ixx="{i[0]:.3e}" ixy="0" ixz="0" iyy="{i[1]:.3e}" iyz="0" izz="{i[2]:.3e}"/></inertial>')

    def finger(name, sign, rpy):
        return (f'<link name="{name}">{inertial(finger_mass, f"0 {0.01 * sign} 0.02", i_f)}'
                f'<collision><origin xyz="0 0 0" rpy="{rpy}"/><geometry><mesh filename="{mesh / "finger.obj"}"/></geometry>'
                f'</collision></link>')

    return f"""<?xml version="1.0"?>
<robot name="reference_franka_hand">
  <link name="panda_hand">{inertial(hand_mass, "0 0 0", ih)}
    <collision><geometry><mesh filename="{mesh / 'hand.obj'}"/></geometry></collision></link>
  {finger("panda_leftfinger", 1, "0 0 0")}
  {finger("panda_rightfinger", -1, "0 0 3.14159265359")}
  <joint name="panda_finger_joint1" type="prismatic"><parent link="panda_hand"/><child link="panda_leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/><limit effort="200" lower="0.0" upper="0.04" velocity="0.2"/></joint>
  <joint name="panda_finger_joint2" type="prismatic"><parent link="panda_hand"/><child link="panda_rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit effort="200" lower="0.0" upper="0.04" velocity="0.2"/></joint>
</robot>
"""


def protocol_from_project(support: str = "floor") -> dict:
    """The dataset trial protocol's numbers (``GraspTrialCfg.dataset(fast=False)``: full phases,
    no early exits; the labels of ``DATASET_FAST`` agree with it on 99.7 %), with ``support``
    ``"floor"`` or ``"free"`` (no floor; the object held in place until the fingers have closed)."""
    from sim_eval.physics.config import GraspTrialCfg

    c = GraspTrialCfg.dataset(fast=False, support=support)
    keys = ("support", "close_settle_duration", "close_stall_speed", "friction", "torsional_friction", "floor_friction", "finger_force", "pregrasp_distance", "approach_checks",
            "close_duration", "lift_height", "lift_duration", "hold_duration", "shake_linear_amplitude",
            "shake_linear_frequency", "shake_linear_duration", "shake_angular_amplitude", "shake_angular_frequency",
            "shake_angular_duration", "shake_angular_delay", "shake_settle_duration", "penetration_tolerance",
            "lift_fraction", "max_drift_position", "max_drift_angle", "max_speed", "max_spin")
    return {k: getattr(c, k) for k in keys}


@dataclass
class RefSettings:
    """PyBullet's own settings (the protocol's numbers come from :func:`protocol_from_project`)."""

    timestep: float = 1.0 / 1000
    """1 ms.  Measured on 241 dataset grasps (bench_labels.py): 1/240 s (PyBullet's default)
    changes 10 success labels against 1 ms (fingertip grasps drop, held grasps slip), 1/4000 s
    1 of 40."""
    solver_iterations: int = 100
    """Sequential-impulse iterations per step (PyBullet's default: 50)."""
    decomposition: str = "coacd:0.02"
    """``"coacd:THRESHOLD"`` (CoACD without a hull limit or vertex decimation; the project's
    hulls: threshold 0.03, at most 16 hulls of 48 vertices) or ``"vhacd"`` (``p.vhacd``).
    CoACD at 0.02 follows the project meshes within 0.35 mm (95th percentile, both ways); V-HACD
    (at these settings) over-covers the bottle by 2.4 mm."""
    vhacd_resolution: int = 1_000_000
    """V-HACD voxels (PyBullet's default 100,000): thin walls need fine voxels."""
    vhacd_concavity: float = 0.001
    """V-HACD's concavity limit (default 0.0025): more, tighter hulls."""
    vhacd_max_vertices: int = 64
    sat: bool = False
    """Separating-axis contacts with face clipping between convex shapes (``enableSAT`` and the
    shapes' ``URDF_INITIALIZE_SAT_FEATURES``) instead of GJK/EPA's one point per shape pair and
    step.  Off: on the disagreements it changed no outcome, cost 1.4-7.5x the time per trial,
    and one 241-trial run with it did not finish in 15 min."""
    friction_anchor: bool = True
    """Bullet's friction anchors on the object: static friction holds its contact point (no creep),
    the role MuJoCo's noslip passes play."""
    touch_tolerance: float = 5e-4
    """A finger touches the object when their distance (Bullet's, margins included) is below this (m)."""
    collision_margin: float = 1e-4
    """Bullet's collision margin of the hand's and the object's convex shapes (m; PyBullet's
    default, 1 mm, makes every mesh touch 1 mm early: the fingers then reach 2 mm further along
    the approach than their meshes).  Distances are reported without it (see ``_distances``)."""
    hand_max_force: float = 5000.0
    """Force limit (N) of the constraint that moves the hand: far above any load, a stiff mount."""
    hand_erp: float = 0.8
    """Error reduction of that constraint per step: the hand follows its target 4 ms behind (1 mm
    at 0.25 m/s, measured), a delay that leaves the commanded accelerations as they are."""
    finger_position_gain: float = 0.3
    """PyBullet position control's gain on the finger targets."""
    early_exit: bool = True
    """Stop a trial once its object has left the hand (the outcome is then ``dropped``)."""
    check_every: float = 0.02
    """s between stability and drop checks (MuJoCo's trial: 10 steps of 2 ms)."""
    gravity: float = 9.81
    max_wall: float = 60.0
    """s of wall time one trial may take; past it the trial ends as ``timeout``."""

    def describe(self) -> dict:
        return asdict(self)


@dataclass
class RefResult:
    outcome: str
    success: bool
    lift_height: float = 0.0
    drift_position: float = 0.0
    drift_angle: float = 0.0
    start_penetration: float = 0.0
    fingers_after_close: int = 0
    fingers_at_end: int = 0
    """Fingers touching the object when the trial ends (ACRONYM's ``object_in_gripper``: 2)."""
    steps: int = 0
    wall_time: float = 0.0
    detail: str = ""
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


# --- object decomposition -------------------------------------------------------------------

def _cache_dir() -> Path:
    d = Path(os.environ.get("GRASPKIT_BENCH_CACHE", Path(tempfile.gettempdir()) / "graspkit-bench-labels"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def _write_obj(path: Path, hulls) -> None:
    lines, off = [], 1
    for k, (v, f) in enumerate(hulls):
        lines.append(f"o hull_{k}")
        lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in np.asarray(v, np.float64)]
        lines += [f"f {a + off} {b + off} {c + off}" for a, b, c in np.asarray(f, np.int64)]
        off += len(v)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)


def _read_obj_hulls(path: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """The ``o`` groups of an OBJ file as (vertices, faces) with local indices."""
    hulls, verts, faces = [], [], []

    def flush():
        if faces:
            f = np.array(faces, np.int64)
            used = np.unique(f)
            remap = -np.ones(len(verts), np.int64)
            remap[used] = np.arange(len(used))
            hulls.append((np.array(verts, np.float64)[used], remap[f]))

    for line in Path(path).read_text().splitlines():
        if line.startswith("o "):
            flush()
            faces = []
        elif line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:4]])
    flush()
    return hulls


def object_hulls(mesh_path: str | os.PathLike, scale: float, settings: RefSettings) -> dict:
    """The object's own convex decomposition (mesh frame, scaled), cached under
    ``$GRASPKIT_BENCH_CACHE`` (default: the temp folder's ``graspkit-bench-labels``): the OBJ file
    PyBullet loads (one convex hull per ``o`` group), the hull count, the hulls' summed volume
    against the mesh's (None for an open mesh) and the seconds the decomposition took (0 cached)."""
    import trimesh

    data = Path(mesh_path).read_bytes()
    method = settings.decomposition
    if method == "vhacd":
        params = f"vhacd-r{settings.vhacd_resolution}-c{settings.vhacd_concavity}-v{settings.vhacd_max_vertices}"
    elif method.startswith("coacd:"):
        params = f"coacd-t{float(method.split(':', 1)[1])}"
    else:
        raise ValueError(f"decomposition must be 'vhacd' or 'coacd:THRESHOLD', got {method!r}")
    key = hashlib.sha256(data + f"|{float(scale)!r}|{params}|{HULL_CACHE_VERSION}".encode()).hexdigest()[:20]
    out = _cache_dir() / f"{Path(mesh_path).stem}-{key}.obj"
    mesh = trimesh.load(str(mesh_path), process=False, force="mesh")
    mesh.apply_scale(float(scale))
    seconds = 0.0
    convex = mesh.is_watertight and abs(mesh.convex_hull.volume / mesh.volume - 1.0) < 1e-3
    if not out.exists():
        t0 = time.perf_counter()
        if convex:  # a convex mesh is its own decomposition (V-HACD's voxels would grow it ~0.5 mm)
            hulls = [(np.asarray(mesh.vertices), np.asarray(mesh.faces))]
        elif method == "vhacd":
            p = _pb()
            src, raw, vlog = (out.with_name(f"{out.stem}.{os.getpid()}.{k}") for k in ("input.obj", "vhacd.obj", "log"))
            mesh.export(str(src))
            cid = p.connect(p.DIRECT)
            try:
                with _stdout_to_stderr():
                    p.vhacd(str(src), str(raw), str(vlog), resolution=settings.vhacd_resolution,
                            concavity=settings.vhacd_concavity, maxNumVerticesPerCH=settings.vhacd_max_vertices,
                            physicsClientId=cid)
            finally:
                p.disconnect(cid)
            hulls = _read_obj_hulls(raw)
            for f in (raw, src, vlog):
                f.unlink(missing_ok=True)
        else:
            import coacd

            coacd.set_log_level("error")
            parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
                                    threshold=float(method.split(":", 1)[1]), max_convex_hull=-1,
                                    preprocess_mode="off")  # the remesh thickens thin walls
            hulls = [(np.asarray(v), np.asarray(f)) for v, f in parts]
        hulls = [trimesh.Trimesh(v, f).convex_hull for v, f in hulls if len(v) >= 4]
        _write_obj(out, [(h.vertices, h.faces) for h in hulls])
        seconds = time.perf_counter() - t0
    hulls = _read_obj_hulls(out)
    hull_volume = float(sum(trimesh.Trimesh(v, f).convex_hull.volume for v, f in hulls))
    mesh_volume = float(mesh.volume) if mesh.is_watertight else None
    return {"file": str(out), "hulls": hulls, "n_hulls": len(hulls), "hull_volume": hull_volume,
            "mesh_volume": mesh_volume,
            "volume_error": None if not mesh_volume else hull_volume / mesh_volume - 1.0,
            "seconds": seconds, "method": "convex mesh" if convex else params}


# --- small pose helpers ------------------------------------------------------------------------

def _quat_xyzw(R: np.ndarray) -> list[float]:
    """Quaternion (x, y, z, w) of a rotation matrix (Shepperd's method; called every step, so
    no scipy)."""
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(R, np.float64).tolist()
    tr = a + e + i
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(h - f) / s, (c - g) / s, (d - b) / s, 0.25 * s]
    elif a > e and a > i:
        s = 2.0 * math.sqrt(1.0 + a - e - i)
        q = [0.25 * s, (b + d) / s, (c + g) / s, (h - f) / s]
    elif e > i:
        s = 2.0 * math.sqrt(1.0 + e - a - i)
        q = [(b + d) / s, 0.25 * s, (f + h) / s, (c - g) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + i - a - e)
        q = [(c + g) / s, (f + h) / s, 0.25 * s, (d - b) / s]
    n = math.sqrt(sum(x * x for x in q))
    return [x / n for x in q]


def _matrix(pos, quat_xyzw) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    T[:3, 3] = pos
    return T


def _rot_x(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _wave(t: float, amplitude: float, frequency: float, duration: float) -> float:
    """``amplitude sin(2 pi f t)`` under a raised-cosine envelope over the first and last half
    cycle (0 outside ``[0, duration]``): the dataset shake's waveform (docs/design.md)."""
    if duration <= 0 or t < 0 or t > duration:
        return 0.0
    ramp = min(0.5 / frequency, duration / 2)
    r = min(max(min(t, duration - t) / ramp, 0.0), 1.0)
    return amplitude * 0.5 * (1 - math.cos(math.pi * r)) * math.sin(2 * math.pi * frequency * t)


def _angle(R: np.ndarray) -> float:
    return float(math.acos(min(1.0, max(-1.0, (np.trace(R) - 1) / 2))))


# --- the trial ---------------------------------------------------------------------------------

class PyBulletReference:
    """Re-runs dataset grasps of one gripper (Franka hand) in PyBullet (DIRECT, no GUI)."""

    def __init__(self, gripper, settings: RefSettings | None = None, protocol: dict | None = None):
        p = _pb()

        if gripper.name != "franka_hand":
            raise ValueError(f"the PyBullet reference models the Franka hand only, not {gripper.name!r}")
        self.p = p
        self.grip = gripper
        self.s = settings or RefSettings()
        self.proto = protocol or protocol_from_project()
        self.cid = p.connect(p.DIRECT)
        self.hand_file = _cache_dir() / f"reference_franka_hand-{os.getpid()}.urdf"
        self.hand_file.write_text(hand_urdf_text())
        atexit.register(self.close)  # worker processes of a pool never call close()
        self.force = float(self.proto["finger_force"] or gripper.actuation.force)
        self.speed = float(gripper.actuation.speed)
        self.margin = float(gripper.collision_cfg().open_check_margin)
        self.floor = self.proto.get("support", "floor") == "floor"
        self.obj = None

    def close(self) -> None:
        try:
            self.p.disconnect(self.cid)
        except Exception:
            pass
        self.hand_file.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def set_object(self, mesh_path: str | os.PathLike, scale: float, mass: float, com, inertia, friction: float,
                   pose: np.ndarray, hull_file: str | None = None) -> dict:
        """The object of the next trials: its mesh file and scale, mass (kg), centre of mass (3,)
        and inertia (3, 3) about it in the mesh frame, friction, world pose (4, 4).  Returns
        :func:`object_hulls`' summary.  ``hull_file``: an OBJ of convex hulls (one per ``o``
        group, mesh frame) to use instead of the reference's own decomposition."""
        if hull_file is None:
            hulls = object_hulls(mesh_path, scale, self.s)
        else:
            hulls = {"file": str(hull_file), "hulls": _read_obj_hulls(Path(hull_file)), "method": "given"}
            hulls["n_hulls"] = len(hulls["hulls"])
        inertia = np.asarray(inertia, np.float64)
        w, V = np.linalg.eigh(0.5 * (inertia + inertia.T))
        if np.linalg.det(V) < 0:
            V[:, 0] = -V[:, 0]
        pose = np.array(pose, np.float64)
        # the hulls' lowest point at the floor when they reach below the mesh's (no start penetration)
        lowest = min(float((np.asarray(v) @ pose[:3, :3].T + pose[:3, 3])[:, 2].min()) for v, _ in hulls["hulls"])
        lift = max(0.0, -lowest) if self.floor else 0.0
        pose[2, 3] += lift
        self.obj = dict(file=hulls["file"], mass=float(mass), com=np.asarray(com, np.float64), inertia_axes=V,
                        inertia_diag=np.maximum(w, 1e-9), friction=float(friction), pose=pose)
        info = {k: v for k, v in hulls.items() if k != "hulls"}
        info["raised_mm"] = round(lift * 1000, 3)
        return info

    # --- world -----------------------------------------------------------------------------

    def _build(self, hand_pose: np.ndarray, q_open: float):
        p, cid, s, o = self.p, self.cid, self.s, self.obj
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -s.gravity, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=s.timestep, numSolverIterations=s.solver_iterations, numSubSteps=0,
                                    deterministicOverlappingPairs=1, enableSAT=int(s.sat), physicsClientId=cid)
        sat = p.URDF_INITIALIZE_SAT_FEATURES if s.sat else 0
        plane = None
        if self.floor:
            plane = p.loadURDF(str(_pybullet_data() / "plane.urdf"), physicsClientId=cid)
            # Bullet multiplies the two bodies' sliding frictions: the floor's 1 x the object's;
            # torsional: the object's spinning friction x the other's sliding friction (1)
            p.changeDynamics(plane, -1, lateralFriction=float(self.proto["floor_friction"]) / o["friction"],
                             spinningFriction=0.0, rollingFriction=0.0, physicsClientId=cid)
        shape = p.createCollisionShape(p.GEOM_MESH, fileName=o["file"], flags=sat, physicsClientId=cid)
        R = o["pose"][:3, :3]
        obj = p.createMultiBody(baseMass=o["mass"], baseCollisionShapeIndex=shape, basePosition=o["pose"][:3, 3].tolist(),
                                baseOrientation=_quat_xyzw(R), baseInertialFramePosition=o["com"].tolist(),
                                baseInertialFrameOrientation=_quat_xyzw(o["inertia_axes"]), physicsClientId=cid)
        p.changeDynamics(obj, -1, collisionMargin=s.collision_margin, lateralFriction=o["friction"], spinningFriction=float(self.proto["torsional_friction"]),
                         rollingFriction=0.0, linearDamping=0.0, angularDamping=0.0,
                         localInertiaDiagonal=o["inertia_diag"].tolist(), frictionAnchor=int(s.friction_anchor),
                         physicsClientId=cid)
        hand = p.loadURDF(str(self.hand_file), basePosition=hand_pose[:3, 3].tolist(), baseOrientation=_quat_xyzw(hand_pose[:3, :3]),
                          useFixedBase=False, flags=sat, physicsClientId=cid)
        for link in (-1, 0, 1):
            p.changeDynamics(hand, link, collisionMargin=s.collision_margin, lateralFriction=1.0, spinningFriction=0.0, rollingFriction=0.0,
                             linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=cid)
        for j in (0, 1):
            p.resetJointState(hand, j, q_open, physicsClientId=cid)
            p.setJointMotorControl2(hand, j, p.VELOCITY_CONTROL, force=0.0, physicsClientId=cid)
        self.ids = (plane, obj, hand)
        # the object's link frame from its inertial frame (what getBasePositionAndOrientation gives)
        Ti = np.eye(4)
        Ti[:3, :3] = o["inertia_axes"]
        Ti[:3, 3] = o["com"]
        self._inertial_inv = np.linalg.inv(Ti)
        return plane, obj, hand

    def _object_pose(self) -> np.ndarray:
        pos, q = self.p.getBasePositionAndOrientation(self.ids[1], physicsClientId=self.cid)
        return _matrix(pos, q) @ self._inertial_inv

    def _hand_pose(self) -> np.ndarray:
        pos, q = self.p.getBasePositionAndOrientation(self.ids[2], physicsClientId=self.cid)
        return _matrix(pos, q)

    def _distances(self, a: int, b: int, link: int | None = None, within: float = 0.0) -> float:
        """Smallest distance (m, < 0: penetration) between the surfaces of bodies ``a`` (``link``
        of it) and ``b`` below ``within``; +inf when none.  Bullet reports the distance between
        the shapes grown by their collision margins: added back (the plane's box has none)."""
        margin = sum(self.s.collision_margin for body in (a, b) if body != self.ids[0])
        kw = {} if link is None else {"linkIndexA": link}
        pts = self.p.getClosestPoints(a, b, within, physicsClientId=self.cid, **kw)
        return min((c[8] for c in pts), default=math.inf) + margin

    def _touch(self, link: int | None) -> bool:
        """Bullet has (or is about to have) a contact between the hand (``link`` of it) and the
        object: their distance, margins included (Bullet's contacts are at 0), is below
        ``touch_tolerance``."""
        _, obj, hand = self.ids
        kw = {} if link is None else {"linkIndexA": link}
        return bool(self.p.getClosestPoints(hand, obj, self.s.touch_tolerance, physicsClientId=self.cid, **kw))

    def _fingers_touching(self) -> int:
        return sum(self._touch(k) for k in (0, 1))

    def _any_touching(self) -> bool:
        return self._touch(None)

    def run(self, grasp_world: np.ndarray, open_length: float, record: bool = False) -> RefResult:
        """One trial of the grasp frame ``grasp_world`` (4, 4, world) opened to ``open_length``."""
        p, cid, s, P = self.p, self.cid, self.s, self.proto
        t_wall = time.perf_counter()
        G = np.asarray(grasp_world, np.float64)
        tcp = np.asarray(self.grip.tcp_at(open_length), np.float64)
        tcp_inv = np.linalg.inv(tcp)
        lo, hi = self.grip.opening_range
        opening = float(np.clip(open_length + self.margin, lo, hi))
        q_open = opening / 2  # opening = q1 + q2 (gripper.yaml)
        hand_goal = G @ tcp_inv
        plane, obj, hand = self._build(hand_goal, q_open)
        trace = {"t": [], "object": [], "hand": [], "q": []} if record else None

        def result(outcome, **kw):
            return RefResult(outcome=outcome, success=outcome == "success", wall_time=time.perf_counter() - t_wall, **kw)

        # 1. approach sweep (kinematic)
        worst = 0.0
        for dist in np.linspace(P["pregrasp_distance"], 0.0, int(P["approach_checks"])):
            H = hand_goal.copy()
            H[:3, 3] -= dist * G[:3, 2]
            p.resetBasePositionAndOrientation(hand, H[:3, 3].tolist(), _quat_xyzw(H[:3, :3]), physicsClientId=cid)
            p.performCollisionDetection(physicsClientId=cid)
            for other in (obj, plane) if plane is not None else (obj,):
                d = self._distances(hand, other, None, 0.0)
                if d < 0:
                    worst = max(worst, -d)
        if worst > P["penetration_tolerance"]:
            return result("collision_at_start", start_penetration=worst, detail=f"penetration {worst * 1000:.1f} mm on the approach")
        p.resetBasePositionAndOrientation(hand, hand_goal[:3, 3].tolist(), _quat_xyzw(hand_goal[:3, :3]), physicsClientId=cid)
        p.resetBaseVelocity(hand, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        con = p.createConstraint(hand, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], hand_goal[:3, 3].tolist(),
                                 childFrameOrientation=_quat_xyzw(hand_goal[:3, :3]), physicsClientId=cid)
        p.changeConstraint(con, maxForce=s.hand_max_force, erp=s.hand_erp, physicsClientId=cid)
        gear = p.createConstraint(hand, 0, hand, 1, p.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        p.changeConstraint(gear, gearRatio=-1, erp=0.2, maxForce=10 * self.force, physicsClientId=cid)

        dt = s.timestep
        check = max(1, int(round(s.check_every / dt)))
        steps = [0]
        timed_out = [False]
        vmax, spin = float(P["max_speed"]), float(P["max_spin"])

        def stable() -> bool:
            v, w = p.getBaseVelocity(obj, physicsClientId=cid)
            vh, wh = p.getBaseVelocity(hand, physicsClientId=cid)
            qv = [st[1] for st in p.getJointStates(hand, [0, 1], physicsClientId=cid)]
            vals = np.array([*v, *vh, *wh, *qv])
            wo = np.array(w)
            if not (np.isfinite(vals).all() and np.isfinite(wo).all()):
                return False
            return bool(np.abs(vals).max() < vmax and wo @ wo < spin ** 2)

        def fingers(targets):
            p.setJointMotorControlArray(hand, [0, 1], p.POSITION_CONTROL, targetPositions=[targets, targets],
                                        forces=[self.force, self.force], positionGains=[s.finger_position_gain] * 2,
                                        physicsClientId=cid)

        def advance(duration, hand_at=None, finger_at=None, stop=None):
            """Step ``duration`` s; ``hand_at(t)`` / ``finger_at(t)``: targets at phase time t (end
            of the step); ``stop()`` checked with stability every ``check_every``.  Returns
            (stable, stopped)."""
            n = max(1, int(round(duration / dt)))
            for k in range(n):
                t = (k + 1) * dt
                if finger_at is not None:
                    fingers(finger_at(t))
                if hand_at is not None:
                    H = hand_at(t)
                    p.changeConstraint(con, H[:3, 3].tolist(), jointChildFrameOrientation=_quat_xyzw(H[:3, :3]),
                                       maxForce=s.hand_max_force, erp=s.hand_erp, physicsClientId=cid)
                if weightless[0]:  # its weight carried at its centre of mass (gravity compensation)
                    com = p.getBasePositionAndOrientation(obj, physicsClientId=cid)[0]
                    p.applyExternalForce(obj, -1, [0.0, 0.0, self.obj["mass"] * s.gravity], com, p.WORLD_FRAME,
                                         physicsClientId=cid)
                p.stepSimulation(physicsClientId=cid)
                steps[0] += 1
                if (k + 1) % check == 0 or k == n - 1:
                    if time.perf_counter() - t_wall > s.max_wall:
                        timed_out[0] = True
                        return False, False
                    if trace is not None:
                        trace["t"].append(steps[0] * dt)
                        trace["object"].append(self._object_pose())
                        trace["hand"].append(self._hand_pose())
                        trace["q"].append([st[0] for st in p.getJointStates(hand, [0, 1], physicsClientId=cid)])
                    if not stable():
                        return False, False
                    if stop is not None and stop():
                        return True, True
            return True, False

        def grasp_rel() -> np.ndarray:
            return np.linalg.inv(self._hand_pose() @ tcp) @ self._object_pose()

        def extra():
            return {"trace": trace} if trace is not None else {}

        weightless = [not self.floor]  # "free": the object floats, weightless, until the fingers have closed

        # 2. close: targets ramp at the finger speed to 5 cm past closed per finger, force-limited,
        # for close_duration; a close that has not settled by then goes on (in check_every steps)
        # until both fingers touch and jaws and object have stopped, or the fingers are shut, at
        # most the fingers' travel time at their speed plus close_settle_duration
        q_end = -0.05

        def ramp(t):
            return max(q_open - self.speed * t, q_end)

        ok, _ = advance(P["close_duration"], finger_at=ramp)
        elapsed = float(P["close_duration"])
        cap = max(elapsed, q_open / self.speed + float(P["close_settle_duration"]))
        stall = float(P["close_stall_speed"])

        def settled() -> bool:
            qs = p.getJointStates(hand, [0, 1], physicsClientId=cid)
            if max(st[0] for st in qs) < 1e-4:
                return True  # shut
            v, w = p.getBaseVelocity(obj, physicsClientId=cid)
            slow = max(abs(st[1]) for st in qs) < stall and np.linalg.norm(v) < stall and 0.05 * np.linalg.norm(w) < stall
            return slow and self._fingers_touching() == 2

        while ok and elapsed < cap - 1e-9 and not settled():
            ok, _ = advance(min(s.check_every, cap - elapsed), finger_at=lambda t, t0=elapsed: ramp(t0 + t))
            elapsed += s.check_every
        weightless[0] = False
        if not ok:
            if timed_out[0]:
                return result("timeout", steps=steps[0], detail=f"more than {s.max_wall:.0f} s of wall time", extra=extra())
            return result("unstable", steps=steps[0], detail="diverged while closing", extra=extra())
        n_touch = self._fingers_touching()
        if n_touch < 2:
            return result("missed", steps=steps[0], fingers_after_close=n_touch,
                          detail="not both fingers touch the object after closing", extra=extra())
        T0 = grasp_rel()
        z0 = float(self._object_pose()[2, 3])
        fingers(q_end)
        free = [0]
        left = {}

        def lost() -> bool:
            if np.linalg.norm(grasp_rel()[:3, 3] - T0[:3, 3]) <= P["max_drift_position"] or self._any_touching():
                free[0] = 0
                return False
            free[0] += 1
            if free[0] < 2:
                return False
            left["t"] = steps[0] * dt
            return True

        stop = lost if s.early_exit else None

        # 3. lift along world +z (raised cosine), hold
        h, T_lift = float(P["lift_height"]), float(P["lift_duration"])

        def lifted(t):
            H = hand_goal.copy()
            H[2, 3] += h * 0.5 * (1 - math.cos(math.pi * min(t / T_lift, 1.0)))
            return H

        ok, stopped = advance(T_lift, hand_at=lifted, stop=stop)
        top = lifted(T_lift)
        if ok and not stopped:
            ok, stopped = advance(P["hold_duration"], hand_at=lambda t: top, stop=stop)
        # 4. the grasp-frame shake about the grasp point, then the settle at rest
        if ok and not stopped:
            G_top = top @ tcp
            delay = P["shake_linear_duration"] if P["shake_angular_delay"] is None else P["shake_angular_delay"]
            total = max(P["shake_linear_duration"], delay + P["shake_angular_duration"])

            def shaken(t):
                sl = _wave(t, P["shake_linear_amplitude"], P["shake_linear_frequency"], P["shake_linear_duration"])
                th = _wave(t - delay, P["shake_angular_amplitude"], P["shake_angular_frequency"], P["shake_angular_duration"])
                Gs = G_top.copy()
                Gs[:3, :3] = G_top[:3, :3] @ _rot_x(th)
                Gs[:3, 3] = G_top[:3, 3] + sl * G_top[:3, 2]
                return Gs @ tcp_inv

            if total > 0:
                ok, stopped = advance(total, hand_at=shaken, stop=stop)
            if ok and not stopped and P["shake_settle_duration"] > 0:
                rest = shaken(total)
                ok, stopped = advance(P["shake_settle_duration"], hand_at=lambda t: rest, stop=stop)
        if not ok:
            if timed_out[0]:
                return result("timeout", steps=steps[0], detail=f"more than {s.max_wall:.0f} s of wall time", extra=extra())
            return result("unstable", steps=steps[0], detail="diverged while lifting", extra=extra())
        # 5. judge
        T1 = grasp_rel()
        lift_h = float(self._object_pose()[2, 3]) - z0
        drift_p = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
        drift_a = _angle(T0[:3, :3].T @ T1[:3, :3])
        touching = self._fingers_touching()
        kw = dict(lift_height=lift_h, drift_position=drift_p, drift_angle=drift_a, fingers_after_close=n_touch,
                  fingers_at_end=touching, steps=steps[0], extra=extra())
        if left:
            return result("dropped", detail=f"object left the hand at t = {left['t']:.2f} s", **kw)
        if lift_h < P["lift_fraction"] * h:
            return result("slipped" if touching else "dropped", detail=f"object rose {lift_h * 100:.1f} cm", **kw)
        if drift_p > P["max_drift_position"] or drift_a > P["max_drift_angle"]:
            return result("slipped", detail=f"object moved {drift_p * 1000:.0f} mm / {math.degrees(drift_a):.0f} deg in the hand", **kw)
        return result("success", **kw)
