"""`graspkit label` against another simulator's labels on another planner's grasps, ACRONYM layout.

Issue J's "done when": ``graspkit label`` on an ACRONYM-layout file labels all its grasps with
``--support free``, no ``unstable``, and agrees with a different simulator's
``object_in_gripper`` labels on >= 85 %.  Nothing of what ``graspkit label`` reads here is made by
the project:

* **objects**: meshes of the ``pybullet_data`` package (its mug, random objects of
  ``random_urdfs`` at their URDFs' scale 0.015), one of them moved 2.7 m away from its own
  origin (the ShapeNet-style offset of issue J), copied into a mesh root in a temp folder;
* **grasps**: an ACRONYM-style antipodal sampler written here with trimesh only (surface points,
  the opposite wall along the inward normal, a random approach about the closing axis, a random
  depth of the contact on the pads), every grasp at the Franka's full opening (8 cm), as
  ACRONYM's files give them: the frame is ACRONYM's hand base (z = approach, x = closing axis,
  fingertips at z = 0.1034), built from the sampled contacts alone; as in ACRONYM's files, only
  grasps whose approach is collision-free are kept (PyBullet's approach check);
* **labels**: PyBullet (``benchmarks/pybullet_reference.py``: its own hand from
  ``pybullet_data/franka_panda/panda.urdf``, its own CoACD hulls, Bullet's contacts) with the
  object free-floating, held until the fingers have closed; ``object_in_gripper`` = both fingers
  touch the object when the trial ends, as ACRONYM defines it;
* **file**: written with h5py in ACRONYM's layout (``grasps/transforms``,
  ``grasps/qualities/flex/object_in_gripper``, ``object/file`` relative to the mesh root,
  ``object/scale``, ``object/mass``, ``object/friction``, ``gripper/type`` ``panda``,
  ``gripper/configuration`` [0.04]).

Then ``graspkit label FILES --mesh-root ROOT --support free`` (the command a user runs, in a
subprocess) labels them, and the agreement is printed overall, per object, per PyBullet label,
with the outcome confusion (a MuJoCo ``collision_at_start`` is a grasp PyBullet found free).

    python benchmarks/bench_foreign_labels.py [--grasps 40] [--workers 2] [--out FILE]
    python benchmarks/bench_foreign_labels.py --quick      # 2 objects, 12 grasps each
"""
from __future__ import annotations

import argparse
import collections
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from benchmarks.bench_common import emit, machine  # noqa: E402

# (name, file under pybullet_data, scale, translation of the mesh in its own frame (m))
OBJECTS = (
    ("mug", "objects/mug.obj", 1.0, (0.0, 0.0, 0.0)),
    ("mug_far", "objects/mug.obj", 1.0, (2.7, -1.1, 0.4)),
    ("rand000", "random_urdfs/000/000.obj", 0.015, (0.0, 0.0, 0.0)),
    ("rand003", "random_urdfs/003/003.obj", 0.015, (0.0, 0.0, 0.0)),
    ("rand050", "random_urdfs/050/050.obj", 0.015, (0.0, 0.0, 0.0)),
    ("rand100", "random_urdfs/100/100.obj", 0.015, (0.0, 0.0, 0.0)),
)
QUICK_OBJECTS = ("mug_far", "rand003")
GRASPS = 40
QUICK_GRASPS = 12
FULL_OPENING = 0.08  # the Franka hand's, as ACRONYM's files give every grasp
FINGERTIP_Z = 0.1034  # ACRONYM's hand base -> the fingertips (its published control points)
PAD_DEPTH = (0.0, 0.035)  # how far behind the fingertips the contacts lie (m)
DENSITY = 400.0  # kg/m^3 of the file's objects (mass = density x volume)
FRICTION = 1.0  # the file's object/friction


def log(msg: str) -> None:
    print(f"[bench_foreign_labels] {msg}", file=sys.stderr, flush=True)


def _pybullet_data() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def write_meshes(root: Path, names) -> dict:
    """The objects' meshes under ``root/meshes`` (moved where a translation is given): {name: dict}."""
    import trimesh

    out = {}
    (root / "meshes").mkdir(parents=True, exist_ok=True)
    for name, rel, scale, shift in OBJECTS:
        if name not in names:
            continue
        m = trimesh.load(_pybullet_data() / rel, force="mesh", process=False)
        m.apply_translation(np.asarray(shift, np.float64) / scale)
        dst = root / "meshes" / f"{name}.obj"
        m.export(dst)
        out[name] = {"file": f"meshes/{name}.obj", "path": str(dst), "scale": scale, "source": f"pybullet_data/{rel}",
                     "shift": list(shift)}
    return out


def sample_grasps(mesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` ACRONYM hand-base poses (n, 4, 4) in the mesh frame: a surface point, the opposite
    wall along the inward normal (closer than the full opening), x = closing axis, z = a random
    approach perpendicular to it, the contacts' midpoint a random pad depth behind the tips."""
    poses = []
    tries = 0
    while len(poses) < n and tries < 50:
        tries += 1
        pts, fi = mesh.sample(max(4 * n, 64), return_index=True, seed=int(rng.integers(2**31)))
        nrm = mesh.face_normals[fi]
        origins = pts - 1e-4 * nrm
        locs, ray_idx, _ = mesh.ray.intersects_location(origins, -nrm, multiple_hits=False)
        for li, ri in zip(locs, ray_idx):
            width = float(np.linalg.norm(li - pts[ri]))
            if not (0.005 < width < FULL_OPENING - 0.006):
                continue
            x = (li - pts[ri]) / width
            r = rng.normal(size=3)
            z = r - (r @ x) * x
            if np.linalg.norm(z) < 1e-6:
                continue
            z /= np.linalg.norm(z)
            y = np.cross(z, x)
            mid = 0.5 * (li + pts[ri])
            T = np.eye(4)
            T[:3, :3] = np.column_stack([x, y, z])
            T[:3, 3] = mid - (FINGERTIP_Z - rng.uniform(*PAD_DEPTH)) * z
            poses.append(T)
            if len(poses) == n:
                break
    return np.asarray(poses[:n], np.float64)


def _rot_z(theta: float) -> np.ndarray:
    R = np.eye(4)
    c, s = math.cos(theta), math.sin(theta)
    R[:2, :2] = [[c, -s], [s, c]]
    return R


def physical(mesh_path: str, scale: float, hulls_summary_file: str) -> dict:
    """The file's mass, centre of mass and inertia: the mesh's where it is closed, else the
    PyBullet reference's hulls' (DENSITY)."""
    import trimesh

    m = trimesh.load(mesh_path, force="mesh")
    m.apply_scale(scale)
    if not m.is_volume:
        from benchmarks.pybullet_reference import _read_obj_hulls

        parts = [trimesh.Trimesh(v, f) for v, f in _read_obj_hulls(Path(hulls_summary_file))]
        m = trimesh.util.concatenate(parts)
    m.density = DENSITY
    return {"mass": float(m.mass), "com": np.asarray(m.center_mass), "inertia": np.asarray(m.moment_inertia),
            "volume": float(m.volume)}


def _label_task(args):
    """Sample and label one object's grasps in PyBullet.  As ACRONYM's files, the file keeps only
    grasps whose approach is collision-free (PyBullet's kinematic approach check: a
    ``collision_at_start`` candidate is discarded and another drawn).  Returns the kept poses,
    [(outcome, fingers at the end)], the number discarded, hull info, physical values, s."""
    from benchmarks.pybullet_reference import PyBulletReference, RefSettings, object_hulls, protocol_from_project
    from graspkit.gripper import load_gripper
    import trimesh

    mesh, scale, n, seed = args
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    m = trimesh.load(mesh, force="mesh")
    m.apply_scale(scale)
    grip = load_gripper("franka_hand")
    settings = RefSettings()
    info = object_hulls(mesh, scale, settings)
    phys = physical(mesh, scale, info["file"])
    tcp = np.asarray(grip.tcp_at(FULL_OPENING), np.float64)
    kept, out, discarded = [], [], 0
    with PyBulletReference(grip, settings, protocol_from_project("free")) as ref:
        ref.set_object(mesh, scale, phys["mass"], phys["com"], phys["inertia"], FRICTION, np.eye(4))
        for _ in range(40):
            for T in sample_grasps(m, n, rng):
                hand = T @ _rot_z(-math.pi / 2)  # pybullet's panda_hand: fingers along its y axis
                r = ref.run(hand @ tcp, FULL_OPENING)
                if r.outcome == "collision_at_start":
                    discarded += 1
                    continue
                kept.append(T)
                out.append((r.outcome, int(r.fingers_at_end)))
                if len(kept) == n:
                    break
            if len(kept) == n:
                break
    return (np.asarray(kept), out, discarded, {k: v for k, v in info.items() if k != "hulls"},
            {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in phys.items()}, time.perf_counter() - t0)


def write_acronym(path: Path, poses, labels, mesh_file: str, scale: float, phys: dict) -> None:
    import h5py

    with h5py.File(path, "w") as f:
        f["grasps/transforms"] = poses
        f["grasps/qualities/flex/object_in_gripper"] = np.asarray(labels, np.int64)
        f["object/file"] = mesh_file
        f["object/scale"] = scale
        f["object/mass"] = phys["mass"]
        f["object/density"] = DENSITY
        f["object/friction"] = FRICTION
        f["object/com"] = np.asarray(phys["com"])
        f["object/inertia"] = np.asarray(phys["inertia"])
        f["object/volume"] = phys["volume"]
        f["gripper/type"] = "panda"
        f["gripper/configuration"] = np.array([FULL_OPENING / 2])


def run_label(files, mesh_root: Path, out: Path, workers: int) -> float:
    exe = Path(sys.executable).with_name("graspkit")
    cmd = [str(exe) if exe.exists() else sys.executable, *([] if exe.exists() else ["-m", "graspkit_cli.main"]),
           "label", *map(str, files), "--mesh-root", str(mesh_root), "--support", "free", "--workers", str(workers),
           "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t0


def agreement(pairs) -> dict:
    n = len(pairs)
    agree = sum(a == b for a, b in pairs)
    return {"n": n, "agree": agree, "agreement": round(agree / n, 4) if n else None}


def report(objs: dict, theirs: dict, ours: dict) -> dict:
    per_obj, all_pairs, nontrivial, by_label = {}, [], [], collections.defaultdict(list)
    conf = collections.Counter()
    for name in objs:
        t_out, t_lab = theirs[name]
        o_out, o_lab = ours[name]
        pairs = list(zip(t_lab, o_lab))
        per_obj[name] = agreement(pairs)
        all_pairs += pairs
        for to, oo, tl, ol in zip(t_out, o_out, t_lab, o_lab):
            conf[f"{to} -> {oo}"] += 1
            by_label["positive" if tl else "negative"].append((tl, ol))
            if oo != "collision_at_start":
                nontrivial.append((tl, ol))
    unstable = sum(o == "unstable" for name in objs for o in ours[name][0])
    return {"overall": agreement(all_pairs), "without_mujoco_collision_at_start": agreement(nontrivial),
            "by_pybullet_label": {k: agreement(v) for k, v in sorted(by_label.items())}, "per_object": per_obj,
            "unstable": unstable, "confusion_pybullet_to_mujoco": dict(sorted(conf.items()))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=None, help=f"grasps per object (default {GRASPS}, --quick {QUICK_GRASPS})")
    ap.add_argument("--objects", nargs="+", default=None, choices=[o[0] for o in OBJECTS])
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", type=Path, default=None, help="write the files and the label output here and keep them")
    ap.add_argument("--quick", action="store_true", help=f"{len(QUICK_OBJECTS)} objects, {QUICK_GRASPS} grasps each")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON to this file")
    a = ap.parse_args()
    names = a.objects or (QUICK_OBJECTS if a.quick else [o[0] for o in OBJECTS])
    n = a.grasps or (QUICK_GRASPS if a.quick else GRASPS)
    tmp = None
    if a.keep is None:
        tmp = Path(tempfile.mkdtemp(prefix="graspkit-foreign-"))
    work = a.keep or tmp
    work.mkdir(parents=True, exist_ok=True)
    try:
        t0 = time.perf_counter()
        objs = write_meshes(work / "root", names)
        log(f"sampling and labelling {n} grasps on each of {len(objs)} objects in PyBullet")
        # seeded by the source mesh: a moved copy gets the same grasps, moved with it
        tasks = [(o["path"], o["scale"], n, a.seed * 1000 + sum(o["source"].encode())) for o in objs.values()]
        t1 = time.perf_counter()
        if a.workers > 1:
            import multiprocessing as mp

            with ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as pool:
                done = list(pool.map(_label_task, tasks))
        else:
            done = list(map(_label_task, tasks))
        pybullet_s = time.perf_counter() - t1
        theirs, files, hull_info, poses = {}, [], {}, {}
        (work / "files").mkdir(exist_ok=True)
        for (name, o), (P, res, discarded, info, phys, _wall) in zip(objs.items(), done):
            outcomes = [r[0] for r in res]
            labels = [int(r[1] == 2) for r in res]
            theirs[name] = (outcomes, labels)
            poses[name] = P
            hull_info[name] = {"n_hulls": info.get("n_hulls"), "mass": round(phys["mass"], 4),
                               "grasps": len(P), "discarded_in_collision": discarded}
            f = work / "files" / f"{name}.h5"
            write_acronym(f, P, labels, o["file"], o["scale"], phys)
            files.append(f)
        log(f"PyBullet: {pybullet_s:.0f} s; running graspkit label --support free")
        label_out = work / "label"
        if label_out.exists():
            shutil.rmtree(label_out)
        label_s = run_label(files, work / "root", label_out, a.workers)
        import h5py

        ours = {}
        for name in objs:
            with h5py.File(label_out / f"{name}.h5", "r") as f:
                ours[name] = ([x.decode() if isinstance(x, bytes) else str(x) for x in f["graspkit/outcome"][()]],
                              [int(x) for x in f["grasps/qualities/flex/object_in_gripper"][()]])
        summary = json.loads((label_out / "label.json").read_text())
        rep = report(objs, theirs, ours)
        rep.update({
            "grasps": sum(len(p) for p in poses.values()), "objects": {k: {**v, **hull_info[k]} for k, v in objs.items()},
            "label_json_confusion": summary["totals"].get("confusion"),
            "pybullet_s": round(pybullet_s, 1), "label_s": round(label_s, 1),
            "wall_s": round(time.perf_counter() - t0, 1), "machine": machine(),
        })
        emit(rep, a.out)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
