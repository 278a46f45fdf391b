"""Batch evaluation: many objects through :func:`sim_eval.pipeline.run_object`, resumable.

Layout of an output folder (``graspkit evaluate PATH... --out DIR``)::

    DIR/batch.json              the batch: settings and the objects in input order
    DIR/<object>/results.json   run_object's record + "status" ("ok" | "error") and "error"
    DIR/<object>/grasps.npz     the tried grasps (poses, open_lengths, costs, success, outcomes)
    DIR/<object>/run.rrd        with --rerun
    DIR/<object>/traceback.txt  where the object failed with an exception
    DIR/summary.csv, summary.md, summary.png

Every file is written to a temporary ``*.tmp`` file in the same folder and renamed over the
target (``os.replace``), so a batch killed at any moment leaves either the old file or the new
one; an object's ``results.json`` is written last and marks it complete (``--resume`` skips an
object whose results.json says "ok" for the same settings and whose grasps.npz loads).

Backends (results do not depend on the backend nor on the number of workers; every trial starts
from a reset state and the generator is seeded):

* ``local`` (default): every object runs in its own child process (``forkserver`` start method,
  the heavy imports preloaded once), at most ``workers`` at a time; an object that exceeds
  ``timeout`` seconds or crashes its process is recorded with its error and the batch goes on.
  When there are fewer objects than workers, the spare workers run trials of one object in
  parallel (``workers // n_objects`` trial processes per object).
* ``ray``: the same per-object task as Ray tasks (``ray.init()`` is called when Ray is not
  initialised yet, with ``num_cpus=workers``); at most ``workers`` tasks are in flight, and a
  task past ``timeout`` is cancelled.  Results are written by the driver; ``--rerun`` files by
  the task (so a multi-machine cluster needs ``DIR`` on a shared file system).
"""
from __future__ import annotations

import csv
import glob
import io
import json
import logging
import math
import os
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

log = logging.getLogger(__name__)

__all__ = [
    "MESH_SUFFIXES", "BatchObject", "BatchResult", "collect_inputs", "read_scales", "run_batch",
    "write_summary", "plot_summary", "atomic_write_bytes", "atomic_write_json", "atomic_write_npz",
    "load_results",
]

BATCH_VERSION = 1
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".dae")
INPUT_SUFFIXES = MESH_SUFFIXES + (".urdf",)
#: the record fields that must match for ``resume`` to keep an object's result
RESUME_KEYS = ("mesh", "gripper", "approach")
RESUME_SETTINGS = ("top_k", "n_sample")


# --- atomic files ---------------------------------------------------------------------------
def _tmp_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_path(path)
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    return atomic_write_bytes(path, (json.dumps(obj, indent=1) + "\n").encode())


def atomic_write_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def remove_stale_tmp(folder: Path) -> int:
    """Delete ``*.tmp`` files left by a killed run under ``folder``; returns how many."""
    n = 0
    if folder.is_dir():
        for p in folder.rglob("*.tmp"):
            try:
                p.unlink()
                n += 1
            except OSError:  # pragma: no cover - raced with another process
                pass
    return n


# --- inputs ---------------------------------------------------------------------------------
@dataclass
class BatchObject:
    """One object of a batch: its input file, scale, and its folder name under the output."""

    name: str
    path: str
    scale: float | tuple = 1.0


def _parse_scale(text: str, where: str) -> float | tuple:
    try:
        vals = [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"{where}: scale {text!r} is not 1 or 3 numbers") from None
    if len(vals) not in (1, 3) or not all(math.isfinite(v) and v > 0 for v in vals):
        raise ValueError(f"{where}: scale {text!r} must be 1 or 3 positive numbers")
    return vals[0] if len(vals) == 1 else tuple(vals)


def read_scales(path: str | os.PathLike) -> dict[str, float | tuple]:
    """Read a scales file: CSV with a header holding ``object`` (or ``file``/``name``/``mesh``)
    and ``scale`` columns; a scale is one number or three separated by spaces.  Keys are taken
    as written (a file name, a stem, or a path relative to the CSV's folder)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scales file {str(path)!r} does not exist")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, float | tuple] = {}
    for i, row in enumerate(rows, start=2):
        row = {(k or "").strip().lower(): (v or "").strip() for k, v in row.items()}
        key = next((row[k] for k in ("object", "file", "name", "mesh") if row.get(k)), None)
        if key is None or "scale" not in row:
            raise ValueError(f"{path}:{i}: a scales file needs the columns 'object' and 'scale' (got {sorted(row)})")
        out[key] = _parse_scale(row["scale"], f"{path}:{i}")
    return out


def _scale_for(file: Path, scales: dict[str, Any], base: Path | None) -> Any:
    keys = [str(file)]  # the most specific key first
    if base is not None:
        try:
            rel = file.relative_to(base)
            keys += [str(rel), str(rel.with_suffix(""))]
        except ValueError:
            pass
    keys += [file.name, file.stem]
    for k in keys:
        if k in scales:
            return scales[k]
    return None


def _folder_files(folder: Path) -> list[Path]:
    """Object files under ``folder`` (recursive, sorted): a folder that holds URDFs gives its
    URDFs (their meshes are not objects of their own); other folders give their meshes."""
    files: list[Path] = []
    for d, dirs, names in os.walk(folder):
        dirs.sort()
        names = sorted(n for n in names if not n.startswith("."))
        urdfs = [n for n in names if n.lower().endswith(".urdf")]
        pick = urdfs or [n for n in names if n.lower().endswith(MESH_SUFFIXES)]
        files += [Path(d) / n for n in pick]
    return files


def collect_inputs(paths: Sequence[str], scale: float | tuple | None = None,
                   scales_file: str | os.PathLike | None = None) -> list[BatchObject]:
    """Expand files, folders and globs into the batch's objects, in input order, duplicates
    dropped, with unique folder names (the file stem; ``stem_2``… on a clash).

    Scale of a mesh: its entry in ``scales_file``, else in a ``scales.csv`` of a folder given
    as input, else ``scale``, else 1.  A URDF's scale comes from the URDF.  A path that does not
    exist, or a glob that matches nothing, raises ``FileNotFoundError``."""
    global_scales = read_scales(scales_file) if scales_file else {}
    found: list[tuple[Path, Any]] = []
    for raw in paths:
        p = Path(raw).expanduser()
        if any(ch in raw for ch in "*?["):
            matches = sorted(Path(m) for m in glob.glob(str(p), recursive=True))
            if not matches:
                raise FileNotFoundError(f"input {raw!r} matches no file")
            groups = [(m, None) for m in matches]
        elif not p.exists():
            raise FileNotFoundError(f"input {raw!r} does not exist (give mesh files, URDFs, folders or globs)")
        else:
            groups = [(p, None)]
        for q, _ in groups:
            if q.is_dir():
                local = read_scales(q / "scales.csv") if (q / "scales.csv").is_file() else {}
                files = _folder_files(q)
                if not files:
                    log.warning("folder %s holds no mesh or URDF (%s)", q, ", ".join(INPUT_SUFFIXES))
                for f in files:
                    s = _scale_for(f, global_scales, None)
                    if s is None:
                        s = _scale_for(f, local, q)
                    found.append((f, s))
            elif q.is_file():
                found.append((q, _scale_for(q, global_scales, None)))
    objects: list[BatchObject] = []
    seen: set[str] = set()
    names: set[str] = set()
    for f, s in found:
        key = str(f.resolve())
        if key in seen:
            continue
        seen.add(key)
        name = f.stem or "object"
        base, i = name, 2
        while name in names:
            name = f"{base}_{i}"
            i += 1
        names.add(name)
        objects.append(BatchObject(name, key, s if s is not None else (scale if scale is not None else 1.0)))
    return objects


# --- the per-object task (runs in a worker process / Ray task) ------------------------------
def _job_dict(obj: BatchObject, settings: dict) -> dict:
    return {"mesh": obj.path, "scale": obj.scale, "name": obj.name, **settings}


def object_task(job: dict, obj_dir: str, rerun: bool) -> tuple[dict, dict]:
    """Run one object: ``(record, arrays)``; with ``rerun`` also writes ``obj_dir/run.rrd``
    (``record["timings"]["logging"]`` is its time).  Raises what run_object raises."""
    from .pipeline import ObjectJob, run_object

    if job.get("cache_dir"):  # the driver's cache (a forkserver or Ray worker may have started with another)
        os.environ["GRASPKIT_CACHE_DIR"] = job["cache_dir"]
    if job.get("torch_threads"):  # objects run side by side: do not oversubscribe the cores
        import torch

        torch.set_num_threads(int(job["torch_threads"]))
    oj = ObjectJob(mesh=job["mesh"], scale=job["scale"], gripper=job["gripper"], top_k=job["top_k"],
                   workers=job.get("trial_workers", 1), approach=tuple(job["approach"]), n_sample=job["n_sample"],
                   name=job["name"], record=rerun)
    record, arrays, extras = run_object(oj)
    record["settings"].pop("workers", None)  # how it ran, not what it computed
    if rerun:
        from .rerun_log import log_object_run

        t = time.perf_counter()
        log_object_run(Path(obj_dir) / "run.rrd", record, extras)
        record["timings"]["logging"] = round(time.perf_counter() - t, 4)
    else:
        record["timings"]["logging"] = 0.0
    return record, arrays


def _error_record(job: dict, kind: str, message: str) -> dict:
    rec = {"version": 1, "object": job["name"], "mesh": job["mesh"],
           "scale": job["scale"] if np.isscalar(job["scale"]) else list(job["scale"]),
           "gripper": job["gripper"], "approach": list(map(float, job["approach"])),
           "settings": {"top_k": job["top_k"], "n_sample": job["n_sample"]},
           "status": "error", "error": {"type": kind, "message": message}}
    return rec


def _child_main(conn, job: dict, obj_dir: str, rerun: bool) -> None:  # pragma: no cover - runs in a child
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        record, arrays = object_task(job, obj_dir, rerun)
        conn.send(("ok", record, arrays))
    except BaseException as exc:  # report everything to the parent, which records it
        conn.send(("error", type(exc).__name__, str(exc), traceback.format_exc()))
    finally:
        conn.close()


def _ray_task(job: dict, obj_dir: str, rerun: bool):  # pragma: no cover - runs in a Ray worker
    try:
        record, arrays = object_task(job, obj_dir, rerun)
        return ("ok", record, arrays)
    except Exception as exc:
        return ("error", type(exc).__name__, str(exc), traceback.format_exc())


# --- results on disk ------------------------------------------------------------------------
def load_results(obj_dir: Path) -> dict | None:
    """An object's results.json, or None when missing or unreadable."""
    try:
        return json.loads((obj_dir / "results.json").read_text())
    except (OSError, ValueError):
        return None


def _complete(obj_dir: Path, job: dict, rerun: bool) -> dict | None:
    """The stored record when the object's result is complete for ``job``'s settings."""
    rec = load_results(obj_dir)
    if not rec or rec.get("status") != "ok":
        return None
    if str(rec.get("mesh")) != job["mesh"] or rec.get("gripper") != job.get("gripper_name", job["gripper"]):
        return None
    if [float(x) for x in rec.get("approach", [])] != [float(x) for x in job["approach"]]:
        return None
    want_scale = job["scale"] if np.isscalar(job["scale"]) else list(job["scale"])
    if not str(job["mesh"]).lower().endswith(".urdf") and rec.get("scale") != want_scale:
        return None
    if any(rec.get("settings", {}).get(k) != job[k] for k in RESUME_SETTINGS):
        return None
    try:
        with np.load(obj_dir / "grasps.npz", allow_pickle=False) as z:
            if z["poses"].shape[0] != rec["counts"]["trials"]:
                return None
    except Exception:
        return None
    if rerun and not (obj_dir / "run.rrd").is_file():
        return None
    return rec


def _store(obj_dir: Path, outcome: tuple) -> dict:
    if outcome[0] == "ok":
        _, record, arrays = outcome
        record["status"] = "ok"
        record["error"] = None
        atomic_write_npz(obj_dir / "grasps.npz", arrays)
        if (obj_dir / "traceback.txt").exists():
            (obj_dir / "traceback.txt").unlink()
    else:
        record, tb = outcome[1], outcome[2]
        if tb:  # beside results.json, which stays the same whichever process ran it
            atomic_write_bytes(obj_dir / "traceback.txt", tb.encode())
        for stale in ("grasps.npz", "run.rrd"):
            if (obj_dir / stale).exists():
                (obj_dir / stale).unlink()
    atomic_write_json(obj_dir / "results.json", record)  # last: marks the object complete
    return record


# --- the batch ------------------------------------------------------------------------------
@dataclass
class BatchResult:
    out: Path
    records: list[dict]
    skipped: list[str] = field(default_factory=list)
    wall_time: float = 0.0

    @property
    def failed(self) -> list[str]:
        return [r["object"] for r in self.records if r.get("status") != "ok"]


_FORKSERVER_READY = False


def _forkserver_context():
    import multiprocessing as mp

    global _FORKSERVER_READY
    ctx = mp.get_context("forkserver")
    if not _FORKSERVER_READY:
        ctx.set_forkserver_preload(["sim_eval.batch", "sim_eval.pipeline", "sim_eval.evaluator", "graspkit",
                                    "graspkit.generator", "sim_eval.rerun_log", "rerun", "open3d"])
        _FORKSERVER_READY = True
    return ctx


def _run_local(pending: list[tuple[int, dict, Path]], workers: int, timeout: float | None, rerun: bool,
               on_start: Callable, on_done: Callable) -> None:
    ctx = _forkserver_context()
    queue = list(pending)
    running: dict[Any, tuple] = {}  # conn -> (proc, idx, job, obj_dir, started)
    try:
        _local_loop(ctx, queue, running, workers, timeout, rerun, on_start, on_done)
    finally:  # Ctrl-C or an error in the driver: no object process outlives it
        for conn, (proc, *_rest) in running.items():
            if proc.is_alive():
                proc.kill()
            proc.join(5)
            conn.close()


def _local_loop(ctx, queue, running, workers, timeout, rerun, on_start, on_done) -> None:
    from multiprocessing.connection import wait

    while queue or running:
        while queue and len(running) < workers:
            idx, job, obj_dir = queue.pop(0)
            parent, child = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child_main, args=(child, job, str(obj_dir), rerun), name=f"graspkit-{job['name']}")
            proc.start()
            child.close()
            running[parent] = (proc, idx, job, obj_dir, time.monotonic())
            on_start(idx, job)
        now = time.monotonic()
        wait_s = 1.0
        if timeout is not None:
            wait_s = max(0.0, min(wait_s, min(r[4] + timeout - now for r in running.values())))
        ready = wait(list(running), timeout=wait_s)
        now = time.monotonic()
        for conn in list(running):
            proc, idx, job, obj_dir, started = running[conn]
            outcome = None
            if conn in ready:
                try:
                    outcome = conn.recv()
                except (EOFError, OSError):
                    proc.join(5)
                    outcome = ("error", "WorkerCrashed",
                               f"the worker process died (exit code {proc.exitcode}) while running {job['name']}", None)
            elif timeout is not None and now - started > timeout:
                proc.kill()
                outcome = ("error", "Timeout", f"{job['name']} did not finish within the per-object timeout of "
                           f"{timeout:g} s (raise --timeout, or lower --top-k/--n-sample)", None)
            if outcome is None:
                continue
            del running[conn]
            conn.close()
            proc.join(10)
            if proc.is_alive():  # pragma: no cover
                proc.kill()
                proc.join()
            remove_stale_tmp(obj_dir)
            on_done(idx, job, obj_dir, outcome)


def _run_ray(pending: list[tuple[int, dict, Path]], workers: int, timeout: float | None, rerun: bool,
             on_start: Callable, on_done: Callable) -> None:
    try:
        import ray
    except ImportError as exc:
        raise ModuleNotFoundError("--backend ray needs Ray: pip install 'ray' (it is in the 'dev' extra)") from exc
    if not ray.is_initialized():
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
    queue = list(pending)
    running: dict[Any, tuple] = {}
    while queue or running:
        while queue and len(running) < workers:
            idx, job, obj_dir = queue.pop(0)
            ref = task.remote(job, str(obj_dir), rerun)
            running[ref] = (idx, job, obj_dir, time.monotonic())
            on_start(idx, job)
        wait_s = 1.0
        if timeout is not None:
            wait_s = max(0.0, min(wait_s, min(r[3] + timeout - time.monotonic() for r in running.values())))
        ready, _ = ray.wait(list(running), num_returns=1, timeout=wait_s)
        now = time.monotonic()
        for ref in list(running):
            idx, job, obj_dir, started = running[ref]
            outcome = None
            if ref in ready:
                try:
                    outcome = ray.get(ref)
                except Exception as exc:  # the worker died, or Ray failed the task
                    outcome = ("error", "WorkerCrashed", f"the Ray task for {job['name']} failed: {exc}", None)
            elif timeout is not None and now - started > timeout:
                ray.cancel(ref, force=True)
                outcome = ("error", "Timeout", f"{job['name']} did not finish within the per-object timeout of "
                           f"{timeout:g} s (raise --timeout, or lower --top-k/--n-sample)", None)
            if outcome is None:
                continue
            del running[ref]
            remove_stale_tmp(obj_dir)
            on_done(idx, job, obj_dir, outcome)


def run_batch(objects: Sequence[BatchObject], out: str | os.PathLike, *, gripper: str = "franka_hand",
              top_k: int = 10, n_sample: int = 20000, approach: Sequence[float] = (0.0, 0.0, -1.0),
              workers: int = 1, backend: str = "local", timeout: float | None = None, resume: bool = False,
              rerun: bool = False, progress: bool = True) -> BatchResult:
    """Evaluate ``objects`` into ``out`` (see the module docstring); never raises for one bad
    object: its results.json holds ``"status": "error"`` and the error."""
    from graspkit.gripper import load_gripper

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if isinstance(top_k, bool) or not isinstance(top_k, int) or top_k < 1:
        raise ValueError(f"top_k must be an integer >= 1, got {top_k!r}")
    if timeout is not None and not timeout > 0:
        raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if not objects:
        raise ValueError("the batch has no object")
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_tmp(out)
    grip_name = load_gripper(gripper).name  # fails early on a bad gripper
    procs = min(workers, len(objects))
    settings = {"gripper": gripper, "gripper_name": grip_name, "top_k": top_k, "n_sample": n_sample,
                "approach": [float(a) for a in approach], "trial_workers": max(1, workers // procs),
                "torch_threads": max(1, (os.cpu_count() or 1) // procs),
                "cache_dir": os.environ.get("GRASPKIT_CACHE_DIR")}
    atomic_write_json(out / "batch.json", {
        "version": BATCH_VERSION, "gripper": grip_name, "top_k": top_k, "n_sample": n_sample,
        "approach": settings["approach"], "rerun": rerun, "timeout": timeout,
        "objects": [asdict(o) for o in objects]})
    records: list[dict | None] = [None] * len(objects)
    pending: list[tuple[int, dict, Path]] = []
    skipped: list[str] = []
    for i, obj in enumerate(objects):
        job = _job_dict(obj, settings)
        obj_dir = out / obj.name
        rec = _complete(obj_dir, job, rerun) if resume else None
        if rec is not None:
            records[i] = rec
            skipped.append(obj.name)
        else:
            pending.append((i, job, obj_dir))

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(objects), initial=len(skipped), unit="obj", desc="evaluate", dynamic_ncols=True,
                   bar_format="{desc} {n_fmt}/{total_fmt} |{bar}| {elapsed}<{remaining} {postfix}")
        if skipped:
            bar.write(f"resume: {len(skipped)} object(s) already complete, skipped")
    current: dict[int, str] = {}

    def _postfix():
        if bar is not None:
            bar.set_postfix_str(", ".join(current.values())[:60] or "")

    def on_start(idx, job):
        current[idx] = job["name"]
        _postfix()

    def on_done(idx, job, obj_dir, outcome):
        current.pop(idx, None)
        if outcome[0] != "ok":
            _, kind, message, tb = outcome
            outcome = ("error", _error_record(job, kind, message), tb)
            log.info("%s failed: %s: %s", job["name"], kind, message)
            if bar is not None:
                bar.write(f"{job['name']}: FAILED ({kind}: {message})")
        records[idx] = _store(obj_dir, outcome)
        if bar is not None:
            bar.update(1)
        _postfix()

    try:
        if pending:
            runner = _run_local if backend == "local" else _run_ray
            runner(pending, procs, timeout, rerun, on_start, on_done)
    finally:
        if bar is not None:
            bar.close()
    final = [r for r in records if r is not None]
    write_summary(out, final)
    return BatchResult(out, final, skipped, time.perf_counter() - t0)


# --- summary --------------------------------------------------------------------------------
SUMMARY_COLUMNS = ("object", "status", "pairs", "collision_free_poses", "trials", "successes", "top1_outcome",
                   "top_k_precision", "best_rank", "t_decomposition", "t_sampling", "t_collision", "t_simulation",
                   "t_logging", "t_total", "error")


def summary_row(rec: dict) -> dict:
    """One summary line of a record (times in seconds)."""
    c = rec.get("counts", {})
    t = rec.get("timings", {})
    err = rec.get("error")
    dec = t.get("decomposition_and_compile")
    if dec is not None:
        dec = max(0.0, dec - t.get("compile", 0.0))
    row = {"object": rec.get("object"), "status": rec.get("status", "ok"), "pairs": c.get("pairs"),
           "collision_free_poses": c.get("collision_free_poses"), "trials": c.get("trials"),
           "successes": c.get("successes"), "top1_outcome": rec.get("top1_outcome"),
           "top_k_precision": rec.get("top_k_precision"), "best_rank": rec.get("best_rank"),
           "t_decomposition": dec, "t_sampling": t.get("sampling"), "t_collision": t.get("collision_and_ranking"),
           "t_simulation": t.get("simulation"), "t_logging": t.get("logging"), "t_total": t.get("total"),
           "error": f"{err['type']}: {err['message']}" if err else ""}
    return row


def _fmt(v, nd=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def write_summary(out: Path, records: Sequence[dict]) -> None:
    """``summary.csv``, ``summary.md`` and ``summary.png`` of a batch."""
    rows = [summary_row(r) for r in records]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: ("" if v is None else v) for k, v in row.items()})
    atomic_write_bytes(out / "summary.csv", buf.getvalue().encode())
    atomic_write_bytes(out / "summary.md", summary_markdown(rows).encode())
    try:
        plot_summary(out / "summary.png", records)
    except ImportError as exc:  # matplotlib is a dependency; say so rather than fail the batch
        log.error("summary.png not written: %s", exc)


def summary_markdown(rows: Sequence[dict]) -> str:
    ok = [r for r in rows if r["status"] == "ok"]
    tried = [r for r in ok if r["trials"]]
    n_trials = sum(r["trials"] or 0 for r in ok)
    n_succ = sum(r["successes"] or 0 for r in ok)
    top1 = sum(r["top1_outcome"] == "success" for r in tried)
    lines = [
        "# Batch evaluation summary", "",
        f"{len(rows)} objects: {len(ok)} evaluated, {len(rows) - len(ok)} failed; "
        f"{len(tried)} with trials; top-1 success {top1}/{len(tried)}; "
        f"{n_succ}/{n_trials} trials held" + (f" ({n_succ / n_trials:.0%})" if n_trials else "") + ".", "",
        "| object | pairs | collision-free poses | trials | top-1 outcome | top-k precision | best rank "
        "| decomposition [s] | sampling [s] | collision [s] | simulation [s] | logging [s] | total [s] |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"| {r['object']} | | | | **failed** | | | | | | | | |")
            continue
        lines.append(" | ".join([f"| {r['object']}", _fmt(r["pairs"]), _fmt(r["collision_free_poses"]),
                                 _fmt(r["trials"]), _fmt(r["top1_outcome"]), _fmt(r["top_k_precision"], 2),
                                 _fmt(r["best_rank"]), _fmt(r["t_decomposition"], 2), _fmt(r["t_sampling"], 2),
                                 _fmt(r["t_collision"], 2), _fmt(r["t_simulation"], 2), _fmt(r["t_logging"], 2),
                                 _fmt(r["t_total"], 2)]) + " |")
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["", "## Failed objects", ""]
        lines += [f"- **{r['object']}**: {r['error']}" for r in failed]
    return "\n".join(lines) + "\n"


OUTCOME_COLOURS = {"success": "#2ca02c", "slipped": "#ffbf00", "dropped": "#ff7f0e",
                   "collision_at_start": "#d62728", "missed": "#9467bd", "unstable": "#7f7f7f"}


def plot_summary(path: Path, records: Sequence[dict]) -> Path:
    """Three panels: outcomes by rank (stacked, with the success rate), cost against outcome
    (every trial, jittered), and per object the share of trials that held (failed objects red)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in records if r.get("status") == "ok"]
    trials = [(t["rank"], t["cost"], t["outcome"]) for r in ok for t in r.get("trials", [])]
    outcomes = [o for o in OUTCOME_COLOURS if any(t[2] == o for t in trials)]
    outcomes += sorted({t[2] for t in trials} - set(outcomes))
    n_rows = max(len(records), 1)
    fig = plt.figure(figsize=(15, max(4.8, 1.2 + 0.28 * n_rows)), layout="constrained")
    gs = fig.add_gridspec(1, 3, width_ratios=[1.2, 1.2, 1.0])
    ax1, ax2, ax3 = fig.add_subplot(gs[0]), fig.add_subplot(gs[1]), fig.add_subplot(gs[2])

    # 1. outcomes by rank
    max_rank = max((t[0] for t in trials), default=-1) + 1
    ranks = np.arange(max_rank)
    bottom = np.zeros(max_rank)
    for o in outcomes:
        cnt = np.array([sum(1 for t in trials if t[0] == k and t[2] == o) for k in ranks], float)
        ax1.bar(ranks, cnt, bottom=bottom, color=OUTCOME_COLOURS.get(o, None), label=o, width=0.8)
        bottom += cnt
    if max_rank:
        rate = np.array([np.mean([t[2] == "success" for t in trials if t[0] == k]) for k in ranks])
        axr = ax1.twinx()
        axr.plot(ranks, rate * 100, "k.-", label="success rate")
        axr.set_ylim(0, 130)  # the top fifth holds the legend
        axr.set_yticks([0, 25, 50, 75, 100])
        ax1.set_ylim(0, max(1.0, float(bottom.max())) * 1.3)
        axr.set_ylabel("success rate [%]")
    ax1.set_xlabel("rank in the generator's list")
    ax1.set_ylabel("trials (objects)")
    ax1.set_title("Outcome by rank")
    if outcomes:
        ax1.legend(loc="upper left", fontsize=8, framealpha=0.9, ncol=min(3, len(outcomes)))
    if max_rank:
        ax1.set_xticks(ranks[:: max(1, max_rank // 10)])

    # 2. cost against outcome
    rng = np.random.default_rng(0)
    for i, o in enumerate(outcomes):
        c = np.array([t[1] for t in trials if t[2] == o])
        ax2.scatter(c, i + rng.uniform(-0.25, 0.25, c.size), s=14, alpha=0.7, color=OUTCOME_COLOURS.get(o, None))
        if c.size:
            ax2.plot([np.median(c)] * 2, [i - 0.35, i + 0.35], "k-", lw=2)
    ax2.set_yticks(range(len(outcomes)))
    ax2.set_yticklabels([f"{o} ({sum(t[2] == o for t in trials)})" for o in outcomes])
    ax2.set_xlabel("generator cost (lower ranks first); bar = median")
    ax2.set_title("Cost against sim outcome")
    ax2.grid(axis="x", alpha=0.3)

    # 3. per object
    names = [r.get("object", "?") for r in records]
    y = np.arange(len(records))[::-1]
    for yi, r in zip(y, records):
        if r.get("status") != "ok":
            ax3.barh(yi, 1.0, color="#f4b6b6")
            ax3.text(0.02, yi, f"failed: {r.get('error', {}).get('type', '?')}", va="center", fontsize=8, color="#a00")
            continue
        n, s = r["counts"]["trials"], r["counts"]["successes"]
        if n == 0:
            ax3.text(0.02, yi, "no collision-free grasp", va="center", fontsize=8, color="#555")
            continue
        ax3.barh(yi, s / n, color="#2ca02c")
        ax3.barh(yi, 1 - s / n, left=s / n, color="#dddddd")
        mark = "top-1 ✓" if r.get("top1_outcome") == "success" else f"top-1 {r.get('top1_outcome')}"
        ax3.text(1.02, yi, f"{s}/{n}  {mark}", va="center", fontsize=8)
    ax3.set_yticks(y)
    ax3.set_yticklabels(names, fontsize=8)
    ax3.set_xlim(0, 1.45)
    ax3.set_xticks([0, 0.25, 0.5, 0.75, 1.0])
    ax3.set_xlabel("share of tried grasps that held")
    ax3.set_title("Per object")
    n_fail = sum(r.get("status") != "ok" for r in records)
    n_tr = len(trials)
    n_s = sum(t[2] == "success" for t in trials)
    fig.suptitle(f"{len(records)} objects ({n_fail} failed), {n_tr} trials, "
                 f"{n_s} held" + (f" ({n_s / n_tr:.0%})" if n_tr else ""), fontsize=12)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
