"""``GraspTrialCfg``: physics, phases and success thresholds of one close-and-lift trial.

Every default says why it is what it is.  Lengths in metres, times in seconds, forces in N.
"""
from __future__ import annotations

import math

from graspkit.config import check_int, check_positive, configclass
from graspkit.errors import ConfigError

__all__ = ["GraspTrialCfg", "OUTCOMES", "MOUNT_KP_LINEAR", "MOUNT_KV_LINEAR", "MOUNT_KP_ANGULAR", "MOUNT_KV_ANGULAR",
           "FINGER_KP", "FINGER_KV", "FINGER_ARMATURE_ANGULAR"]

# Tuned constants of the scene's servos (not per-trial settings: they are part of the robot model).
# Servo gains of the floating mount, tuned for a ~1 kg hand at a 2 ms step: stiff enough that a
# 1 kg object sags < 1 mm, critically damped (kv = 2 sqrt(kp m)), implicit damping keeps it stable.
MOUNT_KP_LINEAR = 20000.0  # N/m
MOUNT_KV_LINEAR = 300.0  # N s/m
MOUNT_KP_ANGULAR = 600.0  # N m/rad
MOUNT_KV_ANGULAR = 8.0  # N m s/rad
# Finger servo: the target ramps closed at the gripper's speed; the force saturates at the
# finger force ~7 mm after contact (kp = 1e4 N/m), then the grip force is constant.
FINGER_KP = 10000.0
FINGER_KV = 60.0
# Armature (reflected motor inertia, kg m^2) of the hand's revolute joints: a linkage's parts
# are light (the Robotiq 2F-85's inner finger: 1.6e-5 kg m^2) and, coupled by mimic equalities
# and a stiff servo, blow up at a 2 ms step without it (closing on nothing: `unstable`); 1e-3 is
# stable and adds < 0.1 kg equivalent at the jaws.  Prismatic joints get none (Franka unchanged).
FINGER_ARMATURE_ANGULAR = 1e-3


#: Trial outcomes, in the order they are decided.
OUTCOMES = ("collision_at_start", "unstable", "missed", "dropped", "slipped", "success")


@configclass
class GraspTrialCfg:
    """Settings of one trial (see docs/design.md, "The trial")."""

    # --- physics (top-level model options) ---
    timestep: float = 0.002
    """2 ms: stable for a 1 kg hand on stiff servos with implicitfast; 4x cheaper than 0.5 ms."""
    cone: str = "elliptic"
    """Elliptic friction cones: pyramidal ones under-estimate friction along diagonals."""
    impratio: float = 10.0
    """Frictional-to-normal impedance ratio: makes held objects stick instead of creeping."""
    noslip_iterations: int = 5
    """Post-solver no-slip passes: removes the residual slip of soft contacts under load."""
    condim: int = 4
    """Contact dimension on finger pads and object: 4 adds torsional friction (objects held
    off-centre do not spin between the pads)."""
    friction: float = 0.8
    """Sliding friction between pads and object (rubber pad on plastic/wood: 0.6-1.0)."""
    torsional_friction: float = 0.005
    """Torsional friction (m): a pad contact patch of a few millimetres."""
    contact_timeconst: float = 0.005
    """Time constant (s) of pad and object contacts (MuJoCo solref; used as at least 2 x timestep,
    MuJoCo's stability limit). With MuJoCo's default 0.02 s a 60-70 N grip sinks the pads about
    4 mm into the object (metal pads deform < 1 mm) and pinches thin parts out of the hand
    (top-10 precision 90 % instead of 100 % on 11 objects); 0.005 s: 0.5 mm (Franka, 70 N)."""
    floor_friction: float = 0.8
    """Object-floor friction: objects resting on a table do not skate away when touched."""
    object_density: float = 400.0
    """kg/m^3, used when ``object_mass`` is None: light plastic or wood (a 9 cm mug ~ 0.1 kg)."""
    object_mass: float | None = None
    """Total object mass (kg); overrides the density."""
    finger_force: float | None = None
    """Squeeze per pad (N), converted to each driven joint's units through the gripper's
    ``jaw_ratio``; None: the gripper description's drive force (``drive.force``, version 1:
    ``max_finger_force``)."""
    # --- phases ---
    pregrasp_distance: float = 0.05
    """The approach from this far behind the grasp (along -z) is checked for collisions."""
    approach_checks: int = 6
    """Poses along the approach checked kinematically (pre-grasp ... grasp)."""
    close_duration: float = 0.4
    """Fingers close with the full force; 0.4 s covers 4 cm at the Franka's 0.1 m/s pace."""
    lift_height: float = 0.10
    lift_duration: float = 0.5
    """Smooth (cosine) lift of ``lift_height`` along world +z."""
    hold_duration: float = 0.4
    """Hold at the top: objects that are slipping out fall during this."""
    shake: bool = False
    """Off by default: close-lift-hold already separates holding from slipping grasps; turn it
    on for a stricter test (ACRONYM-style)."""
    shake_amplitude: float = 0.02
    """Sideways (world x) amplitude of the shake (m): a brisk hand-over motion."""
    shake_frequency: float = 2.0
    """Hz; with the amplitude, about 3 m/s^2 peak acceleration."""
    shake_duration: float = 0.5
    # --- success thresholds ---
    penetration_tolerance: float = 0.002
    """Gripper-object (or gripper-floor) penetration above this before closing is a collision."""
    lift_fraction: float = 0.8
    """The object must rise by at least this fraction of ``lift_height``."""
    max_drift_position: float = 0.02
    """Object motion relative to the gripper from end of close to end of trial (m)."""
    max_drift_angle: float = math.radians(20)
    """Object rotation relative to the gripper from end of close to end of trial (rad)."""
    max_speed: float = 50.0
    """Any generalised velocity above this (m/s or rad/s) means the simulation blew up."""

    def __post_init__(self):
        check_positive(self, "timestep", "impratio", "friction", "floor_friction", "object_density",
                       "close_duration", "lift_height", "lift_duration", "max_speed",
                       "lift_fraction", "max_drift_position", "max_drift_angle")
        check_positive(self, "pregrasp_distance", "hold_duration", "shake_amplitude", "shake_frequency",
                       "shake_duration", "penetration_tolerance", "torsional_friction", allow_zero=True)
        check_int(self, "noslip_iterations", minimum=0)
        check_int(self, "approach_checks", minimum=1)
        if self.cone not in ("elliptic", "pyramidal"):
            raise ConfigError(f"GraspTrialCfg.cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        if self.condim not in (1, 3, 4, 6):
            raise ConfigError(f"GraspTrialCfg.condim must be 1, 3, 4 or 6, got {self.condim!r}")
        if self.timestep > 0.01:
            raise ConfigError(f"GraspTrialCfg.timestep {self.timestep} s is too coarse for contact (use <= 0.01)")
        if self.lift_fraction > 1:
            raise ConfigError("GraspTrialCfg.lift_fraction must be <= 1")
        check_positive(self, "contact_timeconst")
        for name in ("object_mass", "finger_force"):
            value = getattr(self, name)
            if value is not None:
                check_positive(self, name)
