"""``run_batch``: many objects through :func:`sim_eval.batch.pipeline.run_object`, resumable.

Results do not depend on the backend nor on the number of workers: every trial starts from a
reset state and the generator is seeded.  When there are fewer objects than workers, the spare
workers run trials of one object in parallel (``workers // n_objects`` trial processes each).
Every file is written atomically (:mod:`graspkit.fileio`); an object's results.json is written
last and marks it complete (see :mod:`sim_eval.batch.store` for the layout and the resume key).
"""
from __future__ import annotations

import logging
import math
import os
import sys
import time
import uuid
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

from graspkit.errors import InputError
from graspkit.fileio import atomic_write_json, check_out_dir

from sim_eval.batch.inputs import BatchObject
from sim_eval.batch.outlock import out_lock
from sim_eval.batch.report import write_summary
from sim_eval.batch.schedule import check_backend, check_count, run_jobs
from sim_eval.batch.store import complete_record, object_digest, prepare_object_dir, result_key, store_outcome
from sim_eval.batch.task import error_record

log = logging.getLogger(__name__)

__all__ = ["BATCH_VERSION", "BatchResult", "run_batch"]

BATCH_VERSION = 2


@dataclass
class BatchResult:
    out: Path
    records: list[dict]
    skipped: list[str] = field(default_factory=list)
    wall_time: float = 0.0

    @property
    def failed(self) -> list[str]:
        """Objects that raised an error."""
        return [r["object"] for r in self.records if r.get("status") != "ok"]

    @property
    def without_grasp(self) -> list[str]:
        """Objects that ran but have no confirmed grasp."""
        return [r["object"] for r in self.records if r.get("status") == "ok" and r.get("best_rank") is None]


def _job_configs(n_sample: int, gripper) -> dict:
    from sim_eval.physics.config import GraspTrialCfg
    from sim_eval.batch.pipeline import generator_cfg

    return {"generator": generator_cfg(n_sample, gripper).to_dict(), "trial": GraspTrialCfg().to_dict()}


def _check_batch_args(objects, workers, top_k, n_sample, timeout, backend) -> None:
    """The arguments :func:`run_batch` checks before it touches anything."""
    check_count(workers, "workers")
    check_count(top_k, "top_k")
    check_count(n_sample, "n_sample")
    if timeout is not None and not timeout > 0:
        raise InputError(f"timeout must be a positive number of seconds, got {timeout!r}")
    check_backend(backend)
    if not objects:
        raise InputError("the batch has no object")


def _batch_settings(grip, top_k: int, n_sample: int, approach: list[float], workers: int, procs: int,
                    robot_cache_warned: bool) -> dict:
    """The fields every object's job shares."""
    configs = _job_configs(n_sample, grip)
    return {"gripper": str(grip.source), "gripper_name": grip.name, "gripper_sha256": grip.digest,
            "top_k": top_k, "n_sample": n_sample, "approach": approach,
            "trial_workers": max(1, workers // procs), "torch_threads": max(1, (os.cpu_count() or 1) // procs),
            "cache_dir": os.environ.get("GRASPKIT_CACHE_DIR"), "configs": configs,
            "log_level": logging.getLogger().getEffectiveLevel(), "robot_cache_warned": robot_cache_warned}


def _obstacle_settings(obstacles) -> dict:
    """The static obstacles of every job (mesh files, world frame): resolved, each readable as a
    mesh, with their digests (the resume key)."""
    if not obstacles:
        return {}
    from graspkit import load_mesh
    from graspkit.paths import require_file

    paths = []
    for o in obstacles:
        path = Path(o).expanduser().resolve()
        require_file(path, "obstacle mesh")
        load_mesh(path)  # a MeshError here, before any object
        paths.append(path)
    return {"obstacles": [str(p) for p in paths], "obstacles_sha256": [object_digest(p) for p in paths]}


def _robot_settings(robot, robot_base, robot_seed, grip, reach_weight: float = 1.0) -> dict:
    """The arm-in-the-loop fields of every job (none without ``robot``), checked: the URDF loads
    with the gripper's root link on an arm, base and seed fit it; the URDF's digest covers its meshes."""
    if robot is None:
        given = [n for n, v in (("robot_base", robot_base), ("robot_seed", robot_seed)) if v is not None]
        if given or reach_weight != 1.0:
            raise InputError(f"{', '.join(given) or 'reach_weight'} without a robot: they set up the arm in the loop "
                             "(give robot=URDF, --robot)")
        return {}
    if robot_base is None:
        raise InputError("with a robot, say where its base stands: robot_base (x, y, z, yaw), --robot-base X Y Z YAW "
                         "(each object rests at the origin)")
    from sim_eval.arm.rank import check_reach_weight

    reach_weight = check_reach_weight(reach_weight)
    from graspkit.paths import require_file
    from sim_eval.arm.ik import load_arm

    path = Path(robot).expanduser().resolve()
    require_file(path, "robot URDF")
    base = [float(v) for v in robot_base]
    if len(base) != 4 or not all(math.isfinite(v) for v in base):
        raise InputError(f"robot_base must be 4 finite numbers (x, y, z, yaw), got {robot_base!r}")
    if not grip.root_link:
        raise InputError(f"gripper {grip.name!r} names no root_link: with --robot give the gripper.yaml that "
                         "`graspkit gripper init ROBOT.urdf --root-link HAND_ROOT` writes for the hand in the robot")
    arm = load_arm(path, grip.root_link)
    seed = None if robot_seed is None else [float(v) for v in robot_seed]
    if seed is not None:
        from sim_eval.arm.ik import check_seed

        check_seed(arm, seed)
    return {"robot": str(path), "robot_sha256": object_digest(path), "robot_base": base, "robot_seed": seed,
            "reach_weight": float(reach_weight)}


def _write_batch_json(out: Path, run_id: str, grip, top_k: int, n_sample: int, approach: list[float],
                      rerun: bool, timeout: float | None, objects: Sequence[BatchObject]) -> None:
    atomic_write_json(out / "batch.json", {
        "version": BATCH_VERSION, "run_id": run_id, "gripper": grip.name, "gripper_file": str(grip.source),
        "gripper_sha256": grip.digest, "top_k": top_k, "n_sample": n_sample, "approach": approach,
        "rerun": rerun, "timeout": timeout, "objects": [asdict(o) for o in objects]})


def _batch_jobs(objects: Sequence[BatchObject], settings: dict, run_id: str, out: Path, resume: bool,
                rerun: bool) -> tuple[list, list[str], list[tuple[int, dict, Path]], list[str]]:
    """Each object's job, resume key and folder: ``(records, keys, pending, skipped)``,
    ``records`` holding the records of the objects already complete (``resume``, named in
    ``skipped``) and None for those in ``pending``."""
    records: list[dict | None] = [None] * len(objects)
    keys: list[str] = []
    pending: list[tuple[int, dict, Path]] = []
    skipped: list[str] = []
    for i, obj in enumerate(objects):
        try:
            digest = object_digest(obj.path)
        except OSError as exc:  # the task reports the real error
            digest = f"unreadable: {exc}"
        job = {"mesh": obj.path, "scale": obj.scale, "name": obj.name, "object_sha256": digest,
               "recording_id": f"graspkit/{run_id}/{obj.name}", **settings}
        keys.append(result_key(job))
        odir = prepare_object_dir(out, obj.name)  # a symlinked folder is replaced before anything reads it
        rec = complete_record(odir, keys[i], rerun) if resume else None
        if rec is not None:
            records[i] = rec
            skipped.append(obj.name)
        else:
            pending.append((i, job, odir))
    return records, keys, pending, skipped


def _progress_output(progress: bool | None, total: int, initial: int):
    """``(bar, line)``: a tqdm bar when progress is shown and stderr is a terminal (else None),
    and the function writing one line on stderr (through the bar where there is one)."""
    enabled = progress is None or bool(progress)
    bar = None
    if enabled and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, initial=initial, unit="obj", desc="evaluate", dynamic_ncols=True,
                   bar_format="{desc} {n_fmt}/{total_fmt} |{bar}| {elapsed}<{remaining} {postfix}")

    def line(msg: str) -> None:
        if bar is not None:
            bar.write(msg, file=sys.stderr)
        elif enabled:
            print(msg, file=sys.stderr, flush=True)

    return bar, line


def _batch_callbacks(records: list, keys: list[str], bar, line):
    """The scheduler's ``on_start`` and ``on_done``: a finished object's outcome is stored in
    its folder and its record put in ``records``, and the bar or a line tells of it."""
    current: dict[int, str] = {}

    def on_start(idx, job):
        current[idx] = job["name"]
        if bar is not None:
            bar.set_postfix_str(", ".join(current.values())[:60])

    def on_done(idx, job, odir, outcome):
        current.pop(idx, None)
        if outcome[0] != "ok":
            _, kind, message, tb = outcome
            outcome = ("error", error_record(job, kind, message), tb)
            log.info("%s failed: %s: %s", job["name"], kind, message)
        records[idx] = rec = store_outcome(odir, outcome, keys[idx])
        if rec["status"] != "ok":
            status = f"FAILED ({rec['error']['type']}: {rec['error']['message']})"
        else:
            c = rec["counts"]
            status = f"{c['successes']}/{c['trials']} trials held, best rank {rec['best_rank']}"
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(", ".join(current.values())[:60])
            if rec["status"] != "ok":
                line(f"{job['name']}: {status}")
        else:
            line(f"[{sum(r is not None for r in records)}/{len(records)}] {job['name']}: {status}")

    return on_start, on_done


def run_batch(objects: Sequence[BatchObject], out: str | os.PathLike, *, gripper: str = "franka_hand",
              top_k: int = 10, n_sample: int = 20000, approach: Sequence[float] = (0.0, 0.0, -1.0),
              workers: int = 1, backend: str = "local", timeout: float | None = None, resume: bool = False,
              rerun: bool = False, progress: bool | None = None, robot: str | os.PathLike | None = None,
              robot_base: Sequence[float] | None = None, robot_seed: Sequence[float] | None = None,
              reach_weight: float = 1.0, obstacles: Sequence[str | os.PathLike] = ()) -> BatchResult:
    """Evaluate ``objects`` into ``out``; never raises for one bad object: its results.json
    holds ``"status": "error"`` and the error.  ``progress`` None: a bar when stderr is a
    terminal, else one line per object on stderr; False: nothing.  ``robot``, ``robot_base``,
    ``robot_seed``, ``reach_weight``: the arm in the loop (docs/design.md); ``obstacles``: mesh
    files of static obstacles in the world where each object rests at the origin (a shelf)."""
    from graspkit.gripper import load_gripper

    _check_batch_args(objects, workers, top_k, n_sample, timeout, backend)
    from graspkit.arrays import as_direction

    approach = [float(a) for a in as_direction(approach, "approach").tolist()]
    t0 = time.perf_counter()
    out = check_out_dir(out)
    grip = load_gripper(gripper)  # fails early on a bad gripper
    from sim_eval.physics.scene import check_gripper, robot_cache_usable

    check_gripper(grip)  # ... and on one MuJoCo cannot simulate, before any object is touched
    robot_cache_warned = not robot_cache_usable()  # check_gripper said so: the workers need not repeat it
    arm = _robot_settings(robot, robot_base, robot_seed, grip, reach_weight)  # a bad robot is a bad argument, before any object
    arm.update(_obstacle_settings(obstacles))
    out.mkdir(parents=True, exist_ok=True)
    with out_lock(out, "graspkit evaluate"):  # one run at a time in --out
        procs = min(workers, len(objects))
        run_id = uuid.uuid4().hex[:12]
        settings = _batch_settings(grip, top_k, n_sample, approach, workers, procs, robot_cache_warned)
        settings.update(arm)
        _write_batch_json(out, run_id, grip, top_k, n_sample, approach, rerun, timeout, objects)
        records, keys, pending, skipped = _batch_jobs(objects, settings, run_id, out, resume, rerun)
        bar, line = _progress_output(progress, len(objects), len(skipped))
        if skipped:
            line(f"resume: {len(skipped)} object(s) already complete, skipped")
        on_start, on_done = _batch_callbacks(records, keys, bar, line)
        try:
            if pending:
                run_jobs(pending, backend, procs, timeout, rerun, on_start, on_done)
        finally:
            if bar is not None:
                bar.close()
        final = [r for r in records if r is not None]
        write_summary(out, final)
        return BatchResult(out, final, skipped, time.perf_counter() - t0)
