"""``graspkit scene``: cluttered table-top scenes, grasps labelled among neighbours, cameras.

Each scene is one task of the batch scheduler (local processes or Ray, failure-isolated,
content-keyed ``--resume``): K objects drawn from the inputs (seeded; repeats only where fewer
are given) are placed in stable poses and settled on the table (:mod:`.place`), each object's
candidates are checked against the others and labelled with them present (:mod:`.grasps`), and
C cameras render depth, segmentation and RGB (:mod:`.cameras`).

Layout::

    DIR/scenes.json                   settings, inputs, per-scene status (and error), totals
    DIR/scenes_summary.md, .png       per scene: objects, grasps, held, outcomes; the first scene's picture
    DIR/meshes/<name>.obj             each input's mesh in metres (obj_paths resolve relative to DIR)
    DIR/scene_<k>/scene.json          table_height, table_size, objects (file, scale, pose 4x4 world, name), settling
    DIR/scene_<k>/grasps.h5           grasps/transforms (N, 4, 4 world, the gripper's file frame), object_index,
                                      qualities/flex/object_in_gripper, graspkit/outcome, neighbour_motion, ...
    DIR/scene_<k>/camera_<c>.npz      depth, K, camera_pose (OpenCV), segmentation, rgb
    DIR/scene_<k>/scene.rrd           with --rerun: the settled scene, cameras, grasps coloured by outcome
    DIR/scene_contacts/scene_<k>.npz  Contact-GraspNet's keys (see :mod:`.files`), successful grasps only
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from graspkit.config import configclass
from graspkit.errors import ConfigError, InputError

from sim_eval.scene.cameras import CameraCfg

log = logging.getLogger(__name__)

__all__ = ["SCENE_VERSION", "SceneCfg", "build_scenes", "scene_task", "draw_objects"]

SCENE_VERSION = 1


@configclass
class SceneCfg:
    """Settings of ``graspkit scene``; every default with its reason."""

    objects_per_scene: int = 4
    table_size: tuple = (0.8, 0.6)
    """Table top (x, y) in metres: room for 4-6 objects of 5-15 cm with their clearance."""
    table_height: float = 0.3
    """World z of the table top in scene.json, grasps.h5 and the cameras (Contact-GraspNet's
    renderer uses 0.3, so its file and ours share one world by default)."""
    cameras: int = 2
    grasps_per_object: int = 100
    """Trials per object: candidates covering directions and surface, half moved back along the
    approach (``depth_jitter``) so the labels hold negatives as well as positives."""
    n_directions: int = 24
    """Fibonacci approach directions over the sphere, those pointing up by more than
    ``max_upward`` left out (the palm would be under the table)."""
    max_upward: float = 0.7
    n_sample: int = 3000
    """Rays of the antipodal sampler per object."""
    depth_jitter: float = 0.75
    depth_jitter_fraction: float = 0.5
    clearance: float = 0.01
    """Placement: the gap (m) every object keeps from the others before settling."""
    settle_time: float = 4.0
    """s of simulation at most before a scene that is still moving is an error."""
    max_penetration: float = 0.002
    """m: a settled scene whose objects sink deeper into the table or each other is an error."""
    point_clouds: bool = False
    """Also store each camera's partial point cloud (world points and their object index) in its npz."""
    seed: int = 0
    camera: CameraCfg = None

    def __post_init__(self):
        if self.camera is None:
            self.camera = CameraCfg()
        for name in ("objects_per_scene", "grasps_per_object", "n_directions", "n_sample"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"SceneCfg.{name} must be an integer >= 1, got {v!r}")
        if isinstance(self.cameras, bool) or not isinstance(self.cameras, int) or self.cameras < 0:
            raise ConfigError(f"SceneCfg.cameras must be an integer >= 0, got {self.cameras!r}")
        ts = tuple(self.table_size)
        if len(ts) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in ts):
            raise ConfigError(f"SceneCfg.table_size must be two positive numbers (m), got {self.table_size!r}")
        self.table_size = (float(ts[0]), float(ts[1]))
        for name in ("clearance", "settle_time", "max_penetration", "depth_jitter"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"SceneCfg.{name} must be a number >= 0, got {v!r}")
        if not math.isfinite(self.table_height):
            raise ConfigError(f"SceneCfg.table_height must be finite, got {self.table_height!r}")
        if not 0.0 <= self.depth_jitter_fraction <= 1.0:
            raise ConfigError(f"SceneCfg.depth_jitter_fraction must be in [0, 1], got {self.depth_jitter_fraction}")
        if not -1.0 <= self.max_upward <= 1.0:
            raise ConfigError(f"SceneCfg.max_upward must be in [-1, 1], got {self.max_upward}")


def draw_objects(n_inputs: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """``k`` input indices: without repeats while the inputs last (every input once per
    ``n_inputs`` draws), in random order."""
    out = []
    while len(out) < k:
        out += rng.permutation(n_inputs).tolist()[: k - len(out)]
    return np.array(rng.permutation(out), int)


# --- one scene, in a worker -----------------------------------------------------------------

def _input_hulls(V: np.ndarray, F: np.ndarray, gcfg) -> list:
    """An input object's CoACD hulls with the gripper's decomposition settings (cached, as the
    generator's and the trial's)."""
    from graspkit.convex import ConvexCollisionChecker

    return ConvexCollisionChecker(V, F, gcfg.max_decomposition_hulls, max_hull_vertices=gcfg.max_hull_vertices,
                                  max_coacd_faces=gcfg.decomposition_max_faces).hulls


def _load_inputs(job: dict, picks: Sequence[int]) -> list:
    from graspkit.gripper import load_gripper
    from sim_eval.batch.pipeline import load_object
    from sim_eval.scene.place import PlacedObject, covering_hulls

    grip = load_gripper(job["gripper"])
    gcfg = grip.collision_cfg()
    cache: dict[int, tuple] = {}
    objects = []
    for i in picks:
        if i not in cache:
            inp = job["inputs"][i]
            v, f, _ = load_object(inp["path"], inp["scale"] if inp["scale"] is not None else 1.0)
            V, F = v.double().numpy(), f.numpy()
            hulls = _input_hulls(V, F, gcfg)
            hulls = covering_hulls(V, [(np.asarray(a, np.float64), np.asarray(b, np.int64)) for a, b in hulls])
            cache[i] = (V, F, hulls)
        V, F, hulls = cache[i]
        objects.append(PlacedObject(int(i), job["inputs"][i]["name"], V, F, hulls, np.eye(4)))
    return objects


def _scene_grasps(objects, grip, cfg: SceneCfg, trial_cfg, scene: int, timings: dict, workers: int) -> tuple[dict, list]:
    """Every object's candidates among the others and their labels: the grasps' arrays (world
    with the table at z = 0) and a per-object summary.  As in datasets, ``depth_jitter_fraction``
    of the candidates are moved back along their approach and an object with fewer candidates than
    ``grasps_per_object`` has them used again, moved back and slid along the pads by fresh draws
    (:func:`~sim_eval.dataset.build.depth_draws`), so every object gets its trials and the labels
    hold negatives."""
    from sim_eval.dataset.build import DatasetCfg, depth_draws, lateral_draws, moved_back
    from sim_eval.scene.grasps import contact_points, label_scene_grasps, scene_candidates

    box = grip.collision_cfg()
    parts, per_object = [], []
    for k, ob in enumerate(objects):
        seed = (cfg.seed * 1_000_003 + scene * 1009 + k) % (2 ** 31)
        cand = scene_candidates(objects, k, grip, cfg.grasps_per_object, cfg.n_directions, cfg.max_upward,
                                cfg.n_sample, seed=seed, timings=timings)
        first = len(cand["P"])
        dcfg = DatasetCfg(seed=seed, depth_jitter=cfg.depth_jitter, depth_jitter_fraction=cfg.depth_jitter_fraction)
        rows, depth = depth_draws(np.arange(first), cfg.grasps_per_object, dcfg, box.finger_length, groups=cand["dir"])
        lateral = lateral_draws(first, len(rows), dcfg, box.y_thickness)
        cand = {"P": moved_back(cand["P"][rows], depth, lateral) if len(rows) else cand["P"], "W": cand["W"][rows],
                "checked": cand["checked"]}
        n = len(rows)
        t = time.perf_counter()
        lab = label_scene_grasps(objects, k, grip, cand, trial_cfg, workers=workers)
        timings["trials"] = timings.get("trials", 0.0) + time.perf_counter() - t
        C = contact_points(ob.vertices, ob.faces, ob.pose, cand["P"], cand["W"], reach=box.open_check_margin + 0.005,
                           pad_length=box.finger_length, pad_width=box.y_thickness)
        parts.append({"grasp_frames": cand["P"], "open_length": cand["W"], "object_index": np.full(n, k),
                      "contact_points": C, "depth_offset": depth, **{key: v for key, v in lab.items() if key != "mass"}})
        per_object.append({"grasps": n, "candidates": first, "positives": int(lab["object_in_gripper"].sum()),
                           "checked": int(cand["checked"]), "mass": lab["mass"] if math.isfinite(lab["mass"]) else None,
                           "outcomes": {o: int(c) for o, c in zip(*np.unique(lab["outcome"], return_counts=True))}})
    arrays = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]} if parts else {}
    return arrays, per_object


def _shifted(P: np.ndarray, dz: float) -> np.ndarray:
    P = np.array(P, np.float64, copy=True)
    P[..., 2, 3] += dz
    return P


def scene_task(job: dict, obj_dir: str, rerun: bool = False) -> tuple[dict, dict]:
    """One scene in a worker: places, settles, labels, renders and writes its files (``DIR/
    scene_<k>/`` and ``DIR/scene_contacts/scene_<k>.npz``); returns ``(record, {})``.  Raises
    :class:`~sim_eval.scene.place.SceneError` (recorded in scenes.json) for a scene that cannot
    be made."""
    from graspkit.gripper import load_gripper
    from sim_eval.dataset.io import file_frames
    from sim_eval.physics.config import GraspTrialCfg
    from sim_eval.scene import files
    from sim_eval.scene.cameras import camera_poses, render_views
    from sim_eval.scene.place import SceneError, place_objects, settle

    t0 = time.perf_counter()
    out = Path(obj_dir).parent.parent
    cfg = SceneCfg(**{**job["cfg"], "camera": CameraCfg(**job["cfg"]["camera"])})
    trial_cfg = GraspTrialCfg(**job["trial_cfg"])
    k = int(job["scene"])
    rng = np.random.default_rng([cfg.seed, k])
    grip = load_gripper(job["gripper"])
    picks = draw_objects(len(job["inputs"]), cfg.objects_per_scene, rng)
    objects = _load_inputs(job, picks)
    timings = {"load": time.perf_counter() - t0}
    t = time.perf_counter()
    poses = place_objects([(o.vertices, o.faces) for o in objects], [o.name for o in objects], cfg.table_size, rng,
                          clearance=cfg.clearance)
    for ob, P in zip(objects, poses):
        ob.pose = P
    timings["placement"] = time.perf_counter() - t
    t = time.perf_counter()
    settling = settle(objects, cfg.table_size, trial_cfg, max_time=cfg.settle_time)
    timings["settling"] = time.perf_counter() - t
    if settling["penetration"] > cfg.max_penetration:
        raise SceneError(f"the settled scene's objects sink {settling['penetration'] * 1000:.1f} mm into the table or each "
                         f"other (allowed {cfg.max_penetration * 1000:g} mm)")
    arrays, per_object = _scene_grasps(objects, grip, cfg, trial_cfg, k, timings, int(job.get("trial_workers", 1)))
    held = arrays["object_in_gripper"].astype(bool)
    # Contact-GraspNet's positives: held, with both contacts found on the object
    usable = held & np.isfinite(arrays["contact_points"]).all(axis=(1, 2))
    if not usable.any():
        raise SceneError(f"no grasp held in scene {k} ({len(held)} tried): the scene would be empty in scene_contacts")
    th = cfg.table_height
    scene_dir = out / f"scene_{k}"
    names = [o.name for o in objects]
    world = [_shifted(o.pose, th) for o in objects]
    record = {"version": SCENE_VERSION, "scene": k, "key": job["key"], "status": "ok", "table_height": th,
              "table_size": list(cfg.table_size),
              "objects": [{"name": n, "file": f"meshes/{n}.obj", "scale": 1.0, "source": job["inputs"][int(i)]["path"],
                           "input_scale": job["inputs"][int(i)]["scale"], "pose": P.tolist(), **po}
                          for n, i, P, po in zip(names, picks, world, per_object)],
              "settling": settling, "grasps": int(len(held)), "positives": int(held.sum()),
              "contact_graspnet_grasps": int(usable.sum()),
              "cameras": cfg.cameras, "gripper": grip.name}
    # grasps.h5 (world: the table top at table_height)
    G = _shifted(arrays["grasp_frames"], th)
    C = arrays["contact_points"] + [0.0, 0.0, th]
    h5 = dict(arrays, grasp_frames=G, contact_points=C, transforms=file_frames(G, arrays["open_length"], grip))
    # cameras
    t = time.perf_counter()
    views = []
    if cfg.cameras:
        cams = camera_poses(cfg.cameras, cfg.camera, rng, table_top_z=th)
        meshes = [(o.world_vertices() + [0.0, 0.0, th], o.faces) for o in objects]
        views = render_views(meshes, cfg.table_size, th, cams, cfg.camera)
    timings["rendering"] = time.perf_counter() - t
    # Contact-GraspNet: positives only, its world
    means = np.array([job["inputs"][int(i)]["mesh_mean"] for i in picks])
    cgn_T = files.cgn_object_transforms(np.array(world), means, th)
    cgn_G = files.cgn_grasp_transforms(C[usable], G[usable], th)
    timings["total"] = time.perf_counter() - t0
    record["timings"] = {key: round(v, 3) for key, v in timings.items()}
    for c, view in enumerate(views):
        files.write_camera(scene_dir / f"camera_{c}.npz", view, point_cloud=cfg.point_clouds)
    files.write_grasps_h5(scene_dir / "grasps.h5", h5, record, grip)
    files.write_scene_contacts(out / "scene_contacts" / f"scene_{k}.npz", [o["file"] for o in record["objects"]], cgn_T,
                               cgn_G, C[usable], th)
    if rerun:
        from sim_eval.scene.rerun_scene import log_scene

        log_scene(scene_dir / "scene.rrd", record, objects, views, h5, grip, th)
    files.write_json(scene_dir / "scene.json", record)  # last: a scene.json with the key means a complete scene
    return record, {}


# --- the driver -----------------------------------------------------------------------------

def _scene_key(job: dict) -> str:
    from sim_eval.physics.config import TRIAL_MODEL_VERSION

    payload = {"version": SCENE_VERSION, "model": TRIAL_MODEL_VERSION,
               "inputs": [(i["sha256"], i["scale"]) for i in job["inputs"]],
               "gripper": job["gripper_sha256"], "cfg": job["cfg"], "trial": job["trial_cfg"], "scene": job["scene"]}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def _complete(out: Path, k: int, key: str, cameras: int) -> dict | None:
    """The record of scene ``k`` when its files are all there and were made for ``key``."""
    from sim_eval.scene.files import read_scene_grasps

    d = out / f"scene_{k}"
    try:
        rec = json.loads((d / "scene.json").read_text())
        if rec.get("key") != key or rec.get("status") != "ok":
            return None
        g = read_scene_grasps(d / "grasps.h5")
        if g["key"] != key or len(g["transforms"]) != rec["grasps"] or int(g["object_in_gripper"].sum()) != rec["positives"]:
            return None
        for c in range(cameras):
            with np.load(d / f"camera_{c}.npz", allow_pickle=False) as z:
                if z["depth"].ndim != 2:
                    return None
        with np.load(out / "scene_contacts" / f"scene_{k}.npz", allow_pickle=False) as z:
            if len(z["grasp_transforms"]) != rec["contact_graspnet_grasps"]:
                return None
    except Exception:  # missing, unreadable or damaged: made again
        return None
    return rec


def decompose_task(job: dict, obj_dir: str, rerun: bool = False) -> tuple[dict, dict]:
    """One input's convex decomposition into the hull cache (the scheduler's work function: the
    inputs are decomposed in parallel before the scenes, which then read them from the cache)."""
    from graspkit.gripper import load_gripper
    from sim_eval.batch.pipeline import load_object

    t = time.perf_counter()
    gcfg = load_gripper(job["gripper"]).collision_cfg()
    v, f, _ = load_object(job["path"], job["scale"] if job["scale"] is not None else 1.0)
    hulls = _input_hulls(v.double().numpy(), f.numpy(), gcfg)
    return {"hulls": len(hulls), "seconds": round(time.perf_counter() - t, 2)}, {}


def _decompose_inputs(objects, grip, out: Path, workers: int, backend: str, say) -> None:
    """The inputs' decompositions on ``workers`` processes (cached; a failure is said and left to
    :func:`_prepare_inputs`, which raises it with the input's name)."""
    from sim_eval.batch.schedule import run_jobs
    from sim_eval.batch.store import object_dir

    base = {"gripper": str(grip.source), "cache_dir": os.environ.get("GRASPKIT_CACHE_DIR"),
            "log_level": logging.getLogger().getEffectiveLevel(), "torch_threads": 1}
    pending = [(i, {**base, "name": f"decompose_{ob.name}", "path": ob.path, "scale": ob.scale},
                object_dir(out, f"decompose_{i}")) for i, ob in enumerate(objects)]

    def on_done(idx, job, obj_dir, outcome):
        if outcome[0] == "ok":
            say(f"input {objects[idx].name}: {outcome[1]['hulls']} hulls in {outcome[1]['seconds']:.1f} s")
        else:
            say(f"input {objects[idx].name}: decomposition failed: {outcome[1]}: {outcome[2]}")

    run_jobs(pending, backend, min(workers, len(pending)), None, False, lambda i, j: None, on_done, scratch=True,
             work=decompose_task)


def _prepare_inputs(objects, grip, out: Path, say) -> list[dict]:
    """Each input's mesh checked, decomposed (cached) and written to ``DIR/meshes``, with what the
    jobs need (path, scale, digest, the mean of the written mesh's vertices as trimesh reads it)."""
    import trimesh

    from sim_eval.batch.pipeline import load_object
    from sim_eval.batch.store import object_digest
    from sim_eval.scene.files import write_mesh_obj

    gcfg = grip.collision_cfg()
    inputs = []
    for ob in objects:
        t = time.perf_counter()
        v, f, scale = load_object(ob.path, ob.scale)
        V, F = v.double().numpy(), f.numpy()
        _input_hulls(V, F, gcfg)  # into the cache, once
        path = write_mesh_obj(out / "meshes" / f"{ob.name}.obj", V, F)
        mean = np.asarray(trimesh.load(str(path), force="mesh").vertices, np.float64).mean(axis=0)
        inputs.append({"name": ob.name, "path": str(Path(ob.path).resolve()), "scale": ob.scale,
                       "sha256": object_digest(ob.path), "mesh_mean": mean.tolist()})
        say(f"input {ob.name}: {len(F)} faces, ready in {time.perf_counter() - t:.1f} s")
    return inputs


def _check_scene_args(paths, cfg, scenes, workers, backend, trial_cfg) -> None:
    """The arguments :func:`build_scenes` checks before it reads anything (InputError)."""
    from sim_eval.batch.schedule import check_backend, check_count

    if not isinstance(cfg, SceneCfg):
        raise InputError(f"cfg must be a SceneCfg, got {type(cfg).__name__}")
    check_count(scenes, "scenes")
    check_count(workers, "workers")
    check_backend(backend)
    if not paths:
        raise InputError("no object to make scenes from: give mesh files, URDFs or folders")
    if trial_cfg.support != "floor":
        raise InputError("scenes need a trial with support 'floor' (the objects rest on the table)")


def _scene_jobs(base: dict, scenes: int, out: Path, resume: bool, cameras: int) -> tuple[list, list]:
    """Each scene's job with its key: ``(records, pending)``, ``records`` holding the scenes
    already made (``resume``), None for those in ``pending``."""
    from sim_eval.batch.store import object_dir

    records: list[dict | None] = [None] * scenes
    pending = []
    for k in range(scenes):
        job = {**base, "scene": k, "name": f"scene_{k}"}
        job["key"] = _scene_key(job)
        rec = _complete(out, k, job["key"], cameras) if resume else None
        if rec is not None:
            records[k] = rec
        else:
            pending.append((k, job, object_dir(out, f"scene_{k}")))
    return records, pending


def _scene_callbacks(out: Path, records: list, say):
    """The scheduler's ``on_start`` and ``on_done``: a scene's record (or its error) in ``records``,
    a line said; a failed scene's earlier ``scene.json`` and ``scene_contacts`` file are removed (they
    would read as this run's: Contact-GraspNet globs the folder)."""
    from sim_eval.scene.files import remove_quietly

    def on_start(idx, job):
        log.info("scene %d started", idx)

    def on_done(idx, job, obj_dir, outcome):
        if outcome[0] == "ok":
            rec = records[idx] = outcome[1]
            detail = (f"{rec['grasps']} grasps, {rec['positives']} held, settled in {rec['settling']['time']:.2f} s, "
                      f"{rec['timings']['total']:.1f} s")
        else:
            _, kind, message, _tb = outcome
            records[idx] = {"scene": idx, "status": "error", "error": {"type": kind, "message": message}}
            remove_quietly(out / "scene_contacts" / f"scene_{idx}.npz")
            remove_quietly(out / f"scene_{idx}" / "scene.json")
            detail = f"failed: {kind}: {message}"
        say(f"[{sum(r is not None for r in records)}/{len(records)}] scene_{idx}: {detail}")

    return on_start, on_done


def _scenes_index(grip, cfg, trial_cfg, inputs, records, wall: float, run: dict, n_run: int) -> dict:
    """scenes.json's content."""
    done = [r for r in records if r and r.get("status") == "ok"]
    totals = {"scenes": len(records), "made": len(done), "failed": len(records) - len(done),
              "grasps": sum(r["grasps"] for r in done), "positives": sum(r["positives"] for r in done),
              "wall_s": round(wall, 2), "scheduler_wall_s": run["wall_s"],
              "scenes_per_min": round(60.0 * n_run / run["wall_s"], 2) if n_run and run["wall_s"] > 0 else None}
    return {"version": SCENE_VERSION, "gripper": grip.name, "gripper_file": str(grip.source), "settings": cfg.to_dict(),
            "trial_cfg": trial_cfg.to_dict(), "inputs": [{k: i[k] for k in ("name", "path", "scale", "sha256")} for i in inputs],
            "scenes": [{"scene": k, "status": (r or {}).get("status", "error"), "error": (r or {}).get("error"),
                        "folder": f"scene_{k}" if r and r.get("status") == "ok" else None,
                        "grasps": (r or {}).get("grasps"), "positives": (r or {}).get("positives")}
                       for k, r in enumerate(records)],
            "totals": totals}


def _warn_extra_scenes(out: Path, scenes: int) -> None:
    """Scenes past ``scenes`` left by an earlier run: their Contact-GraspNet files would be read with these."""
    import re

    extra = sorted(p.name for p in (out / "scene_contacts").glob("scene_*.npz")
                   if re.fullmatch(r"scene_(\d+)\.npz", p.name) and int(p.name[6:-4]) >= scenes)
    if extra:
        log.warning("%s holds %d scene file(s) of an earlier run past these %d scenes (%s%s); Contact-GraspNet's loader "
                    "reads every file there: remove them, or make the scenes in a new --out", out / "scene_contacts",
                    len(extra), scenes, ", ".join(extra[:3]), ", ..." if len(extra) > 3 else "")


def build_scenes(paths: Sequence[str | os.PathLike], out: str | os.PathLike, *, scenes: int = 3,
                 gripper: str = "franka_hand", cfg: SceneCfg | None = None, trial_cfg=None, workers: int = 1,
                 backend: str = "local", timeout: float | None = None, resume: bool = False, rerun: bool = False,
                 scale=None, progress: bool | None = None) -> dict:
    """Make ``scenes`` scenes from the objects at ``paths`` (files, folders, globs) into ``out``;
    returns scenes.json's content.  A scene that cannot be made (an object larger than the table,
    more objects than fit, a scene that does not settle) is recorded with its error and the others
    are written."""
    from graspkit.fileio import atomic_write_json, check_out_dir
    from graspkit.gripper import load_gripper
    from sim_eval.batch.inputs import collect_inputs
    from sim_eval.batch.outlock import out_lock
    from sim_eval.batch.report import line_printer
    from sim_eval.batch.schedule import run_jobs
    from sim_eval.physics.config import GraspTrialCfg
    from sim_eval.physics.scene import check_gripper
    from sim_eval.scene.summary import write_summary

    cfg = SceneCfg() if cfg is None else cfg
    trial_cfg = GraspTrialCfg.dataset(support="floor") if trial_cfg is None else trial_cfg
    _check_scene_args(paths, cfg, scenes, workers, backend, trial_cfg)
    out = check_out_dir(out)
    objects = collect_inputs([str(p) for p in paths], scale=scale)
    if not objects:
        raise InputError(f"no mesh or URDF found in {[str(p) for p in paths]}")
    grip = load_gripper(gripper)
    check_gripper(grip)
    say = line_printer(progress)
    out.mkdir(parents=True, exist_ok=True)
    with out_lock(out, "graspkit scene"):
        t0 = time.perf_counter()
        if workers > 1 and len(objects) > 1:
            _decompose_inputs(objects, grip, out, workers, backend, say)
        inputs = _prepare_inputs(objects, grip, out, say)
        base = {"inputs": inputs, "gripper": str(grip.source), "gripper_sha256": grip.digest, "cfg": cfg.to_dict(),
                "trial_cfg": trial_cfg.to_dict(), "cache_dir": os.environ.get("GRASPKIT_CACHE_DIR"),
                "log_level": logging.getLogger().getEffectiveLevel(), "trial_workers": 1, "torch_threads": 1}
        records, pending = _scene_jobs(base, scenes, out, resume, cfg.cameras)
        if scenes - len(pending):
            say(f"resume: {scenes - len(pending)} scene(s) already made, skipped")
        on_start, on_done = _scene_callbacks(out, records, say)
        run = run_jobs(pending, backend, min(workers, max(1, len(pending))), timeout, rerun, on_start, on_done,
                       scratch=True, work=scene_task) if pending else {"wall_s": 0.0, "idle_s": 0.0}
        index = _scenes_index(grip, cfg, trial_cfg, inputs, records, time.perf_counter() - t0, run, len(pending))
        atomic_write_json(out / "scenes.json", index)
        write_summary(out, index, records)
        _warn_extra_scenes(out, scenes)
    t = index["totals"]
    say(f"{t['made']} of {scenes} scene(s) made in {t['wall_s']:.1f} s: {t['grasps']} grasps, {t['positives']} held"
        + (f" ({t['failed']} failed, see scenes.json)" if t["failed"] else ""))
    return index
