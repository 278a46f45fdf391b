"""One Rerun recording of a whole batch (``graspkit review BATCH_DIR``): every object's best
grasp with the real gripper, and the outcome statistics.

Read from the batch folder only (``batch.json``, ``objects/<name>/results.json`` and
``grasps.npz``, the meshes the records name), through the checks of :mod:`sim_eval.records.outputs`: an
object whose files are damaged is not shown (its cell's label and a warning name the file and
the problem; :func:`review_batch` returns them) and the rest of the batch is.  All data is
static (nothing moves).  Entities:

* ``/batch/objects/<name>``: the object's grid cell (a static transform), with ``mesh`` (at its
  resting pose), ``label`` (name and result), ``best/box_model`` (the grasp shown: the best
  confirmed one, else the top-ranked one in its outcome colour) and ``tried/<rank>`` (every tried
  grasp's box model, hidden by default);
* ``/batch/hands/<link>/part_<j>``: the gripper's visual meshes, once, instanced at the shown
  grasp of every object (``InstancePoses3D``, MuJoCo forward kinematics at the grasp's opening);
* ``/stats/outcomes/<outcome>``: trials per outcome (bar charts), ``/stats/top_k_precision``
  (per object, in batch order; 0 for failed or untried objects) and ``/stats/summary``
  (markdown: totals per outcome and the batch's summary table).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim_eval.physics import replay
from sim_eval.physics.config import OUTCOMES
from sim_eval.records.rerun_log import OUTCOME_COLOURS, atomic_recording, box_model_arrays, entity_name, new_recording_id

log = logging.getLogger(__name__)

__all__ = ["BatchReview", "review_batch", "write_batch_review", "load_batch_records", "shown_grasp", "outcome_counts"]

CELL_MARGIN = 0.25  # m between objects, room for the hand


@dataclass
class BatchReview:
    """A written review: its file and the objects not shown (name -> the damaged file and the
    problem)."""

    path: Path
    skipped: dict[str, str] = field(default_factory=dict)


def load_batch_records(batch_dir: str | Path) -> tuple[dict, list[tuple[str, dict | None]], dict[str, str]]:
    """``(batch.json or {}, [(name, checked record or None)], {name: problem})`` in batch order:
    a record is None when the object has not run yet or when its files are damaged (then the
    third item says which file and why; :mod:`sim_eval.records.outputs`).  A damaged batch.json is
    warned about and the objects are taken from the ``objects/`` folders."""
    from graspkit.errors import InputError

    from sim_eval.batch.store import OBJECTS_DIR
    from sim_eval.records.outputs import OutputFileError, read_batch_index, read_object

    batch_dir = Path(batch_dir)
    if not batch_dir.is_dir():
        raise FileNotFoundError(f"batch folder {str(batch_dir)!r} does not exist; run `graspkit evaluate ... --out DIR` first")
    try:
        batch, names = read_batch_index(batch_dir)
    except OutputFileError as exc:
        log.warning("%s; showing the objects found under %s/ instead", exc, OBJECTS_DIR)
        batch, names = {}, []
    if not names:
        names = sorted(p.parent.name for p in (batch_dir / OBJECTS_DIR).glob("*/results.json"))
    items: list[tuple[str, dict | None]] = []
    damaged: dict[str, str] = {}
    for n in names:
        try:
            items.append((n, read_object(batch_dir, n).record))
        except OutputFileError as exc:
            items.append((n, None))
            damaged[n] = str(exc)
    if not any(rec is not None for _, rec in items):
        why = "".join(f"; {n}: {m}" for n, m in damaged.items())
        raise InputError(f"{batch_dir} holds no readable {OBJECTS_DIR}/<object>/results.json: not the --out folder of "
                         f"`graspkit evaluate`, or no object has finished yet{why}")
    return batch, items, damaged


def shown_grasp(rec: dict) -> dict | None:
    """The trial a review shows for an object: its best confirmed grasp, else rank 0 (None
    without trials)."""
    trials = rec.get("trials") or []
    if not trials:
        return None
    best = rec.get("best_rank")
    return trials[best] if best is not None else trials[0]


def outcome_counts(records) -> dict[str, int]:
    """Trials per outcome over ``records`` (all of :data:`OUTCOMES`, in order)."""
    counts = dict.fromkeys(OUTCOMES, 0)
    for rec in records:
        for tr in rec.get("trials") or []:
            counts[tr["outcome"]] += 1
    return counts


def _label(name: str, rec: dict | None, damaged: str | None = None) -> str:
    if damaged is not None:
        return f"{name}: NOT SHOWN (damaged files: {damaged})"
    if rec is None:
        return f"{name}: not run"
    if rec.get("status", "ok") != "ok":
        err = rec.get("error") or {}
        return f"{name}: FAILED ({err.get('type')}: {err.get('message')})"
    c = rec.get("counts", {})
    if not c.get("trials"):
        return f"{name}: no collision-free grasp"
    best = rec.get("best_rank")
    head = f"best #{best}" if best is not None else f"none held (top-1 {rec['trials'][0]['outcome']})"
    return f"{name}: {c.get('successes', 0)}/{c['trials']} held, {head}"


def _summary_text(batch: dict, items, counts: dict[str, int], damaged: dict[str, str] | None = None) -> str:
    from sim_eval.batch.report import summary_markdown, summary_row

    total = sum(counts.values())
    lines = ["# Batch review", ""]
    if batch:
        lines += [f"gripper **{batch.get('gripper')}**, top {batch.get('top_k')} grasps, "
                  f"{batch.get('n_sample')} rays, approach {batch.get('approach')}", ""]
    lines += ["| outcome | trials | share |", "|---|---:|---:|"]
    lines += [f"| {k} | {v} | {v / total:.0%} |" if total else f"| {k} | {v} | – |" for k, v in counts.items()]
    damaged = damaged or {}
    missing = [n for n, rec in items if rec is None and n not in damaged]
    if missing:
        lines += ["", f"not run yet: {', '.join(missing)}"]
    if damaged:
        lines += ["", "not shown, their files are damaged:", ""] + [f"- {n}: {m}" for n, m in damaged.items()]
    rows = [summary_row(rec) for _, rec in items if rec is not None]
    return "\n".join(lines) + "\n\n" + summary_markdown(rows)


def _blueprint(names):
    import rerun.blueprint as rrb

    hidden = rrb.EntityBehavior(visible=False)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/batch", name="best grasp per object",
                              overrides={f"/batch/objects/{entity_name(n)}/tried": hidden for n in names}),
            rrb.Vertical(
                rrb.BarChartView(origin="/stats/outcomes", name="trials per outcome"),
                rrb.BarChartView(origin="/stats/top_k_precision", name="top-k precision per object"),
                rrb.TextDocumentView(origin="/stats/summary", name="summary"),
                row_shares=[2, 2, 3],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


def write_batch_review(batch_dir: str | Path, out: str | Path | None = None, *, application_id: str = "graspkit_review",
                       recording_id: str | None = None) -> Path:
    """:func:`review_batch`, returning the recording's path; each object not shown (its files
    are damaged) is a warning naming the file and the problem."""
    res = review_batch(batch_dir, out, application_id=application_id, recording_id=recording_id)
    for name, why in res.skipped.items():
        log.warning("%s: not shown: %s", name, why)
    return res.path


def review_batch(batch_dir: str | Path, out: str | Path | None = None, *, application_id: str = "graspkit_review",
                 recording_id: str | None = None) -> BatchReview:
    """Write the batch's review recording to ``out`` (default ``BATCH_DIR/review.rrd``);
    ``recording_id`` None: a new unique id.  Objects whose files are damaged are not shown
    (:attr:`BatchReview.skipped` and their label name the file and the problem);
    objects whose mesh cannot be read any more are shown without it (a warning says so); a
    gripper that cannot be loaded raises :class:`graspkit.errors.GripperError`."""
    import rerun as rr

    from graspkit.gripper import load_gripper

    from sim_eval.batch.pipeline import load_object

    batch_dir = Path(batch_dir)
    batch, items, damaged = load_batch_records(batch_dir)
    for name, why in damaged.items():
        log.info("%s: not shown: %s", name, why)
    out = Path(out) if out is not None else batch_dir / "review.rrd"
    done = [rec for _, rec in items if rec is not None]
    gname = batch.get("gripper_file") if isinstance(batch.get("gripper_file"), str) else None
    gname = gname or next((r.get("gripper_file") or r.get("gripper") for r in done if r.get("gripper")), None)
    gripper = load_gripper(gname) if gname else None
    cfg = gripper.collision_cfg() if gripper is not None else None

    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, rec in items:
        if rec is None or rec.get("status", "ok") != "ok":
            continue
        try:
            v, f, _ = load_object(rec["mesh"], rec.get("scale", 1.0))
            T = np.asarray(rec["object_pose"], dtype=np.float64)
            meshes[name] = (np.asarray(v, np.float64) @ T[:3, :3].T + T[:3, 3], np.asarray(f, np.int64))
        except Exception as exc:  # a moved mesh must not hide the rest of the batch
            log.warning("%s: mesh %s not shown: %s", name, rec.get("mesh"), exc)
    extent = max([float(np.ptp(v[:, :2], axis=0).max()) for v, _ in meshes.values()] or [0.1])
    cells = replay.grid_offsets(len(items), extent + CELL_MARGIN)
    counts = outcome_counts(done)

    rid = recording_id or new_recording_id("review", str(batch.get("run_id") or batch_dir.resolve().name))
    with atomic_recording(out, application_id, rid) as rec_stream:  # all static
        rec_stream.send_blueprint(_blueprint([n for n, _ in items]))
        geometry = replay.load_gripper_geometry(gripper) if gripper is not None else None
        hand_poses = []  # (B, 7) world link poses per shown grasp
        for (name, rec), cell in zip(items, cells):
            base = f"/batch/objects/{entity_name(name)}"
            rec_stream.log(base, rr.Transform3D(translation=cell), static=True)
            top = 0.05
            if name in meshes:
                v, f = meshes[name]
                top = float(v[:, 2].max()) + 0.03
                rec_stream.log(f"{base}/mesh", rr.Mesh3D(vertex_positions=v, triangle_indices=f,
                                                          albedo_factor=[0.85, 0.6, 0.35, 1.0]), static=True)
            status_colour = (200, 200, 200)
            shown = shown_grasp(rec) if rec is not None and rec.get("status", "ok") == "ok" else None
            if shown is not None:
                status_colour = OUTCOME_COLOURS[shown["outcome"]]
            rec_stream.log(f"{base}/label", rr.Points3D([[0.0, 0.0, top]], radii=0.002, colors=status_colour,
                                                        labels=_label(name, rec, damaged.get(name))), static=True)
            if shown is None or cfg is None:
                continue
            for tr in rec["trials"]:
                P = np.asarray(tr["pose"], dtype=np.float64)[None]
                c, half, q = box_model_arrays(P, np.array([tr["open_length"]]), cfg)
                path = f"{base}/best/box_model" if tr is shown else f"{base}/tried/{tr['rank']:03d}"
                rec_stream.log(path, rr.Boxes3D(centers=c[0], half_sizes=half, quaternions=np.repeat(q, 3, axis=0),
                                                colors=OUTCOME_COLOURS[tr["outcome"]],
                                                labels=[f"#{tr['rank']} {tr['outcome']}", "", ""]), static=True)
            links = replay.hand_link_poses(geometry, gripper, np.asarray(shown["pose"]),
                                           shown["open_length"] + cfg.open_check_margin)
            links[:, :3] += cell
            hand_poses.append(links)
        if geometry is not None and hand_poses:
            H = np.stack(hand_poses)  # (objects, B, 7)
            for j, link in enumerate(geometry.link_names):
                for i, part in enumerate(geometry.visuals.get(link, [])):
                    path = f"/batch/hands/{entity_name(link)}/part_{i}"
                    c = np.asarray(part.colors)
                    kw = {"vertex_colors": c} if c.ndim == 2 else {"albedo_factor": c}
                    rec_stream.log(path, rr.Mesh3D(vertex_positions=part.vertices, triangle_indices=part.triangles, **kw),
                                   rr.InstancePoses3D(translations=H[:, j, :3], quaternions=replay.xyzw(H[:, j, 3:])),
                                   static=True)
        for i, (outcome, n) in enumerate(counts.items()):
            rec_stream.log(f"/stats/outcomes/{outcome}", rr.BarChart([n], abscissa=[i], color=OUTCOME_COLOURS[outcome]),
                           static=True)
        precision = [float(rec.get("top_k_precision") or 0.0) if rec is not None and rec.get("status", "ok") == "ok"
                     else 0.0 for _, rec in items]
        rec_stream.log("/stats/top_k_precision", rr.BarChart(precision, abscissa=np.arange(len(items))), static=True)
        rec_stream.log("/stats/summary", rr.TextDocument(_summary_text(batch, items, counts, damaged),
                                                         media_type=rr.MediaType.MARKDOWN), static=True)
    return BatchReview(out, dict(damaged))
