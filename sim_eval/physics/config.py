"""``GraspTrialCfg``: physics, phases and success thresholds of one close-and-lift trial.

Every default says why it is what it is.  Lengths in metres, times in seconds, forces in N.
"""
from __future__ import annotations

import math

from graspkit.config import check_int, check_positive, configclass
from graspkit.errors import ConfigError

__all__ = ["GraspTrialCfg", "OUTCOMES", "SHAKE_MODES", "SUPPORTS", "DATASET_PROTOCOL", "DATASET_FAST", "MOUNT_KP_LINEAR",
           "MOUNT_KV_LINEAR", "MOUNT_KP_ANGULAR", "MOUNT_KV_ANGULAR", "FINGER_KP", "FINGER_KV", "FINGER_ARMATURE_ANGULAR",
           "FINGER_ACCEL_LINEAR", "TRIAL_MODEL_VERSION"]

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
# stable and adds < 0.1 kg equivalent at the jaws.  Prismatic joints: FINGER_ACCEL_LINEAR.
FINGER_ARMATURE_ANGULAR = 1e-3
# Most acceleration (m/s^2) the jaw force may give a slide joint of the hand: MuJoCo's soft
# constraints (a mimic or coupling equality, a joint limit, a pad contact) are stiff in
# acceleration, so their force per mm scales with the mass they hold: a 15 g finger (example-robot-
# data's panda.urdf, 50 N at the jaws) pushed 8 mm off its mimic and out of the box.  A slide
# joint gets armature (reflected motor inertia) up to force / FINGER_ACCEL_LINEAR with the mass
# it moves, the force being the larger of the jaw force and the slide servos' force limits (one
# servo on a mimic pair pushes its own finger with both jaws' force before the mimic passes half
# on); 700 is the pybullet Franka's 70 N on 0.1 kg fingers (unchanged, as is any finger heavy
# enough), where they hold within ~2 mm at the 5 ms time constant.
FINGER_ACCEL_LINEAR = 700.0
#: The simulated model's version beyond GraspTrialCfg (armature rules, equality and contact
#: settings that are not trial settings): part of every stored result's key (batch, dataset,
#: label, scene), so ``--resume`` re-runs what an older model judged.  2: slide joints light for
#: the largest slide servo's force.
TRIAL_MODEL_VERSION = 2


#: Trial outcomes, in the order they are decided.
OUTCOMES = ("unreachable", "collision_at_start", "unstable", "missed", "dropped", "slipped", "success")
#: ``GraspTrialCfg.shake_mode`` values
SHAKE_MODES = ("world_x", "grasp")
#: ``GraspTrialCfg.support`` values
SUPPORTS = ("floor", "free")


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
    multiccd: bool = True
    """MuJoCo's multi-point convex collision (several contact points per mesh-mesh pair, e.g. a
    flat pad on a flat face) instead of one point per pair (``mjDSBL_MULTICCD`` when off).  Off
    is 6-29 % faster per trial but keeps only 79-92 % of the reference's labels on the shipped
    grippers (``bench_trials.py --variant multiccd=False``): a pad held at one point pivots."""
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
    """Fingers close with the full force for at least this long; 0.4 s covers 4 cm at the
    Franka's 0.1 m/s pace.  A close that has not settled by then (the jaws still travelling
    from a wide opening: a grasp from another planner given at the gripper's full opening)
    goes on until the jaws have settled on the object (:attr:`close_early_exit`'s test) or
    closed fully, at most the time the jaws need from the trial's opening to closed at the
    gripper's speed plus :attr:`close_settle_duration`: never a fixed time a wide opening
    cannot finish in."""
    close_settle_duration: float = 0.2
    """s past the jaws' full travel time (opening / speed) that a close may take to settle."""
    support: str = "floor"
    """``"floor"``: the object rests on a floor at z = 0 (``evaluate``'s default: a table-top
    pick, where grasps from below are infeasible).  ``"free"``: no floor; the object floats where
    its pose puts it, weightless (its weight carried at its centre of mass: MuJoCo's gravity
    compensation) but free to be pushed by the fingers, until they have closed, then under
    gravity for the lift, hold and shake: the way ACRONYM-style simulators judge grasps from
    every direction (``label``'s and ``dataset --support free``'s).  A weld would hold it as
    firmly as the contacts, so a light object yields and a heavy one does not: a coupled pair
    of jaws that touches an off-centre object with one jaw first closes on a light one and
    stops on a heavy one."""
    lift_height: float = 0.10
    lift_duration: float = 0.5
    """Smooth (cosine) lift of ``lift_height`` along world +z."""
    hold_duration: float = 0.4
    """Hold at the top: objects that are slipping out fall during this."""
    shake: bool = False
    """Off by default: close-lift-hold already separates holding from slipping grasps; turn it
    on for a stricter test (``shake_mode`` says which shake; :meth:`dataset` turns it on)."""
    shake_mode: str = "world_x"
    """``"world_x"``: the original sideways shake (``shake_amplitude``/``_frequency``/``_duration``,
    the target set once per chunk), kept so existing settings give the same outcomes.
    ``"grasp"``: the dataset shake, in the grasp's own frame (ACRONYM shakes along the approach
    and about the closing axis): linear along the approach axis (grasp z) and angular about the
    closing axis (grasp x, through the pad middle), each a sine under a smooth envelope
    (``shake_linear_*``, ``shake_angular_*``, ``shake_angular_delay``), then
    ``shake_settle_duration`` at rest.  A world-x shake loads a top grasp across its pads but a
    side grasp along its fingers; the grasp-frame shake gives every grasp the same two loads
    whatever its direction: a pull along the fingers (the pads' sliding friction against the
    object's inertia and weight) and a twist about the pad normal (their torsional friction,
    the way grasps far from the centre of mass fail)."""
    shake_amplitude: float = 0.02
    """``"world_x"`` shake: sideways (world x) amplitude (m): a brisk hand-over motion."""
    shake_frequency: float = 2.0
    """``"world_x"`` shake: Hz; with the amplitude, about 3 m/s^2 peak acceleration."""
    shake_duration: float = 0.5
    """``"world_x"`` shake: s (one cycle at 2 Hz)."""
    shake_linear_amplitude: float = 0.01
    """``"grasp"`` shake along the approach axis: peak displacement (m).  At 4 Hz the peak
    acceleration is A (2 pi f)^2 = 6.3 m/s^2 (0.64 g on top of gravity for a top grasp) and the
    peak speed 0.25 m/s: a fast robot hand-over.  Measured on a 1 kg box held from above
    (box.obj, 0.8 friction, finger force varied), full protocol: grasps whose friction can
    carry 1.1-1.5 x the weight survive close, lift and hold but slide 2-10 cm in the shake
    (``slipped``/``dropped``); 1.6-2 x slide 3-10 mm (below ``max_drift_position``); 2.3 x or
    more move < 2 mm."""
    shake_linear_frequency: float = 4.0
    """Hz: far below the stiff mount servos' bandwidth, so the hand follows the commanded motion
    (measured peak hand acceleration 8 m/s^2 for the commanded 6.3), and 2 cycles take 0.5 s."""
    shake_linear_duration: float = 0.5
    """s: 2 cycles at 4 Hz; the envelope ramps up over the first half cycle and down over the
    last (raised cosine: no velocity step at either end), one full-amplitude cycle in between."""
    shake_angular_amplitude: float = 0.1
    """``"grasp"`` shake about the closing axis: peak rotation (rad, 5.7 deg).  At 4 Hz the
    peak angular acceleration is 63 rad/s^2 and the peak rate 2.5 rad/s (a wrist flick; 3 to
    6 m/s^2 at 5-10 cm from the axis): the pads hold the object's inertia and its swinging
    weight about the pad normal with torsional friction only, so a grasp far from the centre of
    mass turns in the hand where a centred one does not."""
    shake_angular_frequency: float = 4.0
    """Hz, as the linear shake."""
    shake_angular_duration: float = 0.5
    """s: 2 cycles at 4 Hz, same envelope as the linear shake."""
    shake_angular_delay: float | None = 0.0
    """s from the start of the linear shake to the start of the angular one: 0, both at once
    (the two loads combine, as in a real hand-over, in half the simulated time: one after the
    other adds 250 steps to a fast dataset trial's ~630); None, after the linear one ends (one
    load at a time)."""
    shake_settle_duration: float = 0.1
    """s at rest after the shake (both modes) before the final measurements: an object that
    was loosened keeps moving and is caught by the drift thresholds."""
    # --- speed settings: :meth:`dataset` changes these (defaults: the original trial) ---
    chunk_steps: int = 10
    """Physics steps per chunk: between checks (stability, early exits) and recorded frames,
    and between control updates unless ``control_every_step``; 10 (20 ms at 2 ms) by default.
    Phase durations are rounded to whole chunks."""
    control_every_step: bool = False
    """Set the close-ramp and shake targets every physics step instead of once per chunk (the
    lift's are set every step always: see ``TrialRunner._lift_and_hold``).  Off by default (the
    original trial).  A target that jumps once per 20 ms chunk moves the
    stiff mount servo in steps: in the 4 Hz, 1 cm grasp shake (6.3 m/s^2 commanded) the hand
    then peaks at 38 m/s^2 (Franka) and 55 m/s^2 (Robotiq 2F-85) instead of 8, and 8 % of the
    success labels of the dataset grasps in ``benchmarks/bench_trials.py`` change (36 % of the
    marginal ones).  Costs ~2 us of Python per step.  :meth:`dataset` turns it on (the
    reference protocol too)."""
    close_early_exit: bool = False
    """End the close once it has settled: both fingers touch the object, every finger servo
    pushes at its force limit (the grip force is the final one), and jaws and object move slower
    than ``close_stall_speed``.  The rest of ``close_duration`` only holds a settled grip (the
    servo target ramps on, the force stays saturated).  Off by default."""
    close_stall_speed: float = 0.005
    """m/s: jaws and object moving slower than this have stopped (a closing Franka finger
    moves at 0.05 m/s; a squeezed object vibrates at < 1 mm/s); the object's rotation counts
    as stopped below this speed at 5 cm from its centre (0.1 rad/s: a squeezed box creeps at
    0.05 rad/s for a while, less than 0.5 deg over the rest of the close)."""
    drop_early_exit: bool = False
    """End lift, hold or shake as soon as the object has left the hand: for two chunk checks in
    a row (40 ms with 10-step chunks; one check also ends trials whose object bounces back
    between the fingers) no gripper link touches it, and it has moved more than
    ``max_drift_position`` relative to the gripper.  It cannot come back into the hand: the
    full trial would end ``dropped`` (it falls to the floor) or, where it lands against a
    finger, ``slipped``.  The result says ``dropped``, with the measurements of that moment.
    Off by default (every trial runs all its phases)."""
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
    """Any generalised velocity above this (m/s or rad/s) means the simulation blew up; the
    object's spin has its own limit, ``max_spin``."""
    max_spin: float = 1000.0
    """The object's angular speed (rad/s) above which the simulation blew up.  A small round
    object squeezed out between the fingertips really spins at 50-65 rad/s (a 3 cm cylinder
    leaving at 1.5 m/s surface speed: measured on dataset grasps of cylinder.obj caught 3 cm
    short of their depth), which a 50 rad/s limit called ``unstable``; a diverging simulation
    passes 1000 within a few steps (and MuJoCo's bad-state warnings catch it first)."""

    @classmethod
    def dataset(cls, fast: bool = True, **overrides) -> "GraspTrialCfg":
        """The trial a grasp dataset labels with: the grasp-frame shake on
        (:data:`DATASET_PROTOCOL`) and, with ``fast``, the speed settings of :data:`DATASET_FAST`
        (``fast=False``: the same protocol with the original 2 ms / 10-step settings and full
        phases, the reference the fast one is measured against in
        ``benchmarks/bench_trials.py``).  ``overrides`` set any other field."""
        return cls(**{**DATASET_PROTOCOL, **(DATASET_FAST if fast else {}), **overrides})

    def __post_init__(self):
        check_positive(self, "timestep", "impratio", "friction", "floor_friction", "object_density",
                       "close_duration", "lift_height", "lift_duration", "max_speed",
                       "lift_fraction", "max_drift_position", "max_drift_angle", "max_spin")
        check_positive(self, "pregrasp_distance", "hold_duration", "shake_amplitude", "shake_frequency",
                       "shake_duration", "penetration_tolerance", "torsional_friction", "shake_linear_amplitude",
                       "shake_linear_frequency", "shake_linear_duration", "shake_angular_amplitude",
                       "shake_angular_frequency", "shake_angular_duration", "shake_settle_duration",
                       "close_settle_duration", allow_zero=True)
        check_positive(self, "close_stall_speed")
        check_int(self, "noslip_iterations", minimum=0)
        check_int(self, "approach_checks", minimum=1)
        check_int(self, "chunk_steps", minimum=1)
        if self.support not in SUPPORTS:
            raise ConfigError(f"GraspTrialCfg.support must be one of {SUPPORTS}, got {self.support!r}")
        if self.shake_mode not in SHAKE_MODES:
            raise ConfigError(f"GraspTrialCfg.shake_mode must be one of {SHAKE_MODES}, got {self.shake_mode!r}")
        for name in ("shake", "control_every_step", "close_early_exit", "drop_early_exit"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"GraspTrialCfg.{name} must be True or False, got {getattr(self, name)!r}")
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
        if self.shake_angular_delay is not None:
            check_positive(self, "shake_angular_delay", allow_zero=True)


#: What :meth:`GraspTrialCfg.dataset` sets in every dataset trial (the protocol).
DATASET_PROTOCOL = {
    "shake": True,  # a dataset label must survive more than a lift: the grasp-frame shake
    "shake_mode": "grasp",
    "control_every_step": True,  # smooth lift and shake (no per-chunk kicks), reference too
}

#: What ``GraspTrialCfg.dataset(fast=True)`` changes on top of :data:`DATASET_PROTOCOL`, each
#: for speed.  Measured by ``benchmarks/bench_trials.py --ablation`` on 339 generated grasps
#: (7 objects, Franka Hand and Robotiq 2F-85, 4 approaches), as a dataset runs them / with 1 kg
#: objects and 15 N per pad (half of them fail): the share of success labels equal to the
#: reference's (``dataset(fast=False)``) with the setting alone.
DATASET_FAST = {
    # a settled close ends after 0.26 s on average instead of 0.4 s (the Franka squeezes fully
    # 7 mm after contact, at 0.05 m/s per finger): 100 % / 99.7 %
    "close_early_exit": True,
    # a failed trial stops once its object is gone: 100 % / 100 %
    "drop_early_exit": True,
    # 10 cm in 0.3 s: peak 5.5 m/s^2 (0.5 s: 2.0), still below the shake's 6.3: 99.7 % / 98.5 %
    "lift_duration": 0.3,
    # the shake and settle that follow (0.6 s) catch what slips slowly: 99.4 % / 99.7 %
    "hold_duration": 0.1,
}
# Left out, measured per shipped gripper with ``bench_trials.py --variant multiccd=False``: one
# contact point per mesh pair (multiccd off): x0.71-0.94 trial time, but 79.3-91.8 % success
# agreement with the reference as a dataset runs the grasps (parallel_jaw 79 %, franka 90 %).
# Left out, same measurement: no noslip passes (98.2 % / 98.8 % alone on the generator's grasps,
# and 17 % faster, but a dataset moves half its grasps back to the fingertips, and there the
# reference holds them 1-2 mm firm where without noslip they slide out: 92.8 % on 180 such grasps
# of mug, bottle and cylinder with both grippers; 1, 2, 3 passes: 97.2 %, 99.4 %, 100 %; the
# fast preset keeps the reference's 5), 2.5 ms steps (99.4 % / 97.1 % alone, 98.2 % / 95.3 % with the
# settings above, and hardly faster: 20 % fewer steps that cost 20 % more), 4 ms steps (contacts
# soften to 8 ms, scene.py keeps them >= 2 x timestep: 85 % / 72 %), 20-step chunks (phases round
# to 40 ms: 100 % / 98.2 %).  All of DATASET_FAST together: see README (bench_trials.py).
