"""``DIR/dataset_summary.md`` and ``.png``: per object and total, grasps, positives, negatives,
directions covered, robustness, hull error, time.  Objects without a graspable region and
failed objects are listed as such (never dropped)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from graspkit.fileio import atomic_write_text

__all__ = ["summary_markdown", "write_summary", "plot_dataset_summary"]


def _f(v, nd=2) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def _grasps(r: dict) -> str:
    """Labelled grasps, and how many distinct candidates they came from where some were used again."""
    distinct = r.get("distinct_candidates", r["grasps"])
    return f"{r['grasps']} ({distinct} distinct)" if distinct < r["grasps"] else str(r["grasps"])


def summary_markdown(records: Sequence[dict], totals: dict) -> str:
    lines = ["# Dataset summary", "",
             f"{totals['objects']} objects: {totals['ok']} built, {totals['failed']} failed; "
             f"{totals['objects_with_positives']} with a confirmed grasp; {totals['grasps']} labelled grasps "
             f"({totals['positives']} positives, {totals['negatives']} negatives), {totals['trials']} trials in "
             f"{totals['wall_s']:.0f} s; {totals.get('marginal', 0)} labels are marginal (`graspkit/margin` within "
             "0.25 of the thresholds that decided them, or a robustness between 0 and 1: filter on them where a "
             "second physics engine may disagree).", "",
             "| object | poses | directions with candidates / positives | candidates | grasps | positives | negatives "
             "| robustness (mean) | hulls | hull error | trials/s | time [s] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    none, failed = [], []
    for r in records:
        if r.get("status") != "ok":
            failed.append(r)
            lines.append(f"| {r['object']} | – | – | – | – | – | – | – | – | – | – | – |")
            continue
        usable = int(np.sum(r["directions_usable"]))
        hist = r.get("robustness_histogram")
        rob = None
        if hist and sum(hist):
            centres = (np.arange(10) + 0.5) / 10
            rob = float(np.dot(hist, centres) / sum(hist))
        lines.append(f"| {r['object']} | {len(r['object_poses'])} ({r['object_pose_kind']}) | "
                     f"{r['directions_with_candidates']} / {r['directions_with_positives']} of {usable} | "
                     f"{r['n_candidates']} | {_grasps(r)} | {r['positives']} | {r['negatives']} | {_f(rob)} | "
                     f"{r['n_hulls']}{' (refined)' if r.get('refined') else ''} | {_f(r.get('hull_error'))} | "
                     f"{_f(r.get('trials_per_s'), 1)} | {_f(r['timings'].get('total'), 1)} |")
        if r["positives"] == 0:
            none.append(r)
    if none:
        lines += ["", "## Objects without a confirmed grasp", ""]
        for r in none:
            ref = r.get("refined")
            why = ("no collision-free grasp from any direction" if r["n_candidates"] == 0 else
                   f"{r['grasps']} grasps tried, none held ({', '.join(f'{k} {v}' for k, v in r['outcomes'].items())})")
            if r.get("pieces", 1) > 1:
                why += f"; the mesh is {r['pieces']} separate pieces"
            notes = [f"{cone} deg cone: {n['pairs']} pairs ({n['explain']})" for cone, n in (r.get("sampling") or {}).items()]
            if notes:
                why += "; sampler: " + "; ".join(notes)
            if ref:
                why += (f"; decomposed again with {ref['hulls']} hulls (hull error {_f(ref['hull_error_before'])} -> "
                        f"{_f(ref['hull_error'])})")
            lines.append(f"- **{r['object']}**: {why}")
    if failed:
        lines += ["", "## Failed objects", ""]
        lines += [f"- **{r['object']}**: {r['error']['type']}: {r['error']['message']}" for r in failed]
    return "\n".join(lines) + "\n"


def plot_dataset_summary(path: Path, records: Sequence[dict]) -> Path:
    """Positives and negatives per object, and the robustness histogram over all grasps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in records if r.get("status") == "ok"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, max(4.0, 1.0 + 0.25 * len(ok))), layout="constrained",
                                 gridspec_kw={"width_ratios": [1.6, 1.0]})
    names = [r["object"] for r in ok]
    pos = np.array([r["positives"] for r in ok], float)
    neg = np.array([r["negatives"] for r in ok], float)
    y = np.arange(len(ok))
    a1.barh(y, pos, color="#2ca02c", label="positives")
    a1.barh(y, neg, left=pos, color="#d62728", label="negatives")
    a1.set_yticks(y, names, fontsize=7)
    a1.invert_yaxis()
    a1.set_xlabel("labelled grasps")
    a1.set_title("Grasps per object")
    a1.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2)  # below: bars reach the right edge
    hist = np.sum([r["robustness_histogram"] for r in ok if r.get("robustness_histogram")], axis=0) if any(
        r.get("robustness_histogram") for r in ok) else None
    if hist is not None and np.sum(hist):
        a2.bar((np.arange(10) + 0.5) / 10, hist, width=0.09, color="#1f77b4")
        a2.set_xlabel("fraction of perturbed re-runs that held")
        a2.set_title("Robustness")
    else:
        a2.text(0.5, 0.5, "no robustness re-runs\n(--robustness K)", ha="center", va="center")
        a2.set_axis_off()
    from sim_eval.batch.report import save_figure

    return save_figure(fig, path, dpi=110, tight=True)


def write_summary(out: Path, records: Sequence[dict], totals: dict) -> None:
    atomic_write_text(out / "dataset_summary.md", summary_markdown(records, totals))
    plot_dataset_summary(out / "dataset_summary.png", records)
