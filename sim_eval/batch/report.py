"""A batch's report: ``summary.csv``, ``summary.md`` and ``summary.png`` from the object records.

Times are in seconds; an object that failed or found no grasp is listed with the reason.
"""
from __future__ import annotations

import csv
import io
import logging
from pathlib import Path
from typing import Sequence

import numpy as np

from graspkit.fileio import atomic_write_bytes

log = logging.getLogger(__name__)

__all__ = ["SUMMARY_COLUMNS", "summary_row", "summary_markdown", "write_summary", "plot_summary", "no_grasp_reason",
           "line_printer", "save_figure"]

SUMMARY_COLUMNS = ("object", "status", "pairs", "collision_free_poses", "trials", "successes", "top1_outcome",
                   "top_k_precision", "best_rank", "t_decomposition", "t_sampling", "t_collision", "t_simulation",
                   "t_logging", "t_total", "error", "no_grasp")


def line_printer(progress: bool | None):
    """A function printing one line on stderr (a runner's progress), or nothing where
    ``progress`` is False."""
    import sys

    show = progress is None or bool(progress)

    def say(msg: str) -> None:
        if show:
            print(msg, file=sys.stderr, flush=True)

    return say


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
           "error": f"{err['type']}: {err['message']}" if err else "", "no_grasp": no_grasp_reason(rec) or ""}
    return row


def no_grasp_reason(rec: dict) -> str | None:
    """Why an evaluated object has no confirmed grasp (None when it has one or failed)."""
    if rec.get("status") != "ok" or rec.get("best_rank") is not None:
        return None
    c = rec.get("counts", {})
    if not c.get("pairs"):
        return "no antipodal pair on the mesh (nothing fits between the fingers?)"
    if not c.get("collision_free_poses"):
        return "no collision-free grasp for this approach direction"
    trials = rec.get("trials") or []
    if trials and all(t.get("outcome") == "unreachable" for t in trials):
        return f"the robot reaches none of the {len(trials)} grasps assessed (first: {trials[0].get('detail')})"
    return f"none of the {c.get('trials')} tried grasps held"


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
        f"{len(tried)} with trials; top-1 success {top1}/{len(rows)} objects "
        f"({top1}/{len(tried)} of those with trials); "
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
    none = [r for r in rows if r.get("no_grasp")]
    if none:
        lines += ["", "## Objects without a confirmed grasp", ""]
        lines += [f"- **{r['object']}**: {r['no_grasp']}" for r in none]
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
    return save_figure(fig, path, dpi=110)


def save_figure(fig, path: Path, dpi: int, tight: bool = False) -> Path:
    """``fig`` as a PNG at ``path``, written atomically (complete or absent), and closed."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, **({"bbox_inches": "tight"} if tight else {}))
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
