"""Rerun logging of one object's run: a thin layer over the pipeline's results (no math).

One ``.rrd`` per object with a default blueprint: a 3D view of ``/world`` (object mesh, its
convex hulls, the antipodal pairs as segments, the ranked grasps as box-model markers coloured
by rank and by outcome, and every trial replayed on the ``sim_time`` timeline: object and
gripper poses, the object mesh moving), time series of finger opening, lift and drift, and a
text log of contact events and outcomes.  Trials follow each other on ``sim_time``.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["log_object_run", "OUTCOME_COLOURS"]

OUTCOME_COLOURS = {
    "success": (40, 180, 60), "slipped": (240, 160, 30), "dropped": (220, 50, 40),
    "missed": (150, 150, 150), "collision_at_start": (150, 60, 200), "unstable": (20, 20, 20),
}
TRIAL_GAP = 0.5  # s of sim_time between two trials on the timeline
MAX_PAIRS = 4000  # segments logged (a random subset of larger sets)


def _rank_colours(n: int) -> np.ndarray:
    """Best (rank 0) blue to worst yellow."""
    t = np.linspace(0.0, 1.0, max(n, 1))[:, None]
    return (np.array([[30, 90, 230]]) * (1 - t) + np.array([[250, 210, 40]]) * t).astype(np.uint8)


def _boxes(poses: np.ndarray, widths: np.ndarray, cfg):
    """World centres (B*3, 3), half sizes (B*3, 3), quaternions xyzw (B*3, 4) of the box model."""
    import torch
    from scipy.spatial.transform import Rotation

    from graspkit.visualize import box_model_corners

    centres, half = box_model_corners(torch.as_tensor(poses, dtype=torch.float64),
                                      torch.as_tensor(widths, dtype=torch.float64), cfg)
    quats = np.repeat(Rotation.from_matrix(poses[:, :3, :3]).as_quat(), 3, axis=0)
    return centres.reshape(-1, 3), np.tile(half, (len(poses), 1)), quats


def log_object_run(path: str | Path, record: dict, extras: dict, application_id: str = "graspkit") -> Path:
    """Write ``path`` (.rrd) for one object's run from ``run_object``'s record and extras."""
    import rerun as rr
    import rerun.blueprint as rrb
    from scipy.spatial.transform import Rotation

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    rec = rr.RecordingStream(application_id, recording_id=f"{record['object']}")
    rec.save(str(tmp))
    blueprint = rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="scene"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/plots", name="opening, lift, drift"),
                rrb.TextLogView(origin="/log", name="events"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )
    rec.send_blueprint(blueprint)

    T = np.asarray(extras["object_pose"], dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    V, F = np.asarray(extras["vertices"]), np.asarray(extras["triangles"])
    rec.log("/world/object/mesh", rr.Mesh3D(vertex_positions=V @ R.T + t, triangle_indices=F,
                                              albedo_factor=[0.8, 0.8, 0.85, 1.0]), static=True)
    for i, (hv, hf) in enumerate(extras["hulls"]):
        rec.log(f"/world/object/hulls/{i}", rr.Mesh3D(vertex_positions=np.asarray(hv) @ R.T + t, triangle_indices=hf,
                                                     albedo_factor=[0.3, 0.6, 0.9, 0.35]), static=True)
    pairs = np.asarray(extras["pairs"], dtype=np.float64)
    if len(pairs) > MAX_PAIRS:
        pairs = pairs[np.random.default_rng(0).choice(len(pairs), MAX_PAIRS, replace=False)]
    if len(pairs):
        rec.log("/world/pairs", rr.LineStrips3D(pairs @ R.T + t, colors=[255, 120, 0], radii=0.0004), static=True)

    results = extras["results"]
    trials = record["trials"]
    cfg = extras["gripper"].collision_cfg()
    if trials:
        P = np.array([tr["pose"] for tr in trials])
        W = np.array([tr["open_length"] for tr in trials])
        centres, half, quats = _boxes(P, W, cfg)
        rank_col = np.repeat(_rank_colours(len(trials)), 3, axis=0)
        out_col = np.repeat(np.array([OUTCOME_COLOURS[tr["outcome"]] for tr in trials], np.uint8), 3, axis=0)
        labels = [f"#{tr['rank']} {tr['outcome']}" for tr in trials for _ in range(3)]
        rec.log("/world/grasps/by_rank", rr.Boxes3D(centers=centres, half_sizes=half, quaternions=quats,
                                                    colors=rank_col, labels=labels), static=True)
        rec.log("/world/grasps/by_outcome", rr.Boxes3D(centers=centres, half_sizes=half, quaternions=quats,
                                                       colors=out_col, labels=labels), static=True)

    # every trial replayed on sim_time, one after the other
    offset = 0.0
    for i, (tr, res) in enumerate(zip(trials, results)):
        traj = res.trajectory
        base = f"/world/trials/{i}"
        rec.set_time("sim_time", duration=offset)
        rec.log("/log", rr.TextLog(f"trial {i} (rank {tr['rank']}, cost {tr['cost']:.3f}) starts", level="INFO"))
        if traj is None or len(traj["t"]) == 0:
            rec.log("/log", rr.TextLog(f"trial {i}: {tr['outcome']} before any motion ({tr['detail']})",
                                       level="WARN" if not tr["success"] else "INFO"))
            offset += TRIAL_GAP
            continue
        rec.log(f"{base}/object/mesh", rr.Mesh3D(vertex_positions=V, triangle_indices=F,
                                                 albedo_factor=[0.9, 0.5, 0.3, 1.0]), static=True)
        hc, hh, _ = _boxes(np.eye(4)[None], np.array([tr["open_length"]]), cfg)
        obj, grip = traj["object"], traj["gripper"]  # (n, 7): position, quaternion w x y z
        n = len(traj["t"])
        times = offset + np.asarray(traj["t"], dtype=np.float64)
        index = [rr.TimeColumn("sim_time", duration=times)]
        # whole trajectories as columns: one call per entity instead of one per frame
        rec.send_columns(f"{base}/object", indexes=index,
                         columns=rr.Transform3D.columns(translation=obj[:, :3], quaternion=obj[:, [4, 5, 6, 3]]))
        rec.send_columns(f"{base}/gripper", indexes=index,
                         columns=rr.Transform3D.columns(translation=grip[:, :3], quaternion=grip[:, [4, 5, 6, 3]]))
        width = np.asarray(traj["opening"], dtype=np.float64)
        centres = np.repeat(hc[None], n, axis=0)  # (n, 3 boxes, 3)
        centres[:, 0, 0] = -(width / 2 + cfg.x_thickness / 2)
        centres[:, 1, 0] = width / 2 + cfg.x_thickness / 2
        rec.log(f"{base}/gripper/boxes", rr.Boxes3D(centers=hc, half_sizes=hh, colors=OUTCOME_COLOURS[tr["outcome"]]),
                static=True)
        rec.send_columns(f"{base}/gripper/boxes", indexes=index,
                         columns=rr.Boxes3D.columns(centers=centres.reshape(-1, 3)).partition([3] * n))
        Rg = Rotation.from_quat(grip[:, [4, 5, 6, 3]]).as_matrix()
        rel = np.einsum("nji,nj->ni", Rg, obj[:, :3] - grip[:, :3])  # object in the gripper frame
        rec.send_columns(f"/plots/trial_{i}/opening", indexes=index, columns=rr.Scalars.columns(scalars=width))
        rec.send_columns(f"/plots/trial_{i}/lift", indexes=index, columns=rr.Scalars.columns(scalars=obj[:, 2] - obj[0, 2]))
        rec.send_columns(f"/plots/trial_{i}/drift", indexes=index,
                         columns=rr.Scalars.columns(scalars=np.linalg.norm(rel - rel[0], axis=1)))
        fingers = np.asarray(traj["fingers"], dtype=np.int64)
        changes = np.nonzero(np.diff(np.concatenate([[-1], fingers])))[0]
        for k in changes:  # contact events only (a handful per trial)
            rec.set_time("sim_time", duration=float(times[k]))
            f = int(fingers[k])
            touching = [name for bit, name in ((1, "finger 0"), (2, "finger 1")) if f & bit]
            rec.log("/log", rr.TextLog(f"trial {i}: contact " + (", ".join(touching) if touching else "none"), level="DEBUG"))
        end = offset + float(traj["t"][-1])
        rec.set_time("sim_time", duration=end)
        rec.log("/log", rr.TextLog(f"trial {i}: {tr['outcome']} (lift {tr['lift_height'] * 100:.1f} cm, drift "
                                   f"{tr['drift_position'] * 1000:.1f} mm) {tr['detail']}",
                                   level="INFO" if tr["success"] else "WARN"))
        rec.log(f"{base}/object", rr.Clear(recursive=True))
        rec.log(f"{base}/gripper", rr.Clear(recursive=True))
        offset = end + TRIAL_GAP
    rec.flush()
    rec.disconnect()
    tmp.replace(path)
    return path
