"""``DIR/scenes_summary.md`` (per scene: objects, grasps, held, outcomes, settling, seconds) and
``DIR/scenes_summary.png`` (the first scene made: camera 0's RGB with the grasps drawn on it
coloured by outcome, its depth and its segmentation)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from graspkit.fileio import atomic_write_text

__all__ = ["summary_markdown", "plot_scene", "write_summary", "project_points"]


def summary_markdown(index: dict, records: Sequence[dict | None]) -> str:
    t = index["totals"]
    lines = ["# Scenes summary", "",
             f"{t['made']} of {t['scenes']} scenes made ({t['failed']} failed), {t['grasps']} grasps labelled among "
             f"neighbours, {t['positives']} with the object in the gripper; {t['wall_s']:.1f} s"
             + (f", {t['scenes_per_min']:.2f} scenes/min" if t.get("scenes_per_min") else "") + ".", "",
             "| scene | objects | grasps | held | outcomes | Contact-GraspNet grasps | settled (s) | penetration (mm) | s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for k, r in enumerate(records):
        if not r or r.get("status") != "ok":
            err = (r or {}).get("error") or {}
            lines.append(f"| {k} | failed: {err.get('type')}: {err.get('message')} | | | | | | | |")
            continue
        outs: dict[str, int] = {}
        for o in r["objects"]:
            for name, c in o["outcomes"].items():
                outs[name] = outs.get(name, 0) + c
        objs = ", ".join(f"{o['name']} ({o['positives']}/{o['grasps']})" for o in r["objects"])
        lines.append(f"| {k} | {objs} | {r['grasps']} | {r['positives']} | "
                     + ", ".join(f"{n} {c}" for n, c in sorted(outs.items()))
                     + f" | {r['contact_graspnet_grasps']} | {r['settling']['time']:.2f} | "
                     f"{r['settling']['penetration'] * 1000:.2f} | {r['timings']['total']:.1f} |")
    return "\n".join(lines) + "\n"


def project_points(P: np.ndarray, K: np.ndarray, camera_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates ``(..., 2)`` (column, row) of world points ``P (..., 3)`` in an OpenCV
    camera, and whether each lies in front of it."""
    R, t = camera_pose[:3, :3], camera_pose[:3, 3]
    c = (np.asarray(P, np.float64) - t) @ R  # camera frame
    z = c[..., 2]
    uv = (c @ K.T)[..., :2] / np.where(np.abs(z) > 1e-9, z, 1e-9)[..., None]
    return uv, z > 0


def plot_scene(path: Path, out: Path, k: int, max_grasps: int = 80) -> Path | None:
    """The picture of scene ``k`` (camera 0); None where the scene has no camera."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim_eval.records.rerun_log import OUTCOME_COLOURS
    from sim_eval.scene.files import read_scene_grasps
    from sim_eval.scene.rerun_scene import grasp_outlines

    cam_file = Path(out) / f"scene_{k}" / "camera_0.npz"
    if not cam_file.is_file():
        return None
    cam = np.load(cam_file, allow_pickle=False)
    g = read_scene_grasps(Path(out) / f"scene_{k}" / "grasps.h5")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), layout="constrained")
    a0, a1, a2 = axes
    a0.imshow(cam["rgb"])
    n = len(g["grasp_frames"])
    pick = np.random.default_rng(0).permutation(n)[:max_grasps] if n else np.zeros(0, int)
    lines = grasp_outlines(g["grasp_frames"][pick], g["open_length"][pick])
    uv, front = project_points(lines, cam["K"], cam["camera_pose"])
    for j, i in enumerate(pick):
        if front[j].all():
            c = np.array(OUTCOME_COLOURS.get(str(g["outcome"][i]), (200, 200, 200))) / 255.0
            a0.plot(uv[j, :4, 0], uv[j, :4, 1], color=c, lw=0.8)
            a0.plot(uv[j, 4:, 0], uv[j, 4:, 1], color=c, lw=0.8)
    H, W = cam["depth"].shape
    a0.set_xlim(0, W - 1)
    a0.set_ylim(H - 1, 0)
    names = sorted({str(o) for o in g["outcome"][pick]})
    for name in names:
        a0.plot([], [], color=np.array(OUTCOME_COLOURS.get(name, (200, 200, 200))) / 255.0, label=name)
    if names:
        a0.legend(fontsize=7, loc="lower left")
    a0.set_title(f"scene {k}: camera 0, {len(pick)} of {n} grasps by outcome")
    d = np.where(cam["depth"] > 0, cam["depth"], np.nan)
    im = a1.imshow(d, cmap="viridis")
    fig.colorbar(im, ax=a1, shrink=0.8, label="depth (m)")
    a1.set_title("depth along the optical axis")
    seg = cam["segmentation"].astype(float)
    seg[seg < 0] = np.nan
    a2.imshow(seg, cmap="tab10", vmin=0, vmax=9, interpolation="nearest")
    a2.set_title("segmentation (object index; table and background blank)")
    for a in axes:
        a.set_axis_off()
    from sim_eval.batch.report import save_figure

    return save_figure(fig, path, dpi=100, tight=True)


def write_summary(out: Path, index: dict, records: Sequence[dict | None]) -> None:
    atomic_write_text(Path(out) / "scenes_summary.md", summary_markdown(index, records))
    made = [k for k, r in enumerate(records) if r and r.get("status") == "ok"]
    png = Path(out) / "scenes_summary.png"
    if not made or plot_scene(png, out, made[0]) is None:
        png.unlink(missing_ok=True)  # an earlier run's picture would show another scene
