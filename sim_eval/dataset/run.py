"""``graspkit dataset``: many objects into ``DIR``, resumable and failure-isolated like
``graspkit evaluate`` (the same scheduler: child processes or Ray tasks).

Trials are scheduled, not objects: each object first runs as a *plan* task (its candidates and
selection, :func:`~sim_eval.dataset.build.plan_object_dataset`, kept in its scratch folder),
then its grasps are split into chunks of trials that any worker takes
(:func:`~sim_eval.dataset.build.run_dataset_trials`), chunks of earlier objects first, plans of
later objects while the queue has no chunk; the driver puts the parts together
(:func:`~sim_eval.dataset.build.finish_object_dataset`) and writes the object's files.  Every
trial starts from a reset state, so the files are the same for any number of workers.

Layout::

    DIR/dataset.json                 settings, the objects in input order, each one's status
    DIR/<object>.h5                  ACRONYM layout + graspkit's groups (sim_eval.dataset.io)
    DIR/<object>.json                the same grasps, GraspGen-style
    DIR/dataset_summary.md, .png     per object and total: grasps, positives, negatives,
                                     directions covered, robustness histogram, time
    DIR/objects/<object>/            scratch of a running object (its plan.pkl, temporary files)

An object is complete for ``--resume`` when its h5 file's ``key`` attribute equals the key of
the job now asked for (object content, scale, gripper digest, dataset and trial settings).
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from graspkit.errors import InputError
from graspkit.fileio import atomic_write_json, check_out_dir

log = logging.getLogger(__name__)

__all__ = ["DATASET_VERSION", "dataset_task", "dataset_plan_task", "dataset_chunk_task", "run_dataset",
           "DatasetResult", "chunk_size"]

PLAN_FILE = "plan.pkl"

DATASET_VERSION = 3  # 2: wide pair cone for objects short of candidates, depth jitter, object spin limit;
# 3: NaN where a motion was not measured, MuJoCo's mass properties, repeats over every group, welded STL


def _configs(job: dict):
    from sim_eval.dataset.build import DatasetCfg
    from sim_eval.physics.config import GraspTrialCfg

    cfg = DatasetCfg(**{k: tuple(v) if isinstance(v, list) else v for k, v in job["dataset_cfg"].items()})
    return cfg, GraspTrialCfg(**job["trial_cfg"])


def _object_fields(job: dict, scale) -> dict:
    return dict(object=job["name"], mesh=job["mesh"], scale=scale if np.isscalar(scale) else list(map(float, scale)),
                status="ok", key=job["key"])


def dataset_task(job: dict, obj_dir: str, rerun: bool = False) -> tuple[dict, dict]:
    """One object's whole dataset in one worker: ``(record, arrays)`` (a work function of the
    scheduler; ``rerun`` is the batch's recording flag, unused: datasets record nothing)."""
    from graspkit.gripper import load_gripper

    from sim_eval.batch.pipeline import load_object
    from sim_eval.dataset.build import build_object_dataset

    v, f, scale = load_object(job["mesh"], job["scale"])
    cfg, trial = _configs(job)
    record, arrays = build_object_dataset(v, f, load_gripper(job["gripper"]), cfg, trial_cfg=trial,
                                          workers=int(job.get("trial_workers", 1)))
    record.update(_object_fields(job, scale))
    return record, arrays


def dataset_plan_task(job: dict, obj_dir: str, rerun: bool = False) -> tuple[dict, dict]:
    """An object's plan in a worker (candidates, selection, perturbations, mass properties),
    written to ``obj_dir/plan.pkl`` for its chunks: ``({"grasps", "plan_file", "scale"}, {})``."""
    import pickle

    from graspkit.fileio import atomic_write_bytes
    from graspkit.gripper import load_gripper

    from sim_eval.batch.pipeline import load_object
    from sim_eval.dataset.build import object_physics, plan_evaluator, plan_object_dataset

    t0 = time.perf_counter()
    v, f, scale = load_object(job["mesh"], job["scale"])
    cfg, trial = _configs(job)
    plan = plan_object_dataset(v, f, load_gripper(job["gripper"]), cfg, trial_cfg=trial)
    physics = object_physics(plan.V, plan.F, plan_evaluator(plan, 0))  # also: the scene compiles
    path = Path(obj_dir) / PLAN_FILE
    atomic_write_bytes(path, pickle.dumps({"plan": plan, "physics": physics}, protocol=pickle.HIGHEST_PROTOCOL))
    return {"grasps": len(plan.P), "plan_file": str(path), "scale": scale, "seconds": time.perf_counter() - t0}, {}


def dataset_chunk_task(job: dict, obj_dir: str, rerun: bool = False) -> tuple[dict, dict]:
    """Trials ``job["start"]:job["stop"]`` of an object's plan, in a worker: ``(part, {})``."""
    import pickle

    from sim_eval.dataset.build import run_dataset_trials

    plan = pickle.loads(Path(job["plan_file"]).read_bytes())["plan"]
    return run_dataset_trials(plan, range(int(job["start"]), int(job["stop"]))), {}


def chunk_size(grasps: int, robustness: int, workers: int) -> int:
    """Grasps per chunk of trials: a few chunks per worker for an object (so that its last chunk
    does not run alone), at most ~250 trials each (a few seconds) and at least 25 (the scene is
    compiled once per chunk: 0.1-0.3 s)."""
    per_trial = 1 + max(0, int(robustness))
    n = math.ceil(grasps / max(1, 2 * workers))
    return int(max(1, min(grasps, max(math.ceil(25 / per_trial), min(n, math.ceil(250 / per_trial))))))


class DatasetResult(dict):
    """``run_dataset``'s summary: ``records`` (one per object, input order), ``failed``, ``totals``."""


def _key(job: dict) -> str:
    from graspkit import __version__

    from sim_eval.physics.config import TRIAL_MODEL_VERSION

    payload = {"version": DATASET_VERSION, "graspkit": __version__, "model": TRIAL_MODEL_VERSION,
               "object": job["object_sha256"],
               "scale": job["scale"] if np.isscalar(job["scale"]) else list(job["scale"]),
               "gripper": job["gripper_sha256"], "dataset": job["dataset_cfg"], "trial": job["trial_cfg"],
               "object_file": os.path.relpath(Path(job["mesh"]).resolve(), job["object_root"])}  # written into the files
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def _transforms_ok(T: np.ndarray, n: int) -> bool:
    """``T`` holds ``n`` finite rigid 4x4 transforms (rotation orthonormal to 1e-4, det +1)."""
    T = np.asarray(T, dtype=np.float64)
    if n == 0:
        return T.size == 0  # (0, 4, 4) in an h5, [] in a JSON
    if T.shape != (n, 4, 4):
        return False
    from sim_eval.records.outputs import rigid_defects

    return bool(rigid_defects(T, ortho_atol=1e-4, det_atol=1e-4, bottom_atol=1e-8)[1].all())  # our float64 writes


def _complete(out: Path, name: str, key: str) -> dict | None:
    """The stored record of object ``name`` when every one of its outputs (``name.h5`` and
    ``name.json``) is there, loads, was made for ``key``, and holds what the record says: the
    recorded number of finite rigid transforms and the recorded positives (a file damaged in
    place, or one of the two missing, is computed again).  None otherwise."""
    h5_path, json_path = out / f"{name}.h5", out / f"{name}.json"
    if not (h5_path.is_file() and json_path.is_file()) or h5_path.is_symlink() or json_path.is_symlink():
        return None
    try:
        import h5py

        with h5py.File(h5_path, "r") as f:
            if f.attrs.get("key") != key:
                return None
            rec = json.loads(f["graspkit/record"][()])  # bytes or str: json reads both
            n, positives = int(rec["grasps"]), int(rec["positives"])
            success = np.asarray(f["graspkit/success"][()])
            held = np.asarray(f["grasps/qualities/flex/object_in_gripper"][()])
            outcomes = np.array([o.decode() if isinstance(o, bytes) else str(o) for o in f["graspkit/outcome"][()]])
            if not (_transforms_ok(f["grasps/transforms"][()], n) and _transforms_ok(f["graspkit/grasp_frames"][()], n)):
                return None
        if success.shape != (n,) or held.shape != (n,) or int(success.astype(bool).sum()) != positives:
            return None
        if not set(np.unique(held).tolist()) <= {0, 1}:
            return None
        if "object_in_gripper" in rec and int(held.sum()) != int(rec["object_in_gripper"]):
            return None  # ACRONYM's label, changed in place
        if outcomes.shape != (n,) or {o: int(c) for o, c in zip(*np.unique(outcomes, return_counts=True))} != rec.get("outcomes", {}):
            return None
        with open(json_path, encoding="utf-8") as fh:
            grasps = json.load(fh)["grasps"]
        if not _transforms_ok(grasps["transforms"], n) or sum(bool(x) for x in grasps["success"]) != positives:
            return None
    except Exception:  # unreadable or not ours: computed again
        return None
    return rec


def _check_dataset_args(objects, workers, backend: str, schedule: str) -> None:
    from sim_eval.batch.schedule import check_backend, check_count

    check_count(workers, "workers")
    check_backend(backend)
    if not objects:
        raise InputError("the dataset has no object")
    if schedule not in ("trials", "objects"):
        raise InputError(f"schedule must be 'trials' or 'objects', got {schedule!r}")


class _DatasetRun:
    """The driver's side of one ``run_dataset``: the jobs, what each finished task means for its
    object (a plan gives chunks, the last chunk finishes the object), the files, the totals."""

    def __init__(self, objects, out: Path, object_root: Path, grip, cfg, trial_cfg, workers: int, schedule: str,
                 progress):
        self.objects, self.out, self.object_root, self.grip = objects, out, object_root, grip
        self.cfg, self.trial_cfg, self.schedule = cfg, trial_cfg, schedule
        # chunks of one object's trials run side by side too; one task per object: at most one each
        self.procs = workers if schedule == "trials" else min(workers, len(objects))
        self.trial_workers = 1 if schedule == "trials" else max(1, workers // self.procs)
        self.records: list[dict | None] = [None] * len(objects)
        self.state: dict[int, dict] = {}  # per object: its plan, the parts of its trials, the first error
        self.show = progress is None or bool(progress)
        self.stats = {"done": 0, "trials": 0, "t": time.perf_counter()}

    def say(self, msg: str) -> None:
        if self.show:
            print(msg, file=sys.stderr, flush=True)

    def jobs(self, resume: bool) -> list:
        """The first task of every object not complete already (``--resume``)."""
        from sim_eval.batch.store import object_dir, object_digest

        cfg, grip = self.cfg, self.grip
        settings = {"task": "dataset", "gripper": str(grip.source), "gripper_name": grip.name, "gripper_sha256": grip.digest,
                    "dataset_cfg": cfg.to_dict(), "trial_cfg": self.trial_cfg.to_dict(), "object_root": str(self.object_root),
                    "trial_workers": self.trial_workers, "torch_threads": max(1, (os.cpu_count() or 1) // self.procs),
                    "cache_dir": os.environ.get("GRASPKIT_CACHE_DIR"), "log_level": logging.getLogger().getEffectiveLevel(),
                    # the batch task's fields, unused by the dataset task
                    "approach": [0.0, 0.0, -1.0], "top_k": cfg.grasps_per_object, "n_sample": cfg.n_sample}
        pending = []
        for i, obj in enumerate(self.objects):
            try:
                digest = object_digest(obj.path)
            except OSError as exc:
                digest = f"unreadable: {exc}"
            job = {"mesh": obj.path, "scale": obj.scale, "name": obj.name, "object_sha256": digest, **settings}
            job["key"] = _key(job)
            rec = _complete(self.out, obj.name, job["key"]) if resume else None
            if rec is not None:
                self.records[i] = rec
            elif self.schedule == "objects":
                pending.append((i, dict(job, stage="object", work=dataset_task), object_dir(self.out, obj.name)))
            else:  # its plan first; its chunks of trials once the plan says how many grasps
                pending.append((i, dict(job, stage="plan", work=dataset_plan_task, priority=(1, i)),
                                object_dir(self.out, obj.name)))
        self.stats["done"] = len(self.objects) - len(pending)
        if self.stats["done"]:
            self.say(f"resume: {self.stats['done']} object(s) already complete, skipped")
        return pending

    def on_start(self, idx, job) -> None:
        log.info("dataset: %s %s started", job["name"], job["stage"])

    def on_done(self, idx, job, obj_dir, outcome):
        """A task ended: a plan returns its object's chunks; the object's last task finishes it."""
        st = self.state.setdefault(idx, {"parts": [], "error": None, "left": 0})
        if outcome[0] != "ok":
            st["error"] = st["error"] or outcome
        elif job["stage"] == "object":
            st["whole"] = outcome[1:]
        elif job["stage"] == "plan":
            info = outcome[1]
            st.update(plan_file=info["plan_file"], scale=info["scale"])
            size = chunk_size(info["grasps"], self.cfg.robustness, self.procs)
            chunks = [(s, min(s + size, info["grasps"])) for s in range(0, info["grasps"], size)]
            st["left"] = len(chunks)
            if chunks:
                return [(idx, dict(job, stage="chunk", work=dataset_chunk_task, plan_file=info["plan_file"],
                                   start=a, stop=b, trial_workers=1, priority=(0, idx, c)), obj_dir)
                        for c, (a, b) in enumerate(chunks)]
        else:
            st["parts"].append(outcome[1])
        if job["stage"] == "chunk":
            st["left"] -= 1
        if st["left"] <= 0:
            self.finish_object(idx, job, st)
        return None

    def finish_object(self, idx, job, st) -> None:
        import pickle

        from sim_eval.dataset.build import finish_object_dataset

        obj = self.objects[idx]
        try:
            if st["error"] is None and "whole" in st:
                rec, arrays = st["whole"]
            elif st["error"] is None:
                saved = pickle.loads(Path(st["plan_file"]).read_bytes())
                rec, arrays = finish_object_dataset(saved["plan"], st["parts"], saved["physics"])
                rec.update(_object_fields(job, st["scale"]))
            if st["error"] is None:
                self.write_object(idx, rec, arrays)
        except Exception as exc:  # recorded like a worker's error; the other objects go on
            st["error"] = ("error", type(exc).__name__, str(exc), None)
        finally:
            if st.get("plan_file"):
                Path(st["plan_file"]).unlink(missing_ok=True)
        if st["error"] is not None:
            _, kind, message, _tb = st["error"]
            self.records[idx] = {"object": obj.name, "mesh": obj.path, "status": "error",
                                 "error": {"type": kind, "message": message}}
        self.report(idx)

    def write_object(self, idx: int, rec: dict, arrays: dict) -> None:
        from sim_eval.dataset.io import write_graspgen_json, write_object_h5

        obj = self.objects[idx]
        info = {"path": obj.path, "scale": rec["scale"]}
        write_object_h5(self.out / f"{obj.name}.h5", self.object_root, info, rec, arrays, self.grip)
        write_graspgen_json(self.out / f"{obj.name}.json", self.object_root, info, arrays, self.grip)
        self.records[idx] = rec
        self.stats["trials"] += rec["trials"]

    def report(self, idx: int) -> None:
        st, obj, r = self.stats, self.objects[idx], self.records[idx]
        st["done"] += 1
        dt = time.perf_counter() - st["t"]
        detail = (f"{r['grasps']} grasps ({r['positives']} positives), {r.get('trials_per_s') or 0:.1f} trials/s"
                  if r.get("status") == "ok" else f"failed: {r['error']['type']}: {r['error']['message']}")
        self.say(f"[{st['done']}/{len(self.objects)}] {obj.name}: {detail}; {st['done'] / max(dt, 1e-9) * 60:.1f} objects/min, "
                 f"{st['trials'] / max(dt, 1e-9):.1f} trials/s overall")

    def totals(self, wall: float, idle: float) -> dict:
        ok = [r for r in self.records if r and r.get("status") == "ok"]
        return {"objects": len(self.objects), "ok": len(ok), "failed": len(self.objects) - len(ok),
                "grasps": sum(r["grasps"] for r in ok), "positives": sum(r["positives"] for r in ok),
                "negatives": sum(r["negatives"] for r in ok), "trials": sum(r["trials"] for r in ok),
                "marginal": sum(r.get("marginal", 0) for r in ok),
                "objects_with_positives": sum(1 for r in ok if r["positives"] > 0),
                "objects_without_candidates": [r["object"] for r in ok if r["n_candidates"] == 0],
                "wall_s": round(wall, 2), "workers": self.procs, "worker_idle_s": idle}

    def write_index(self, totals: dict) -> None:
        from sim_eval.dataset.summary import write_summary

        grip = self.grip
        atomic_write_json(self.out / "dataset.json", {
            "version": DATASET_VERSION, "gripper": grip.name, "gripper_file": str(grip.source),
            "object_root": str(self.object_root), "file_frame": grip.files.convention,
            "gripper_sha256": grip.digest, "dataset_cfg": self.cfg.to_dict(), "trial_cfg": self.trial_cfg.to_dict(),
            "objects": [{"name": o.name, "path": o.path, "scale": o.scale if np.isscalar(o.scale) else list(o.scale),
                         "status": (r or {}).get("status"), "error": (r or {}).get("error"),
                         "file": f"{o.name}.h5" if (r or {}).get("status") == "ok" else None}
                        for o, r in zip(self.objects, self.records)],
            "totals": totals})
        write_summary(self.out, [r for r in self.records if r], totals)


def run_dataset(objects: Sequence, out: str | os.PathLike, *, gripper: str = "franka_hand", cfg=None, trial_cfg=None,
                workers: int = 1, backend: str = "local", timeout: float | None = None, resume: bool = False,
                progress: bool | None = None, object_root: str | os.PathLike | None = None,
                schedule: str = "trials") -> DatasetResult:
    """Build the dataset of ``objects`` (:class:`sim_eval.batch.inputs.BatchObject`) into ``out``.
    Never raises for one bad object: it is recorded with its error and left out of the files.
    ``schedule``: ``"trials"`` (plans, then chunks of trials any worker takes) or ``"objects"``
    (one task per object, as before; the benchmark's baseline).  The files are the same.
    ``gripper``: a shipped name, a gripper.yaml path or a loaded ``GripperDescription``."""
    from graspkit.gripper import GripperDescription, load_gripper

    from sim_eval.batch.outlock import out_lock
    from sim_eval.batch.schedule import run_jobs
    from sim_eval.dataset.build import DatasetCfg
    from sim_eval.physics.config import GraspTrialCfg
    from sim_eval.physics.scene import check_gripper

    _check_dataset_args(objects, workers, backend, schedule)
    cfg = DatasetCfg() if cfg is None else cfg
    trial_cfg = GraspTrialCfg.dataset() if trial_cfg is None else trial_cfg
    out = check_out_dir(out)
    grip = gripper if isinstance(gripper, GripperDescription) else load_gripper(gripper)  # resolved once, here
    check_gripper(grip)
    # object/file of every file is relative to this folder (the inputs' common folder unless given),
    # never to the output folder: the dataset can move, a reader joins it to its own object root
    if object_root is None:
        object_root = Path(os.path.commonpath([str(Path(o.path).resolve().parent) for o in objects]))
    object_root = Path(object_root).resolve()
    out.mkdir(parents=True, exist_ok=True)
    with out_lock(out, "graspkit dataset"):  # one run at a time in --out
        t0 = time.perf_counter()
        run = _DatasetRun(objects, out, object_root, grip, cfg, trial_cfg, workers, schedule, progress)
        pending = run.jobs(resume)
        sched = {"wall_s": 0.0, "idle_s": 0.0}
        if pending:
            sched = run_jobs(pending, backend, run.procs, timeout, False, run.on_start, run.on_done, scratch=True)
        totals = run.totals(time.perf_counter() - t0, sched["idle_s"])
        run.write_index(totals)
        records = run.records
        return DatasetResult(records=records, totals=totals,
                             failed=[r["object"] for r in records if r and r.get("status") != "ok"])
