"""``graspkit label``: simulation labels for grasps from any source.

Each input file (ACRONYM h5, GraspGen JSON, graspkit's own h5/JSON/npz: :mod:`.grasp_files`) is
one task of the batch scheduler (local processes or Ray, failure-isolated, ``--resume``): its
object is loaded at the file's scale, every grasp is run through the dataset trial
(:meth:`GraspTrialCfg.dataset`, ``support`` ``"free"`` by default: the object floating weightless
until the fingers have closed, as ACRONYM-style simulators judge grasps from every direction) at the
opening the file gives (the gripper's full opening where it gives none), and optionally ``K``
perturbed re-runs give each grasp a robustness fraction.

Layout::

    OUT/<name>.h5            every input grasp, in the input's order, in the dataset layout:
                             grasps/transforms (the gripper's file frame, as read),
                             grasps/qualities/flex/object_in_gripper (our label),
                             graspkit/grasp_frames, open_length, outcome, success, robustness,
                             input_label (the input's own label, NaN: none), record
    OUT/label.json           settings, every input with its status, totals
    OUT/label_summary.md     per file: outcomes, agreement and confusion with the input labels
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from graspkit.errors import InputError
from graspkit.fileio import atomic_write_bytes, atomic_write_json, check_out_dir

from sim_eval.physics.config import SUPPORTS

log = logging.getLogger(__name__)

__all__ = ["LABEL_VERSION", "label_grasps", "label_task", "confusion"]

LABEL_VERSION = 1


def _file_key(job: dict) -> str:
    from sim_eval.physics.config import TRIAL_MODEL_VERSION

    payload = {"version": LABEL_VERSION, "model": TRIAL_MODEL_VERSION, "input": job["input_sha256"],
               "mesh": job["object_sha256"],
               "scale": job["scale"], "gripper": job["gripper_sha256"], "trial": job["trial_cfg"],
               "robustness": job["robustness"], "seed": job["seed"], "file_physics": job.get("file_physics", True)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def label_task(job: dict, obj_dir: str, rerun: bool = False) -> tuple[dict, dict]:
    """One input file's labels, in a worker: ``(record, arrays)`` (the scheduler's work
    function; ``rerun`` unused: labels record nothing)."""
    from graspkit import load_mesh
    from graspkit.gripper import load_gripper

    from sim_eval.physics.config import GraspTrialCfg
    from sim_eval.physics.perturb import PerturbationCfg, perturbation_draws, perturbed_poses
    from sim_eval.dataset.build import marginal_labels
    from sim_eval.physics.evaluator import GraspEvaluator, resting_pose
    from sim_eval.label.files import read_grasp_file
    from sim_eval.physics.trial import label_margins

    t0 = time.perf_counter()
    gs = read_grasp_file(job["input"], mesh=job["mesh"], scale=job["scale"])
    grip = load_gripper(job["gripper"])
    cfg = GraspTrialCfg(**job["trial_cfg"])
    physics = {}
    if job.get("file_physics", True):  # what the file's own simulator used for its object
        if gs.mass is not None:
            physics["object_mass"] = gs.mass
        if gs.friction is not None:
            physics["friction"] = gs.friction
        cfg = cfg.replace(**physics) if physics else cfg
    v, f = load_mesh(gs.mesh, gs.scale)
    v = v.double().numpy()
    pose = np.eye(4) if cfg.support == "free" else resting_pose(v)
    ev = GraspEvaluator(v, f.numpy(), gripper=grip, object_pose=pose, trial_cfg=cfg)
    n = len(gs)
    lo, hi = grip.opening_range
    W = np.full(n, hi) if gs.open_lengths is None else np.clip(gs.open_lengths, lo, hi)
    G = gs.grasp_frames if gs.grasp_frames is not None else grip.grasp_frames_from_file(gs.transforms, W)
    T = gs.transforms if gs.transforms is not None else grip.file_transforms(G, W)
    world = pose @ G
    workers = int(job.get("trial_workers", 1))
    t1 = time.perf_counter()
    results = ev.evaluate(world, W, workers=workers) if n else []
    robust = np.full(n, np.nan)
    K = int(job["robustness"])
    if K and n:
        d = perturbation_draws(n, K, PerturbationCfg(), int(job["seed"]))
        PP = perturbed_poses(np.repeat(world, K, 0), d["offset"].reshape(-1, 3), d["rotvec"].reshape(-1, 3))
        rr = ev.evaluate(PP, np.repeat(W, K), workers=workers, scales=d["scales"].reshape(-1, 2))
        robust = np.array([r.success for r in rr], float).reshape(n, K).mean(axis=1)

    def field(name):
        return np.array([getattr(r, name) for r in results], np.float64) if n else np.zeros(0)

    outcome = np.array([r.outcome for r in results], dtype="U24") if n else np.zeros(0, "U24")
    success = np.array([r.success for r in results], bool) if n else np.zeros(0, bool)
    held = np.array([bool(r.object_in_gripper) for r in results], bool) if n else np.zeros(0, bool)
    arrays = {"transforms": T, "grasp_frames": G, "open_length": W, "outcome": outcome, "success": success,
              "object_in_gripper": held, "lift_height": field("lift_height"), "robustness": robust,
              "input_label": gs.input_label, "margin": label_margins(results, cfg)}
    wall = time.perf_counter() - t1
    record = {"version": LABEL_VERSION, "object": job["name"], "input": str(gs.source), "format": gs.fmt,
              "mesh": str(gs.mesh), "mesh_ref": gs.mesh_ref, "scale": gs.scale, "grasps": n,
              "positives": int(held.sum()), "success": int(success.sum()),
              "marginal": int(marginal_labels(arrays["margin"], robust).sum()),
              "outcomes": {o: int(c) for o, c in zip(*np.unique(outcome, return_counts=True))} if n else {},
              "label_name": gs.label_name, "support": cfg.support, "robustness_trials": K,
              "object_mass": float(ev.index.object_mass), "friction": float(cfg.friction),
              "physics_from_file": sorted(physics), "confusion": confusion(gs.input_label, held),
              "trials_per_s": (n * (1 + K)) / wall if wall > 0 and n else None,
              "timings": {"setup": round(t1 - t0, 3), "trials": round(wall, 3)}, "key": job["key"]}
    return record, arrays


def confusion(input_label: np.ndarray, ours: np.ndarray) -> dict | None:
    """Counts of (input label, our label) over the grasps whose input has a label, and the
    agreement; None where the input has no labels."""
    known = np.isfinite(input_label)
    if not known.any():
        return None
    a, b = input_label[known].astype(bool), np.asarray(ours, bool)[known]
    return {"n": int(known.sum()), "agreement": float(np.mean(a == b)),
            "input_1_ours_1": int((a & b).sum()), "input_1_ours_0": int((a & ~b).sum()),
            "input_0_ours_1": int((~a & b).sum()), "input_0_ours_0": int((~a & ~b).sum())}


def _write_h5(path: Path, record: dict, arrays: dict, grip) -> None:
    import h5py

    from sim_eval.dataset.io import json_default

    str_dt = h5py.string_dtype()
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    files = grip.files
    try:
        with h5py.File(tmp, "w") as f:
            f["grasps/transforms"] = np.asarray(arrays["transforms"], np.float64).reshape(-1, 4, 4)
            f["grasps/qualities/flex/object_in_gripper"] = arrays["object_in_gripper"].astype(np.int8)
            f.create_dataset("object/file", data=record["mesh_ref"], dtype=str_dt)
            f["object/scale"] = np.asarray(record["scale"], np.float64)
            f["object/mass"] = record["object_mass"]
            f.create_dataset("gripper/type", data=files.gripper_type, dtype=str_dt)
            f["gripper/configuration"] = np.asarray(files.configuration, np.float64)
            g = "graspkit/"
            f[g + "grasp_frames"] = np.asarray(arrays["grasp_frames"], np.float64).reshape(-1, 4, 4)
            f.create_dataset(g + "outcome", data=np.array(arrays["outcome"], dtype=object), dtype=str_dt)
            for key in ("open_length", "success", "robustness", "margin", "lift_height", "input_label"):
                f[g + key] = arrays[key]
            f.create_dataset(g + "gripper_yaml", data=grip.yaml_text, dtype=str_dt)
            f.create_dataset(g + "record", data=json.dumps(record, default=json_default), dtype=str_dt)
            f.attrs["frames"] = (f"grasps/transforms: the gripper's file frame ({files.convention}: {files.note or 'see its gripper.yaml'}) "
                                 "in the object's mesh frame; graspkit/grasp_frames: the grasp frame (pad middle, "
                                 "x = closing axis, z = approach) at graspkit/open_length")
            f.attrs["key"] = record["key"]
            f.attrs["source"] = f"graspkit label (MuJoCo, support {record['support']}) of {record['input']}"
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _complete(path: Path, key: str) -> dict | None:
    from sim_eval.label.files import rigid_problem

    if not path.is_file() or path.is_symlink():
        return None
    try:
        import h5py

        with h5py.File(path, "r") as f:
            if f.attrs.get("key") != key:
                return None
            rec = json.loads(f["graspkit/record"][()])
            n = int(rec["grasps"])
            T, G = f["grasps/transforms"][()], f["graspkit/grasp_frames"][()]
            held = f["grasps/qualities/flex/object_in_gripper"][()]
            outcome = f["graspkit/outcome"][()]
        if len(T) != n or len(G) != n or rigid_problem(T) or rigid_problem(G) or held.shape != (n,):
            return None
        if int(held.sum()) != rec["positives"] or len(outcome) != n:
            return None
    except Exception:  # unreadable or damaged: labelled again
        return None
    return rec


def _summary(records: list[dict], totals: dict) -> str:
    lines = ["# graspkit label", "",
             f"{totals['files']} file(s), {totals['grasps']} grasps: {totals['positives']} with the object in the "
             f"gripper after the trial ({totals['failed']} file(s) failed); {totals['marginal']} labels are marginal "
             "(graspkit/margin within 0.25 of the thresholds, or a robustness between 0 and 1).", ""]
    c = totals.get("confusion")
    if c:
        lines += [f"Agreement with the inputs' own labels: **{c['agreement'] * 100:.1f} %** of {c['n']} labelled grasps.",
                  "", "| input \\ ours | 1 | 0 |", "|---|---|---|",
                  f"| 1 | {c['input_1_ours_1']} | {c['input_1_ours_0']} |",
                  f"| 0 | {c['input_0_ours_1']} | {c['input_0_ours_0']} |", ""]
    lines += ["| file | format | grasps | ours 1 | outcomes | agreement |", "|---|---|---|---|---|---|"]
    for r in records:
        if r.get("status") == "error":
            lines.append(f"| {r['object']} | | | | failed: {r['error']['type']}: {r['error']['message']} | |")
            continue
        conf = r.get("confusion")
        agree = f"{conf['agreement'] * 100:.1f} % of {conf['n']}" if conf else "(no input labels)"
        outs = ", ".join(f"{k} {v}" for k, v in sorted(r["outcomes"].items()))
        lines.append(f"| {r['object']} | {r['format']} | {r['grasps']} | {r['positives']} | {outs} | {agree} |")
    return "\n".join(lines) + "\n"


def _check_label_args(inputs, support: str, backend: str, workers) -> None:
    """The arguments :func:`label_grasps` checks before it reads anything."""
    from sim_eval.batch.schedule import check_backend, check_count

    if support not in SUPPORTS:
        raise InputError(f"support must be one of {SUPPORTS}, got {support!r}")
    check_backend(backend)
    check_count(workers, "workers")
    if not inputs:
        raise InputError("no grasp file to label")


def _output_names(sets) -> list[str]:
    """One output name per grasp file: its safe stem, with a digest of its path where two
    stems agree (case-insensitively)."""
    from sim_eval.batch.inputs import safe_name

    names, seen = [], set()
    for gs in sets:
        name = safe_name(gs.source.stem)
        if name.lower() in seen:
            name = f"{name[:70]}-{hashlib.sha256(str(gs.source.resolve()).encode()).hexdigest()[:8]}"
        seen.add(name.lower())
        names.append(name)
    return names


def _label_settings(grip, cfg, robustness: int, seed: int, file_physics: bool, workers: int, procs: int) -> dict:
    """The fields every file's job shares."""
    return {"task": "label", "gripper": str(grip.source), "gripper_sha256": grip.digest,
            "trial_cfg": cfg.to_dict(), "robustness": int(robustness), "seed": int(seed),
            "file_physics": bool(file_physics),
            "trial_workers": max(1, workers // procs), "cache_dir": os.environ.get("GRASPKIT_CACHE_DIR"),
            "log_level": logging.getLogger().getEffectiveLevel(),
            "approach": [0.0, 0.0, -1.0], "top_k": 0, "n_sample": 0}  # the batch task's fields, unused


def _label_jobs(sets, names: list[str], settings: dict, out: Path, resume: bool) -> tuple[list, list]:
    """Each file's job with its resume key: ``(records, pending)``, ``records`` holding the
    records of the files already labelled (``resume``) and None for those in ``pending``."""
    from sim_eval.batch.store import file_digest, object_dir

    records: list[dict | None] = [None] * len(sets)
    pending = []
    for i, (gs, name) in enumerate(zip(sets, names)):
        job = {"input": str(gs.source), "mesh": str(gs.mesh), "scale": gs.scale, "name": name,
               "input_sha256": file_digest(gs.source), "object_sha256": file_digest(gs.mesh), **settings}
        job["key"] = _file_key(job)
        rec = _complete(out / f"{name}.h5", job["key"]) if resume else None
        if rec is not None:
            records[i] = rec
        else:
            pending.append((i, job, object_dir(out, name)))
    return records, pending


def _label_callbacks(out: Path, grip, records: list, say):
    """The scheduler's ``on_start`` and ``on_done``: a finished file's h5 is written and its
    record (or its error) put in ``records``, and a line said."""
    def on_start(idx, job):
        log.info("label: %s started", job["name"])

    def on_done(idx, job, obj_dir, outcome):
        if outcome[0] == "ok":
            _, rec, arrays = outcome
            _write_h5(out / f"{job['name']}.h5", rec, arrays, grip)
            records[idx] = rec
            conf = rec.get("confusion")
            detail = (f"{rec['grasps']} grasps, {rec['positives']} held"
                      + (f", {conf['agreement'] * 100:.1f} % agree with the input" if conf else ""))
        else:
            _, kind, message, _tb = outcome
            records[idx] = {"object": job["name"], "input": job["input"], "status": "error",
                            "error": {"type": kind, "message": message}}
            detail = f"failed: {kind}: {message}"
        say(f"[{sum(r is not None for r in records)}/{len(records)}] {job['name']}: {detail}")

    return on_start, on_done


def _pooled_confusion(done: list[dict]) -> dict | None:
    """The confusion counts summed over the files with input labels, and their agreement."""
    both = [r["confusion"] for r in done if r.get("confusion")]
    if not both:
        return None
    keys = ("input_1_ours_1", "input_1_ours_0", "input_0_ours_1", "input_0_ours_0")
    conf = {k: sum(c[k] for c in both) for k in keys}
    conf["n"] = sum(c["n"] for c in both)
    conf["agreement"] = (conf["input_1_ours_1"] + conf["input_0_ours_0"]) / conf["n"]
    return conf


def _label_totals(records: list, t0: float) -> dict:
    """label.json's totals; a file with an error record (or none) counts as failed."""
    done = [r for r in records if r and r.get("status") != "error"]
    return {"files": len(records), "failed": len(records) - len(done), "grasps": sum(r["grasps"] for r in done),
            "positives": sum(r["positives"] for r in done), "marginal": sum(r.get("marginal", 0) for r in done),
            "outcomes": {o: sum(r["outcomes"].get(o, 0) for r in done)
                         for o in sorted({o for r in done for o in r["outcomes"]})},
            "confusion": _pooled_confusion(done), "wall_s": round(time.perf_counter() - t0, 2)}


def _write_label_json(out: Path, grip, cfg, robustness: int, file_physics: bool, names: list[str], sets,
                      final: list[dict], totals: dict) -> None:
    atomic_write_json(out / "label.json", {
        "version": LABEL_VERSION, "gripper": grip.name, "gripper_file": str(grip.source),
        "gripper_sha256": grip.digest, "file_frame": grip.files.convention, "support": cfg.support,
        "trial_cfg": cfg.to_dict(), "robustness": int(robustness), "file_physics": bool(file_physics),
        "inputs": [{"name": n, "input": str(gs.source), "format": gs.fmt, "mesh": str(gs.mesh),
                    "status": "error" if r.get("status") == "error" else "ok", "error": r.get("error"),
                    "file": f"{n}.h5" if r.get("status") != "error" else None}
                   for n, gs, r in zip(names, sets, final)],
        "totals": totals})


def label_grasps(inputs: Sequence[str | os.PathLike], out: str | os.PathLike, *, mesh_root=None, mesh=None,
                 scale=None, gripper: str = "franka_hand", support: str = "free", robustness: int = 0,
                 seed: int = 0, workers: int = 1, backend: str = "local", timeout: float | None = None,
                 resume: bool = False, progress: bool | None = None, trial_cfg=None,
                 file_physics: bool = True) -> dict:
    """Label every grasp of ``inputs`` (files, see :mod:`.grasp_files`) into ``out``; returns
    ``{"records": [...], "totals": {...}, "failed": [...]}``.  Every file is read and checked
    before any trial (a bad file is an :class:`InputError`); a file that fails in simulation is
    recorded with its error and the rest go on.  ``file_physics``: where a file states its
    object's mass or friction (ACRONYM's ``object/mass``, ``object/friction``), the trials use
    them instead of the trial configuration's density and friction (the labels being compared
    were simulated with them); the record names which were taken (``physics_from_file``)."""
    from graspkit.gripper import load_gripper

    from sim_eval.batch.outlock import out_lock
    from sim_eval.batch.report import line_printer
    from sim_eval.batch.schedule import run_jobs
    from sim_eval.physics.config import GraspTrialCfg
    from sim_eval.label.files import read_grasp_file
    from sim_eval.physics.scene import check_gripper

    _check_label_args(inputs, support, backend, workers)
    out = check_out_dir(out)
    grip = load_gripper(gripper)
    check_gripper(grip)
    cfg = trial_cfg if trial_cfg is not None else GraspTrialCfg.dataset(support=support)
    sets = [read_grasp_file(p, mesh_root=mesh_root, mesh=mesh, scale=scale) for p in inputs]  # all checked first
    names = _output_names(sets)
    out.mkdir(parents=True, exist_ok=True)
    with out_lock(out, "graspkit label"):
        t0 = time.perf_counter()
        procs = min(workers, len(sets))
        settings = _label_settings(grip, cfg, robustness, seed, file_physics, workers, procs)
        records, pending = _label_jobs(sets, names, settings, out, resume)
        say = line_printer(progress)
        if len(sets) - len(pending):
            say(f"resume: {len(sets) - len(pending)} file(s) already labelled, skipped")
        on_start, on_done = _label_callbacks(out, grip, records, say)
        if pending:
            run_jobs(pending, backend, procs, timeout, False, on_start, on_done, scratch=True, work=label_task)
        totals = _label_totals(records, t0)
        final = [r if r else {} for r in records]
        _write_label_json(out, grip, cfg, robustness, file_physics, names, sets, final, totals)
        atomic_write_bytes(out / "label_summary.md", _summary(final, totals).encode())
    return {"records": final, "totals": totals, "failed": [r["object"] for r in final if r.get("status") == "error"]}
