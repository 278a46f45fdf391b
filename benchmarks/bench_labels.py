"""Dataset labels against a second engine (issue J, item 5): MuJoCo's labels re-judged in PyBullet. Prints JSON.

As ``benchmarks/exact_reference.py`` checks the collision check with python-fcl, this checks the
labels of ``graspkit dataset`` with another physics engine: ``benchmarks/pybullet_reference.py``
runs the documented dataset protocol (approach sweep, close at 70 N per finger, lift 10 cm,
hold, grasp-frame shake, the same outcome rules) in PyBullet with its own hand model, its own
decomposition of the object mesh and its own contact model, sharing nothing with
``sim_eval.physics.scene`` / ``sim_eval.physics.trial``.

1. The dataset: ``--dataset DIR`` (h5 files of ``graspkit dataset``), or one built here into a
   temporary folder (``sim_eval.dataset.run_dataset``, franka_hand, 400 grasps per object, 16
   directions) from data/objects/{box, mug, cylinder, bottle}.obj and pybullet_data's
   objects/mug.obj (``pb_mug``); ``--quick``: box and mug, 60 grasps each, 3 per class.
2. A seeded stratified sample, per gripper: label (positive / negative) x depth (``depth0``: the
   generator's depth; ``back``: moved back along the approach, ``depth_offset`` > 0) x approach
   (``above``: approach z < -0.7; ``side``), ``--per-class`` grasps each (fewer where the
   dataset has fewer).
3. Each sampled grasp re-run in PyBullet (one process per ``--workers``).
4. The report: agreement of the success label per class and overall, the confusion table
   (MuJoCo outcome -> PyBullet outcome), the disagreements with their outcomes per class, the
   reference's trials/s, its settings (and both decompositions' distance from the mesh),
   ``machine()``.
5. ``--recheck``: which engine is wrong.  The whole sample again in MuJoCo (the project's
   simulator unchanged, only its settings, ``MUJOCO_VARIANTS``): the full protocol
   (``GraspTrialCfg.dataset(fast=False)``, what PyBullet mirrors), a 0.5 ms step, and stiffer
   contacts (``contact_timeconst`` 2 ms at 1 ms steps, 1 ms at 0.5 ms), each with its agreement
   with PyBullet and with the dataset; then every disagreement with one thing changed at a
   time: PyBullet at a 4x smaller step, PyBullet with the project's hulls (MuJoCo's geometry),
   MuJoCo with PyBullet's hulls, how far each fingertip reaches past the surface, and how far
   both decompositions stray from the mesh near the grasp.  ``--convergence N``: N sampled
   grasps in PyBullet at a 4x smaller step (PyBullet against itself).

Usage:
    python benchmarks/bench_labels.py [--dataset DIR] [--per-class N] [--objects box mug ...]
                                      [--out FILE] [--quick] [--recheck] [--convergence N]
                                      [--grasps N] [--keep DIR] [--verdicts FILE] [--workers 2]
"""
from __future__ import annotations

import argparse
import collections
import math
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from benchmarks.bench_common import emit, machine  # noqa: E402

OBJECTS = ("box", "mug", "cylinder", "bottle", "pb_mug")
QUICK_OBJECTS = ("box", "mug")
GRASPS = 400  # per object, when the dataset is built here (negatives at full depth are rare: < 1 %)
QUICK_GRASPS = 60
DIRECTIONS = 16
PER_CLASS = 40
QUICK_PER_CLASS = 3
ABOVE_Z = -0.7


def log(msg: str) -> None:
    print(f"[bench_labels] {msg}", file=sys.stderr, flush=True)


def object_inputs(names):
    from sim_eval.assets import pybullet_object
    from sim_eval.batch.inputs import BatchObject

    out = []
    for n in names:
        path = pybullet_object("objects/mug.obj") if n == "pb_mug" else ROOT / "data" / "objects" / f"{n}.obj"
        out.append(BatchObject(n, str(Path(path).resolve()), 1.0))
    return out


def build_dataset(names, out: Path, grasps: int, directions: int, workers: int) -> dict:
    from sim_eval.dataset import DatasetCfg, run_dataset

    t0 = time.perf_counter()
    res = run_dataset(object_inputs(names), out, gripper="franka_hand",
                      cfg=DatasetCfg(grasps_per_object=grasps, n_directions=directions), workers=workers, progress=False)
    return {"built_here": True, "grasps_per_object": grasps, "directions": directions, "wall_s": round(time.perf_counter() - t0, 1),
            "failed": res["failed"]}


def class_name(gripper: str, success: bool, depth: float, approach_z: float) -> str:
    return f"{gripper}/{'positive' if success else 'negative'}/{'back' if depth > 0 else 'depth0'}/" \
           f"{'above' if approach_z < ABOVE_Z else 'side'}"


def read_dataset(root: Path, names=None) -> list[dict]:
    """Every object h5 under ``root`` (those whose name is in ``names``, when given) with what
    the reference needs."""
    import json

    from sim_eval.dataset import read_object_h5

    try:  # object/file is relative to dataset.json's object_root (older datasets: to the folder itself)
        object_root = Path(json.loads((root / "dataset.json").read_text()).get("object_root") or root)
    except (OSError, ValueError):
        object_root = root
    objs = []
    for f in sorted(root.glob("*.h5")):
        d = read_object_h5(f)
        name = d["record"].get("object", f.stem)
        if names and name not in names and f.stem not in names:
            continue
        poses = np.asarray(d["graspkit/object_poses"], np.float64)
        mesh = [p for p in ((root / object_root / d["object/file"]), root / d["object/file"], Path(d["record"].get("mesh", "")))
                if str(p) and p.is_file()]
        if not mesh:
            raise SystemExit(f"{f}: its object file {d['object/file']!r} is not under {root / object_root}")
        objs.append(dict(
            name=name, h5=str(f), mesh=str(mesh[0].resolve()), scale=float(d["object/scale"]),
            mass=float(d["object/mass"]), com=np.asarray(d["object/com"], np.float64),
            inertia=np.asarray(d["object/inertia"], np.float64), friction=float(d["object/friction"]),
            gripper=str(d.get("gripper/name", d["gripper/type"])), frames=np.asarray(d["graspkit/grasp_frames"], np.float64),
            world=poses[np.asarray(d["graspkit/pose_index"], int)],
            open_length=np.asarray(d["graspkit/open_length"], np.float64),
            success=np.asarray(d["graspkit/success"]).astype(bool), outcome=np.asarray(d["graspkit/outcome"]).astype(str),
            depth=np.asarray(d["graspkit/depth_offset"], np.float64), approach=np.asarray(d["graspkit/approach"], np.float64),
            lift=np.asarray(d["graspkit/lift_height"], np.float64),
            shake_linear=np.asarray(d["grasps/qualities/flex/object_motion_during_shaking_linear"], np.float64),
            n_hulls=d["record"].get("n_hulls"), hull_error=d["record"].get("hull_error")))
    return objs


def stratified_sample(objs, per_class: int, seed: int):
    """``(sample, available)``: per class up to ``per_class`` (object index, grasp index) pairs,
    drawn without replacement (seeded), and how many grasps each class had."""
    pools = collections.defaultdict(list)
    for oi, o in enumerate(objs):
        for gi in range(len(o["success"])):
            pools[class_name(o["gripper"], o["success"][gi], o["depth"][gi], o["approach"][gi, 2])].append((oi, gi))
    rng = np.random.default_rng(seed)
    sample = {}
    for cls in sorted(pools):
        pool = pools[cls]
        pick = rng.choice(len(pool), size=min(per_class, len(pool)), replace=False)
        sample[cls] = sorted(pool[i] for i in pick)
    return sample, {c: len(v) for c, v in sorted(pools.items())}


# --- the reference, in worker processes ----------------------------------------------------------

_REF = {}


def _reference(settings: dict | None):
    from benchmarks.pybullet_reference import PyBulletReference, RefSettings
    from graspkit.gripper import load_gripper

    key = repr(sorted((settings or {}).items()))
    if key not in _REF:
        _REF[key] = PyBulletReference(load_gripper("franka_hand"), RefSettings(**(settings or {})))
    return _REF[key]


def _hulls_task(args):
    from benchmarks.pybullet_reference import RefSettings, object_hulls

    mesh, scale, settings = args
    info = object_hulls(mesh, scale, RefSettings(**(settings or {})))
    return {k: v for k, v in info.items() if k != "hulls"}


def _trials_task(args):
    """Run ``grasps`` [(key, grasp frame (world), open length)] on one object; returns
    [(key, result dict)] and the wall time."""
    obj, grasps, settings, hull_file = args
    ref = _reference(settings)
    t0 = time.perf_counter()
    ref.set_object(obj["mesh"], obj["scale"], obj["mass"], obj["com"], obj["inertia"], obj["friction"], obj["pose"],
                   hull_file=hull_file)
    out = []
    for key, G, w in grasps:
        r = ref.run(G, w)
        d = r.to_dict()
        d.pop("extra", None)
        out.append((key, d))
    return out, time.perf_counter() - t0


def run_reference(objs, picks, settings: dict | None, workers: int, chunk: int = 6, hull_files=None):
    """PyBullet results for ``picks`` [(object index, grasp index)]: {pick: result dict}, wall s."""
    by_obj = collections.defaultdict(list)
    for oi, gi in picks:
        o = objs[oi]
        by_obj[oi].append(((oi, gi), o["world"][gi] @ o["frames"][gi], float(o["open_length"][gi])))
    tasks = []
    for oi, items in by_obj.items():
        o = objs[oi]
        obj = {k: o[k] for k in ("mesh", "scale", "mass", "com", "inertia", "friction")}
        for s in range(0, len(items), chunk):
            part = items[s:s + chunk]
            obj_pose = o["world"][part[0][0][1]]
            same = [it for it in part if np.allclose(o["world"][it[0][1]], obj_pose)]
            rest = [it for it in part if not np.allclose(o["world"][it[0][1]], obj_pose)]
            for group in (same, *([[it] for it in rest])):
                if group:
                    tasks.append(({**obj, "pose": o["world"][group[0][0][1]]}, group, settings,
                                  None if hull_files is None else hull_files.get(oi)))
    t0 = time.perf_counter()
    results = {}
    if workers <= 1:
        done = map(_trials_task, tasks)
    else:
        import multiprocessing as mp

        pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
        done = pool.map(_trials_task, tasks)
    busy = 0.0
    for out, wall in done:
        busy += wall
        results.update(dict(out))
    if workers > 1:
        pool.shutdown()
    return results, time.perf_counter() - t0, busy


# --- MuJoCo re-runs of disagreements (the project's simulator, unchanged; only its settings) -----

def mujoco_rerun(o, gi, trial_overrides: dict, hulls=None):
    from graspkit import load_mesh
    from graspkit.gripper import load_gripper
    from sim_eval import GraspEvaluator
    from sim_eval.physics.config import GraspTrialCfg

    V, F = load_mesh(o["mesh"], scale=o["scale"])
    cfg = GraspTrialCfg.dataset(**trial_overrides)
    ev = GraspEvaluator(V, F, gripper=load_gripper(o["gripper"]), object_pose=o["world"][gi], trial_cfg=cfg,
                        **({} if hulls is None else {"hulls": hulls}))
    r = ev.evaluate((o["world"][gi] @ o["frames"][gi])[None], np.array([o["open_length"][gi]]))[0]
    return {"outcome": r.outcome, "lift_height": round(r.lift_height, 4), "drift_mm": round(r.drift_position * 1000, 1),
            "drift_deg": round(math.degrees(r.drift_angle), 1)}


#: MuJoCo settings the whole sample is run again with (``--recheck``), on top of ``GraspTrialCfg.dataset``
MUJOCO_VARIANTS = {
    "full_protocol": {"fast": False},  # what the reference mirrors: 2 ms, full phases, no early exits
    "step_0.5ms": {"fast": False, "timestep": 0.0005, "chunk_steps": 40},  # smaller step, same 5 ms contacts
    "contacts_2ms": {"fast": False, "timestep": 0.001, "chunk_steps": 20, "contact_timeconst": 0.002},
    "contacts_1ms": {"fast": False, "timestep": 0.0005, "chunk_steps": 40, "contact_timeconst": 0.001},
}


def mujoco_sample(objs, picks, overrides: dict, workers: int) -> dict:
    """MuJoCo outcomes of ``picks`` with ``GraspTrialCfg.dataset(**overrides)`` (the dataset's
    object mass): {pick: outcome}."""
    from graspkit import load_mesh
    from graspkit.gripper import load_gripper
    from sim_eval import GraspEvaluator
    from sim_eval.physics.config import GraspTrialCfg

    groups = collections.defaultdict(list)
    for oi, gi in picks:
        groups[(oi, objs[oi]["world"][gi].tobytes())].append(gi)
    out = {}
    for (oi, _), gis in groups.items():
        o = objs[oi]
        V, F = load_mesh(o["mesh"], scale=o["scale"])
        cfg = GraspTrialCfg.dataset(**{"object_mass": o["mass"], **overrides})
        ev = GraspEvaluator(V, F, gripper=load_gripper(o["gripper"]), object_pose=o["world"][gis[0]], trial_cfg=cfg)
        P = np.stack([o["world"][g] @ o["frames"][g] for g in gis])
        for g, r in zip(gis, ev.evaluate(P, o["open_length"][gis], workers=workers)):
            out[(oi, g)] = r.outcome
    return out


def pad_overlap(o, gi, gripper, n: int = 200000) -> list:
    """How far each fingertip reaches past the object's nearest surface point in front of its
    pad (mm, grasp frame z; the pads end at ``finger_length / 2`` beyond the grasp point):
    small values are fingertip grasps."""
    import trimesh

    cfg = gripper.collision_cfg()
    tip = cfg.finger_length / 2
    G, w = o["frames"][gi], o["open_length"][gi]
    pts = trimesh.sample.sample_surface(load_scaled(o), n, seed=0)[0]
    q = (pts - G[:3, 3]) @ G[:3, :3]
    band = (np.abs(q[:, 1]) < cfg.y_thickness / 2) & (np.abs(np.abs(q[:, 0]) - w / 2) < 0.003)
    out = []
    for side in (-1, 1):
        z = q[band & (np.sign(q[:, 0]) == side), 2]
        out.append(round(float(tip - z.min()) * 1000, 1) if len(z) else None)
    return out


def project_hulls(o):
    """The hulls the dataset's MuJoCo trials used (the project's cached CoACD decomposition)."""
    from graspkit import load_mesh
    from graspkit.gripper import load_gripper
    from sim_eval import GraspEvaluator

    V, F = load_mesh(o["mesh"], scale=o["scale"])
    ev = GraspEvaluator(V, F, gripper=load_gripper(o["gripper"]), object_pose=o["world"][0])
    return [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in ev.hulls]


def hull_deviation(mesh, hulls, centre=None, radius: float = 0.03, n: int = 20000) -> dict:
    """How far a decomposition strays from the mesh (mm, 95th percentile and max): ``under``, mesh
    surface points outside every hull (by the hull's face planes: a lower bound of the distance);
    ``over``, hull surface points outside the mesh (their distance to it; watertight meshes only:
    an open mesh has no outside).  ``centre``: only points within ``radius`` of it."""
    import trimesh

    H = [trimesh.Trimesh(v, f).convex_hull for v, f in hulls]
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=0)
    hs = np.concatenate([trimesh.sample.sample_surface(h, max(50, n // len(H)), seed=1)[0] for h in H])
    if centre is not None:
        pts = pts[np.linalg.norm(pts - centre, axis=1) < radius]
        hs = hs[np.linalg.norm(hs - centre, axis=1) < radius]
    out = np.full(len(pts), np.inf)
    for h in H:
        out = np.minimum(out, (pts @ h.face_normals.T - (h.face_normals * h.triangles_center).sum(1)).max(1))
    under = np.maximum(out, 0.0)
    over = None
    if mesh.is_watertight:
        over = np.zeros(len(hs))
        outside = ~mesh.contains(hs) if len(hs) else np.zeros(0, bool)
        if outside.any():
            over[outside] = trimesh.proximity.closest_point(mesh, hs[outside])[1]

    def stats(a):
        if a is None or not len(a):
            return None
        return {"p95": round(float(np.percentile(a, 95)) * 1000, 2), "max": round(float(a.max()) * 1000, 2)}

    return {"under_mm": stats(under), "over_mm": stats(over)}


def load_scaled(o):
    import trimesh

    mesh = trimesh.load(o["mesh"], process=False, force="mesh")
    mesh.apply_scale(o["scale"])
    return mesh


def convergence(objs, picks, base: dict, workers: int) -> dict:
    """PyBullet against itself: ``picks`` again at a 4x smaller step."""
    from benchmarks.pybullet_reference import RefSettings

    fine = {**base, "timestep": base.get("timestep", RefSettings().timestep) / 4}
    a, _, _ = run_reference(objs, picks, base, workers)
    b, wall, _ = run_reference(objs, picks, fine, workers)
    same = sum(a[k]["success"] == b[k]["success"] for k in picks)
    return {"grasps": len(picks), "timestep": fine["timestep"], "agreement_with_base_step": round(same / len(picks), 3) if picks else None,
            "changed": [{"object": objs[k[0]]["name"], "grasp": int(k[1]), "base": a[k]["outcome"], "fine": b[k]["outcome"]}
                        for k in picks if a[k]["success"] != b[k]["success"]], "wall_s": round(wall, 1)}


def recheck(objs, disagreements, base_settings: dict, workers: int, proj_hulls: dict, mj_variants: dict) -> dict:
    """Each disagreement again with one change at a time (see the module docstring)."""
    from benchmarks.pybullet_reference import RefSettings, _cache_dir, _write_obj, object_hulls
    from graspkit.gripper import load_gripper

    gripper = load_gripper("franka_hand")
    picks = [(d["object_index"], d["grasp"]) for d in disagreements]
    out = {"grasps": len(picks)}
    if not picks:
        return out
    t0 = time.perf_counter()
    fine_dt = {**base_settings, "timestep": base_settings.get("timestep", RefSettings().timestep) / 4}
    res_dt, _, _ = run_reference(objs, picks, fine_dt, workers)
    # PyBullet on the project's hulls: the same geometry as MuJoCo, PyBullet's contact model
    hull_files = {}
    for oi in {p[0] for p in picks}:
        f = _cache_dir() / f"project-hulls-{os.getpid()}-{oi}.obj"
        _write_obj(f, proj_hulls[oi])
        hull_files[oi] = str(f)
    res_ph, _, _ = run_reference(objs, picks, base_settings, workers, hull_files=hull_files)
    for f in hull_files.values():
        Path(f).unlink(missing_ok=True)
    rows = []
    for d, (oi, gi) in zip(disagreements, picks):
        o = objs[oi]
        own = object_hulls(o["mesh"], o["scale"], RefSettings(**base_settings))["hulls"]
        mesh, centre = load_scaled(o), o["frames"][gi][:3, 3]
        mass = {"object_mass": o["mass"]}
        row = {"object": d["object"], "grasp": gi, "class": d["class"], "mujoco": d["mujoco"], "pybullet": d["pybullet"],
               "pybullet_dt/4": res_dt[(oi, gi)]["outcome"], "pybullet_project_hulls": res_ph[(oi, gi)]["outcome"],
               **{f"mujoco_{k}": mj_variants[k][(oi, gi)] for k in mj_variants},
               "mujoco_pybullet_hulls": mujoco_rerun(o, gi, {"fast": False, **mass}, hulls=own)["outcome"],
               "fingertip_reach_past_surface_mm": pad_overlap(o, gi, gripper),
               "near_grasp_deviation_mm": {"project": hull_deviation(mesh, proj_hulls[oi], centre),
                                           "reference": hull_deviation(mesh, own, centre)}}
        rows.append(row)
    out["rows"] = rows
    keys = ("pybullet_dt/4", "pybullet_project_hulls", *[f"mujoco_{k}" for k in mj_variants], "mujoco_pybullet_hulls")
    out["flips_to_agree"] = {k: sum((r[k] == "success") == (r["pybullet"] == "success" if k.startswith("mujoco") else
                                                              r["mujoco"] == "success") for r in rows) for k in keys}
    out["note"] = ("flips_to_agree: how many disagreements the change resolves (a PyBullet change: PyBullet then gives "
                   "MuJoCo's label; a MuJoCo change: MuJoCo then gives PyBullet's)")
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out


# --- the report -----------------------------------------------------------------------------------

def report(objs, sample, available, results) -> dict:
    per_class, confusion, rows = {}, collections.defaultdict(collections.Counter), []
    agree_all = n_all = 0
    groups = collections.defaultdict(lambda: [0, 0])
    for cls, picks in sample.items():
        agree, dis = 0, collections.Counter()
        for oi, gi in picks:
            o, r = objs[oi], results[(oi, gi)]
            mj = o["outcome"][gi]
            confusion[mj][r["outcome"]] += 1
            same = bool(o["success"][gi]) == bool(r["success"])
            agree += same
            label = cls.split("/")[1]
            groups[label][0] += same
            groups[label][1] += 1
            if not same:
                dis[f"{mj} -> {r['outcome']}"] += 1
                rows.append({"object": o["name"], "object_index": oi, "grasp": int(gi), "class": cls, "mujoco": mj,
                             "pybullet": r["outcome"], "depth_mm": round(o["depth"][gi] * 1000, 1),
                             "approach_z": round(float(o["approach"][gi, 2]), 2),
                             "open_length_mm": round(o["open_length"][gi] * 1000, 1),
                             "mujoco_lift": round(float(o["lift"][gi]), 4), "pybullet_lift": round(r["lift_height"], 4),
                             "pybullet_drift_mm": round(r["drift_position"] * 1000, 1),
                             "pybullet_drift_deg": round(math.degrees(r["drift_angle"]), 1),
                             "pybullet_start_penetration_mm": round(r["start_penetration"] * 1000, 2),
                             "detail": r["detail"]})
        per_class[cls] = {"available": available[cls], "n": len(picks), "agree": agree,
                          "agreement": round(agree / len(picks), 3) if picks else None, "disagreements": dict(dis)}
        agree_all += agree
        n_all += len(picks)
    per_object = collections.defaultdict(lambda: [0, 0])
    for picks in sample.values():
        for oi, gi in picks:
            per_object[objs[oi]["name"]][0] += bool(objs[oi]["success"][gi]) == bool(results[(oi, gi)]["success"])
            per_object[objs[oi]["name"]][1] += 1
    return {
        "overall": {"n": n_all, "agree": agree_all, "agreement": round(agree_all / n_all, 3) if n_all else None},
        "by_label": {k: {"n": v[1], "agreement": round(v[0] / v[1], 3)} for k, v in sorted(groups.items())},
        "per_class": per_class,
        "per_object": {k: {"n": v[1], "agreement": round(v[0] / v[1], 3)} for k, v in sorted(per_object.items())},
        "confusion_mujoco_to_pybullet": {k: dict(v) for k, v in sorted(confusion.items())},
        "disagreements": rows,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, default=None, help="a `graspkit dataset` folder (default: build one in a temp folder)")
    ap.add_argument("--per-class", type=int, default=None, help=f"grasps per class (default {PER_CLASS}, --quick {QUICK_PER_CLASS})")
    ap.add_argument("--objects", nargs="+", default=None, help=f"object names (default {' '.join(OBJECTS)}; --quick "
                                                               f"{' '.join(QUICK_OBJECTS)})")
    ap.add_argument("--grasps", type=int, default=None, help=f"grasps per object when building (default {GRASPS}, --quick {QUICK_GRASPS})")
    ap.add_argument("--directions", type=int, default=DIRECTIONS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--timestep", type=float, default=None, help="PyBullet step (s; default RefSettings: 1/1000)")
    ap.add_argument("--solver-iterations", type=int, default=None)
    ap.add_argument("--decomposition", default=None, help="'coacd:THRESHOLD' (default coacd:0.02) or 'vhacd'")
    ap.add_argument("--recheck", action="store_true", help="the whole sample again in MuJoCo with other settings, and every disagreement with one "
                         "setting changed at a time (which engine is wrong)")
    ap.add_argument("--convergence", type=int, default=0, metavar="N",
                    help="also run N of the sampled grasps at a 4x smaller PyBullet step (PyBullet against itself)")
    ap.add_argument("--verdicts", type=Path, default=None, help="write every sampled grasp's two outcomes (JSON)")
    ap.add_argument("--keep", type=Path, default=None, help="build the dataset into this folder and keep it")
    ap.add_argument("--quick", action="store_true", help="2 objects, 60 grasps each, 3 per class (< 3 min)")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON to this file")
    args = ap.parse_args()
    from benchmarks.pybullet_reference import RefSettings, protocol_from_project

    t_start = time.perf_counter()
    names = args.objects or (QUICK_OBJECTS if args.quick else OBJECTS)
    per_class = args.per_class or (QUICK_PER_CLASS if args.quick else PER_CLASS)
    settings = {k: v for k, v in (("timestep", args.timestep), ("solver_iterations", args.solver_iterations),
                                  ("decomposition", args.decomposition)) if v is not None}
    tmp = None
    if args.dataset is not None:
        root, ds_info = args.dataset, {"built_here": False}
        names = args.objects  # a given dataset: all its objects unless named
    else:
        if args.keep is not None:
            root = args.keep
        else:
            tmp = tempfile.TemporaryDirectory(prefix="bench-labels-")
            root = Path(tmp.name) / "ds"
        grasps = args.grasps or (QUICK_GRASPS if args.quick else GRASPS)
        log(f"building the dataset: {', '.join(names)}, {grasps} grasps each, {args.directions} directions")
        ds_info = build_dataset(names, root, grasps, args.directions, args.workers)
    objs = read_dataset(root, names)
    if not objs:
        raise SystemExit(f"no object h5 in {root}")
    unsupported = sorted({o["gripper"] for o in objs if o["gripper"] != "franka_hand"})
    objs = [o for o in objs if o["gripper"] == "franka_hand"]
    ds_info.update({"dir": None if tmp else str(root), "objects": [o["name"] for o in objs],
                    "grasps": int(sum(len(o["success"]) for o in objs)),
                    "positives": int(sum(o["success"].sum() for o in objs)), "unsupported_grippers": unsupported})
    sample, available = stratified_sample(objs, per_class, args.seed)
    picks = [p for v in sample.values() for p in v]
    log(f"{len(picks)} grasps sampled from {ds_info['grasps']} ({len(sample)} classes); decomposing the objects")
    t0 = time.perf_counter()
    hull_tasks = {o["name"]: (o["mesh"], o["scale"], settings) for o in objs}
    if args.workers > 1:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=args.workers, mp_context=mp.get_context("spawn")) as pool:
            hull_info = dict(zip(hull_tasks, pool.map(_hulls_task, hull_tasks.values())))
    else:
        hull_info = {k: _hulls_task(v) for k, v in hull_tasks.items()}
    t_hulls = time.perf_counter() - t0
    log("measuring both decompositions against the meshes")
    from benchmarks.pybullet_reference import object_hulls

    proj_hulls = {oi: project_hulls(o) for oi, o in enumerate(objs)}
    for oi, o in enumerate(objs):
        mesh = load_scaled(o)
        own = object_hulls(o["mesh"], o["scale"], RefSettings(**settings))["hulls"]
        hull_info[o["name"]]["deviation_from_mesh"] = {
            "reference": hull_deviation(mesh, own),
            "project": {**hull_deviation(mesh, proj_hulls[oi]), "n_hulls": len(proj_hulls[oi]),
                        "volume_error": o["hull_error"]}}
    log(f"running {len(picks)} PyBullet trials on {args.workers} workers")
    results, wall, busy = run_reference(objs, picks, settings, args.workers)
    steps = sum(r["steps"] for r in results.values())
    rep = report(objs, sample, available, results)
    out = {"benchmark": "bench_labels", "quick": args.quick, "dataset": ds_info,
           "sample": {"per_class": per_class, "seed": args.seed, "classes": len(sample), "trials": len(picks)},
           **{k: rep[k] for k in ("overall", "by_label", "per_class", "per_object", "confusion_mujoco_to_pybullet")},
           "reference": {"trials": len(picks), "workers": args.workers, "wall_s": round(wall, 1),
                         "trials_per_s": round(len(picks) / wall, 2) if wall else None,
                         "trials_per_s_per_worker": round(len(picks) / busy, 2) if busy else None,
                         "steps_per_s_per_worker": round(steps / busy) if busy else None,
                         "decomposition_wall_s": round(t_hulls, 1)},
           "settings": {"engine": "pybullet (DIRECT)", **RefSettings(**settings).describe(),
                        "hand": "panda_hand + 2 fingers of pybullet_data/franka_panda/panda.urdf (collision meshes), "
                                "free-floating on a JOINT_FIXED constraint, fingers geared 1:1, position control",
                        "friction": {"pad_object": "object/friction of the h5 (Bullet: product with the pads' 1.0)",
                                     "floor": protocol_from_project()["floor_friction"],
                                     "torsional_m": protocol_from_project()["torsional_friction"]},
                        "protocol": protocol_from_project(), "objects": hull_info},
           "disagreements": rep["disagreements"]}
    if args.recheck:
        mj_variants = {}
        for name, over in MUJOCO_VARIANTS.items():
            log(f"MuJoCo again on the whole sample: {name} {over}")
            t1 = time.perf_counter()
            mj_variants[name] = mujoco_sample(objs, picks, over, args.workers)
            agree_pb = collections.Counter()
            agree_ds = collections.Counter()
            for cls, v in sample.items():
                for k in v:
                    s = mj_variants[name][k] == "success"
                    agree_pb[cls] += s == bool(results[k]["success"])
                    agree_ds[cls] += s == bool(objs[k[0]]["success"][k[1]])
            out.setdefault("mujoco_variants", {})[name] = {
                "overrides": over, "agreement_with_pybullet": round(sum(agree_pb.values()) / len(picks), 3),
                "agreement_with_dataset": round(sum(agree_ds.values()) / len(picks), 3),
                "per_class_agreement_with_pybullet": {c: round(agree_pb[c] / len(v), 3) for c, v in sample.items() if v},
                "labels_changed": [{"object": objs[k[0]]["name"], "grasp": int(k[1]), "class": c, "dataset": objs[k[0]]["outcome"][k[1]],
                                    "variant": mj_variants[name][k], "pybullet": results[k]["outcome"]}
                                   for c, v in sample.items() for k in v
                                   if (mj_variants[name][k] == "success") != bool(objs[k[0]]["success"][k[1]])],
                "wall_s": round(time.perf_counter() - t1, 1)}
        log(f"re-checking {len(rep['disagreements'])} disagreements")
        out["recheck"] = recheck(objs, rep["disagreements"], settings, args.workers, proj_hulls, mj_variants)
    if args.convergence:
        sub = [picks[i] for i in sorted(np.random.default_rng(args.seed + 1).choice(len(picks), min(args.convergence, len(picks)),
                                                                                   replace=False))]
        log(f"convergence: {len(sub)} grasps at a 4x smaller step")
        out["convergence"] = convergence(objs, sub, settings, args.workers)
    if args.verdicts is not None:
        import json

        rows = [{"object": objs[oi]["name"], "grasp": int(gi), "class": cls, "mujoco": objs[oi]["outcome"][gi],
                 **{f"pybullet_{k}": v for k, v in results[(oi, gi)].items()}}
                for cls, v in sample.items() for oi, gi in v]
        args.verdicts.parent.mkdir(parents=True, exist_ok=True)
        args.verdicts.write_text(json.dumps(rows, indent=1, default=float) + "\n")
    out["wall_s"] = round(time.perf_counter() - t_start, 1)
    out["machine"] = machine()
    if tmp is not None:
        tmp.cleanup()
    emit(out, args.out)


if __name__ == "__main__":
    main()
