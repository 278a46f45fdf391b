"""``scene.rrd``: one scene for the Rerun viewer (static: nothing moves).

Entities: ``/world/table`` (a box mesh), ``/world/objects/<k>`` (the settled meshes),
``/world/grasps/<outcome>`` (each grasp as a gripper outline: palm, two fingers at its opening,
coloured by outcome), ``/world/cameras/<c>`` (its pose, a pinhole with K and the image size, and
below it ``rgb``, ``depth`` (metres) and ``segmentation`` (object index + 1; 0 table/background,
with an annotation context naming each object)).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["log_scene", "grasp_outlines"]


def grasp_outlines(G: np.ndarray, W: np.ndarray, finger: float = 0.045, palm: float = 0.06) -> np.ndarray:
    """``(N, 6, 3)`` world polylines of grasps ``G (N, 4, 4)`` at openings ``W``: a fingertip, up
    its finger to the palm, across, down the other finger, and the palm's stem back along -z."""
    G = np.asarray(G, np.float64).reshape(-1, 4, 4)
    if not len(G):
        return np.zeros((0, 6, 3))
    h = 0.5 * np.asarray(W, np.float64)[:, None]
    o, x, z = G[:, :3, 3], G[:, :3, 0], G[:, :3, 2]
    back = o - finger * z
    pts = [o + h * x, back + h * x, back - h * x, o - h * x]
    line = np.stack(pts, axis=1)
    stem = np.stack([back, back - (palm - finger) * z], axis=1)
    return np.concatenate([line, stem], axis=1)


def log_scene(path: Path, record: dict, objects, views: list, arrays: dict, gripper, table_height: float) -> Path:
    """Write ``path`` for one scene (atomically: complete or absent)."""
    import rerun as rr
    import trimesh

    from sim_eval.records.rerun_log import OUTCOME_COLOURS, atomic_recording, new_recording_id

    with atomic_recording(Path(path), "graspkit", new_recording_id("scene", f"scene_{record['scene']}")) as rec:
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        w, d = record["table_size"]
        box = trimesh.creation.box(extents=[w, d, 0.05])
        rec.log("/world/table", rr.Mesh3D(vertex_positions=np.asarray(box.vertices) + [0, 0, table_height - 0.025],
                                          triangle_indices=np.asarray(box.faces), albedo_factor=[0.55, 0.42, 0.3, 1.0]),
                static=True)
        for k, ob in enumerate(objects):
            rec.log(f"/world/objects/{k}", rr.Mesh3D(vertex_positions=ob.world_vertices() + [0, 0, table_height],
                                                     triangle_indices=ob.faces, albedo_factor=[0.8, 0.8, 0.85, 1.0]),
                    static=True)
        outcome = np.asarray(arrays["outcome"])
        lines = grasp_outlines(arrays["grasp_frames"], arrays["open_length"], gripper.collision_cfg().finger_length)
        for name in sorted(set(outcome.tolist())):
            sel = outcome == name
            rec.log(f"/world/grasps/{name}", rr.LineStrips3D(lines[sel], colors=OUTCOME_COLOURS.get(name, (200, 200, 200)),
                                                            radii=0.0006), static=True)
        labels = [rr.AnnotationInfo(id=0, label="table / background", color=(60, 60, 60))]
        labels += [rr.AnnotationInfo(id=k + 1, label=ob.name) for k, ob in enumerate(objects)]
        rec.log("/world/cameras", rr.AnnotationContext(labels), static=True)
        for c, v in enumerate(views):
            base = f"/world/cameras/{c}"
            T = np.asarray(v["camera_pose"])
            rec.log(base, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
            H, W = v["depth"].shape
            rec.log(base, rr.Pinhole(image_from_camera=v["K"], resolution=[W, H], camera_xyz=rr.ViewCoordinates.RDF),
                    static=True)
            rec.log(f"{base}/rgb", rr.Image(v["rgb"]), static=True)
            rec.log(f"{base}/depth", rr.DepthImage(v["depth"], meter=1.0), static=True)
            rec.log(f"{base}/segmentation", rr.SegmentationImage((v["segmentation"] + 1).astype(np.uint16)), static=True)
    return Path(path)
