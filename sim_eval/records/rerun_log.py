"""Rerun recording of one object's run: a thin layer over the pipeline's arrays (math in
:mod:`sim_eval.physics.replay`).

One ``.rrd`` per object, one explicit :class:`rerun.RecordingStream` (no global state), a
recording id unique per run, and a default blueprint.  Entities:

* static (never change): ``/world/object`` (hulls, and the mesh at rest, hidden by default: the
  simulated object starts there), ``/world/pairs``, one entity per tried grasp:
  ``/world/grasps/by_outcome/<rank>`` and ``/world/grasps/by_rank/<rank>`` (box model, hidden by
  default), and the shape of every moving part below;
* temporal only (on ``sim_time`` and ``trial``), one simulated scene replayed trial after trial:
  ``/world/sim/hand/<link>`` (the gripper's URDF visual meshes posed by MuJoCo),
  ``/world/sim/collision/<link>`` (MuJoCo's collision geoms, hidden by default),
  ``/world/sim/flange/box_model`` (finger boxes at the simulated opening), ``/world/sim/object``,
  ``/world/sim/contacts`` (robot-object contact points, and ``.../force`` the normal force on the
  object as arrows, :data:`FORCE_SCALE` m per N), ``/world/sim/target`` (the grasp being tried),
  ``/trial_info`` (the trial's numbers), ``/log`` (phases, contact events, outcomes);
* plots on ``sim_time``: ``/plots/{opening,lift,drift,normal_force}/trial_<k>`` (m, m, m, N).

Timelines: ``sim_time`` plays the trials one after the other (trial k starts at its approach,
``TRIAL_GAP`` s after the end of trial k-1); ``trial`` is the trial's index: selecting k on it
shows trial k's final state.
"""
from __future__ import annotations

import contextlib
import logging
import os
import uuid
from pathlib import Path

import numpy as np

from sim_eval.physics import replay
from sim_eval.physics.trial import PHASES

log = logging.getLogger(__name__)

__all__ = ["log_object_run", "new_recording_id", "log_gripper_parts", "box_model_arrays", "entity_name",
           "OUTCOME_COLOURS", "FORCE_SCALE", "TRIAL_GAP"]

OUTCOME_COLOURS = {
    "success": (40, 180, 60), "slipped": (240, 160, 30), "dropped": (220, 50, 40),
    "missed": (150, 150, 150), "collision_at_start": (150, 60, 200), "unstable": (20, 20, 20),
    "unreachable": (90, 170, 220),
}
FINGER_COLOURS = np.array([[230, 40, 40], [40, 90, 230], [250, 200, 0]], np.uint8)  # finger 0, 1, other link
TRIAL_GAP = 0.5  # s of sim_time between two trials
MAX_PAIRS = 4000  # segments logged (a random subset of larger sets)
FORCE_SCALE = 0.001  # m of arrow per N of normal force


def new_recording_id(kind: str, name: str) -> str:
    """A recording id unique to this run: ``graspkit/<kind>/<name>/<random hex>``."""
    return f"graspkit/{kind}/{name}/{uuid.uuid4().hex[:16]}"


def _rank_colours(n: int) -> np.ndarray:
    """Best (rank 0) blue to worst yellow, ``(n, 3)`` uint8."""
    t = np.linspace(0.0, 1.0, max(n, 1))[:, None]
    return (np.array([[30, 90, 230]]) * (1 - t) + np.array([[250, 210, 40]]) * t).astype(np.uint8)


def entity_name(name: str) -> str:
    """``name`` as one entity-path part (escaped)."""
    import rerun as rr

    return rr.escape_entity_path_part(str(name))


def _blueprint():
    import rerun.blueprint as rrb

    hidden = rrb.EntityBehavior(visible=False)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="scene",
                              overrides={"/world/sim/collision": hidden, "/world/grasps/by_rank": hidden,
                                         "/world/object/mesh": hidden}),
            rrb.Vertical(
                rrb.Tabs(*(rrb.TimeSeriesView(origin=f"/plots/{k}", name=k.replace("_", " "))
                           for k in ("lift", "opening", "drift", "normal_force"))),
                rrb.TextDocumentView(origin="/trial_info", name="trial"),
                rrb.TextLogView(origin="/log", name="events"),
                row_shares=[3, 1, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )


def log_gripper_parts(rec, base: str, parts: dict) -> None:
    """Static meshes ``base/<link>/part_<j>`` of ``parts`` (link name -> list of
    :class:`replay.Part`), in the frame of their link entity ``base/<link>``."""
    import rerun as rr

    for link, items in parts.items():
        for j, p in enumerate(items):
            c = np.asarray(p.colors)
            kw = {"vertex_colors": c} if c.ndim == 2 else {"albedo_factor": c}
            rec.log(f"{base}/{entity_name(link)}/part_{j}",
                    rr.Mesh3D(vertex_positions=p.vertices, triangle_indices=p.triangles, **kw), static=True)


def _log_scene(rec, extras: dict) -> None:
    import rerun as rr

    T = np.asarray(extras["object_pose"], dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    V, F = np.asarray(extras["vertices"]), np.asarray(extras["triangles"])
    rec.log("/world/object/mesh", rr.Mesh3D(vertex_positions=V @ R.T + t, triangle_indices=F,
                                              albedo_factor=[0.8, 0.8, 0.85, 0.6]), static=True)
    for i, (hv, hf) in enumerate(extras["hulls"]):
        rec.log(f"/world/object/hulls/{i}", rr.Mesh3D(vertex_positions=np.asarray(hv) @ R.T + t, triangle_indices=hf,
                                                     albedo_factor=[0.3, 0.6, 0.9, 0.35]), static=True)
    for k, (hulls, P) in enumerate(extras.get("obstacles", ())):  # static obstacles (world frame)
        Ro, to = np.asarray(P, np.float64)[:3, :3], np.asarray(P, np.float64)[:3, 3]
        for i, (hv, hf) in enumerate(hulls):
            rec.log(f"/world/obstacles/{k}/{i}", rr.Mesh3D(vertex_positions=np.asarray(hv) @ Ro.T + to, triangle_indices=hf,
                                                          albedo_factor=[0.55, 0.45, 0.35, 0.8]), static=True)
    pairs = np.asarray(extras["pairs"], dtype=np.float64)
    if len(pairs) > MAX_PAIRS:
        pairs = pairs[np.random.default_rng(0).choice(len(pairs), MAX_PAIRS, replace=False)]
    if len(pairs):
        rec.log("/world/pairs", rr.LineStrips3D(pairs @ R.T + t, colors=[255, 120, 0], radii=0.0004), static=True)


def box_model_arrays(poses: np.ndarray, widths: np.ndarray, cfg):
    """World centres ``(B, 3, 3)``, half sizes ``(3, 3)`` and quaternions xyzw ``(B, 4)``."""
    import torch
    from scipy.spatial.transform import Rotation

    from graspkit.visualize import box_model_corners

    centres, half = box_model_corners(torch.as_tensor(poses, dtype=torch.float64),
                                      torch.as_tensor(widths, dtype=torch.float64), cfg)
    return centres, half, Rotation.from_matrix(poses[:, :3, :3]).as_quat()


def _log_grasps(rec, trials: list[dict], cfg) -> None:
    import rerun as rr

    if not trials:
        return
    P = np.array([tr["pose"] for tr in trials], dtype=np.float64)
    W = np.array([tr["open_length"] for tr in trials], dtype=np.float64)
    centres, half, quats = box_model_arrays(P, W, cfg)
    rank_col = _rank_colours(len(trials))
    for i, tr in enumerate(trials):
        label = f"#{tr['rank']} {tr['outcome']}"
        for group, colour in (("by_outcome", OUTCOME_COLOURS[tr["outcome"]]), ("by_rank", rank_col[i])):
            rec.log(f"/world/grasps/{group}/{tr['rank']:03d}",
                    rr.Boxes3D(centers=centres[i], half_sizes=half, quaternions=np.repeat(quats[i:i + 1], 3, axis=0),
                               colors=colour, labels=[label, "", ""]), static=True)


def _trial_text(k: int, tr: dict) -> str:
    return (f"### trial {k}: rank {tr['rank']}, **{tr['outcome']}**\n\n"
            f"| cost | open length | lift | drift | drift angle | contacts (finger 0, 1) | sim time |\n"
            f"|---:|---:|---:|---:|---:|---|---:|\n"
            f"| {tr['cost']:.3f} | {tr['open_length'] * 1000:.1f} mm | {tr['lift_height'] * 100:.1f} cm "
            f"| {tr['drift_position'] * 1000:.1f} mm | {np.degrees(tr['drift_angle']):.1f} deg "
            f"| {tr['left_contact']}, {tr['right_contact']} | {tr['sim_time']:.2f} s |\n\n{tr['detail']}"
            + _arm_text(tr))


def _arm_text(tr: dict) -> str:
    """The arm's part of a trial's text (``evaluate --robot``): generator rank, reachability cost, joints."""
    if "generator_rank" not in tr:
        return ""
    rc = tr.get("reach_cost")
    q = tr.get("arm_joints") or []
    joints = ", ".join("-" if v is None else f"{v:.3f}" for v in q)
    return (f"\n\nthe arm: generator rank {tr['generator_rank']} (cost {tr['generator_cost']:.3f}), reachability cost "
            f"{'-' if rc is None else f'{rc:.3f}'}; joints at the grasp [{joints}] rad")


def _log_trial(rec, k: int, tr: dict, traj: dict, offset: float, cfg, geometry: replay.GripperGeometry) -> float:
    """Log trial ``k`` from ``offset`` s of sim_time on; returns the sim_time of its last frame."""
    import rerun as rr

    n = len(traj["t"])
    if n == 0:  # no physics and no approach ran (an arm's unreachable grasp): its text only
        rec.set_time("sim_time", duration=offset)
        rec.set_time("trial", sequence=k)
        rec.log("/trial_info", rr.TextDocument(_trial_text(k, tr), media_type=rr.MediaType.MARKDOWN))
        rec.log("/log", rr.TextLog(f"trial {k}: {tr['outcome']} {tr['detail']}", level="WARN"))
        return offset
    times = offset + (np.asarray(traj["t"], dtype=np.float64) - traj["t"][0])
    index = [rr.TimeColumn("sim_time", duration=times), rr.TimeColumn("trial", sequence=np.full(n, k))]
    plot_index = index[:1]
    colour = OUTCOME_COLOURS[tr["outcome"]]

    def at(i):
        rec.set_time("sim_time", duration=float(times[i]))
        rec.set_time("trial", sequence=k)

    at(0)
    rec.log("/log", rr.TextLog(f"trial {k} (rank {tr['rank']}, cost {tr['cost']:.3f}) starts", level="INFO"))
    rec.log("/trial_info", rr.TextDocument(_trial_text(k, tr), media_type=rr.MediaType.MARKDOWN))
    pose = np.asarray(tr["pose"], dtype=np.float64)
    c, half, q = box_model_arrays(pose[None], np.array([tr["open_length"]]), cfg)
    rec.log("/world/sim/target", rr.Boxes3D(centers=c[0], half_sizes=half, quaternions=np.repeat(q, 3, axis=0),
                                            colors=[*colour, 90], labels=[f"trial {k}: #{tr['rank']} {tr['outcome']}", "", ""]))

    # moving parts: transforms per frame, shapes static (logged once)
    obj, grip = np.asarray(traj["object"]), np.asarray(traj["gripper"])
    rec.send_columns("/world/sim/object", indexes=index,
                     columns=rr.Transform3D.columns(translation=obj[:, :3], quaternion=replay.xyzw(obj[:, 3:])))
    rec.send_columns("/world/sim/flange", indexes=index,
                     columns=rr.Transform3D.columns(translation=grip[:, :3], quaternion=replay.xyzw(grip[:, 3:])))
    links = np.asarray(traj["links"])
    names = [str(s) for s in traj["link_names"]]
    for j, name in enumerate(names):
        cols = rr.Transform3D.columns(translation=links[:, j, :3], quaternion=replay.xyzw(links[:, j, 3:]))
        for base, parts in (("/world/sim/hand", geometry.visuals), ("/world/sim/collision", geometry.collisions)):
            if name in parts:
                rec.send_columns(f"{base}/{entity_name(name)}", indexes=index, columns=cols)
    opening = np.asarray(traj["opening"], dtype=np.float64)
    centres, half = replay.finger_boxes(opening, cfg)
    rec.send_columns("/world/sim/flange/box_model", indexes=index,
                     columns=rr.Boxes3D.columns(centers=centres.reshape(-1, 3), half_sizes=np.tile(half, (n, 1)),
                                                colors=np.tile(np.array([colour], np.uint8), (3 * n, 1))).partition([3] * n))

    # contacts: ragged per frame
    counts = np.asarray(traj["contact_count"], dtype=np.int64)
    pos = np.asarray(traj["contact_pos"], dtype=np.float64).reshape(-1, 3)
    force = np.asarray(traj["contact_force"], dtype=np.float64).reshape(-1, 3)
    finger = np.asarray(traj["contact_finger"], dtype=np.int64)
    fcol = FINGER_COLOURS[np.where(finger < 0, 2, np.minimum(finger, 1))]
    rec.send_columns("/world/sim/contacts", indexes=index,
                     columns=rr.Points3D.columns(positions=pos, colors=fcol, radii=np.full(len(pos), 0.0015)).partition(counts))
    rec.send_columns("/world/sim/contacts/force", indexes=index,
                     columns=rr.Arrows3D.columns(origins=pos, vectors=force * FORCE_SCALE, colors=fcol).partition(counts))

    # plots
    normal = replay.per_frame_sum(counts, np.linalg.norm(force, axis=1))
    ref = replay.phase_end(traj["phase"], PHASES.index("close"))
    series = {"opening": opening, "lift": replay.lift(obj), "normal_force": normal}
    for key, values in series.items():
        rec.send_columns(f"/plots/{key}/trial_{k:03d}", indexes=plot_index, columns=rr.Scalars.columns(scalars=values))
    if ref is not None:
        drift = replay.drift_from(obj, grip, ref)[ref:]
        rec.send_columns(f"/plots/drift/trial_{k:03d}", indexes=[rr.TimeColumn("sim_time", duration=times[ref:])],
                         columns=rr.Scalars.columns(scalars=drift))
    for key in (*series, "drift"):
        rec.log(f"/plots/{key}/trial_{k:03d}", rr.SeriesLines(colors=colour, names=f"trial {k} (#{tr['rank']})"), static=True)

    # events: phases and finger contacts (a handful per trial)
    phase = np.asarray(traj["phase"], dtype=np.int64)
    for i in replay.change_indices(phase)[1:]:
        at(i)
        rec.log("/log", rr.TextLog(f"trial {k}: {PHASES[phase[i]]}", level="DEBUG"))
    fingers = np.asarray(traj["fingers"], dtype=np.int64)
    for i in replay.change_indices(fingers):
        if i == 0 and fingers[0] == 0:
            continue
        at(i)
        touching = [f"finger {b}" for b in (0, 1) if fingers[i] & (1 << b)]
        rec.log("/log", rr.TextLog(f"trial {k}: contact " + (", ".join(touching) or "none") +
                                   f" ({normal[i]:.1f} N)", level="DEBUG"))
    at(n - 1)
    rec.log("/log", rr.TextLog(f"trial {k}: {tr['outcome']} (lift {tr['lift_height'] * 100:.1f} cm, drift "
                               f"{tr['drift_position'] * 1000:.1f} mm) {tr['detail']}",
                               level="INFO" if tr["success"] else "WARN"))
    return float(times[-1])


@contextlib.contextmanager
def atomic_recording(path: Path, application_id: str, recording_id: str):
    """A :class:`rerun.RecordingStream` (no log-time timeline) saving to a temporary file that
    becomes ``path`` when the block ends without an error (removed otherwise)."""
    import rerun as rr

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    try:
        rec.set_log_time_enabled(False)
        rec.save(str(tmp))
        yield rec
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise


def log_object_run(path: str | Path, record: dict, extras: dict, application_id: str = "graspkit",
                   recording_id: str | None = None) -> Path:
    """Write ``path`` (.rrd) for one object's run from ``run_object``'s record and extras (run
    with ``record=True``).  ``recording_id`` None: a new unique id (:func:`new_recording_id`).
    The file appears complete or not at all (written beside it, then renamed)."""
    import rerun as rr

    from graspkit.errors import InputError

    results, trials = extras["results"], record["trials"]
    missing = [i for i, r in enumerate(results) if r.trajectory is None or "links" not in r.trajectory]
    if missing:
        raise InputError(f"{record['object']}: trials {missing} have no recorded trajectory; run the object with "
                         "ObjectJob(..., record=True) (graspkit evaluate --rerun) to log it")
    path = Path(path)
    # only sim_time and trial: a wall-clock timeline would show no motion
    with atomic_recording(path, application_id, recording_id or new_recording_id("object", record["object"])) as rec:
        rec.send_blueprint(_blueprint())
        gripper = extras["gripper"]
        cfg = gripper.collision_cfg()
        _log_scene(rec, extras)
        _log_grasps(rec, trials, cfg)
        if trials:
            names = [str(s) for s in results[0].trajectory["link_names"]]
            if record.get("robot"):  # the arm in the loop: every link of the robot, the arm's too
                geometry = replay.load_robot_geometry(record["robot"]["urdf"], names)
            else:
                geometry = replay.load_gripper_geometry(gripper, names)
            log_gripper_parts(rec, "/world/sim/hand", geometry.visuals)
            log_gripper_parts(rec, "/world/sim/collision", geometry.collisions)
            rec.log("/world/sim/object/mesh", rr.Mesh3D(vertex_positions=np.asarray(extras["vertices"]),
                                                        triangle_indices=np.asarray(extras["triangles"]),
                                                        albedo_factor=[0.9, 0.55, 0.3, 1.0]), static=True)
            offset = 0.0
            for k, (tr, res) in enumerate(zip(trials, results)):
                offset = _log_trial(rec, k, tr, res.trajectory, offset, cfg, geometry) + TRIAL_GAP
    return path
