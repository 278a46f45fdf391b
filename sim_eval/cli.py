"""The ``graspkit`` console script: ``generate``, ``evaluate``, ``assemble`` (more in later issues).

Outputs go under ``--out`` (default ``./out/<command>/``); ``--quiet`` silences progress.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time

import numpy as np
from pathlib import Path

log = logging.getLogger("graspkit.cli")

DEFAULT_OBJECT = Path(__file__).resolve().parent.parent / "data" / "objects" / "mug.obj"


def _add_generate(sub) -> None:
    p = sub.add_parser("generate", help="sample antipodal pairs and rank collision-free grasps for a mesh")
    p.add_argument("mesh", nargs="?", default=str(DEFAULT_OBJECT), help="mesh file (default: the project mug)")
    p.add_argument("--scale", type=float, default=1.0, help="multiply vertices (e.g. 0.001 for mm)")
    p.add_argument("--approach", type=float, nargs=3, default=[0.0, 0.0, -1.0], metavar=("X", "Y", "Z"))
    p.add_argument("--n-sample", type=int, default=20000, help="rays cast by the antipodal sampler")
    p.add_argument("--top-k", type=int, default=50, help="grasps kept after suppression of duplicates")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="output folder (default ./out/generate)")
    p.add_argument("--quiet", action="store_true", help="no table, only errors")


def run_generate(args) -> int:
    import numpy as np
    import torch

    from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg, load_mesh

    out = Path(args.out or "out/generate")
    t0 = time.perf_counter()
    v, f = load_mesh(args.mesh, scale=args.scale)
    cfg = GraspGeneratorCfg(
        antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=args.n_sample, seed=args.seed), n_top_grasps=args.top_k
    )
    gen = GraspGenerator(v, f, cfg)
    pairs = gen.generate()
    pose = torch.eye(4)
    ok, poses, widths, costs = gen.get_valid_grasp_poses(pose, args.approach)
    elapsed = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "grasps.npz", poses=poses.cpu().numpy(), open_lengths=widths.cpu().numpy(), costs=costs.cpu().numpy(), pairs=pairs.cpu().numpy())
    summary = {
        "mesh": str(Path(args.mesh).resolve()),
        "scale": args.scale,
        "approach": list(args.approach),
        "settings": cfg.to_dict(),
        "n_pairs": int(pairs.shape[0]),
        "n_candidates_checked": int(getattr(gen, "last_n_checked", 0)),
        "n_grasps": int(poses.shape[0]),
        "success": bool(ok),
        "seconds": round(elapsed, 3),
        "timings": {k: round(v_, 4) for k, v_ in gen.timings.items()},
        "grasps": [
            {"rank": i, "pose": poses[i].cpu().tolist(), "open_length": float(widths[i]), "cost": float(costs[i])}
            for i in range(poses.shape[0])
        ],
    }
    tmp = out / "grasps.json.tmp"
    tmp.write_text(json.dumps(summary, indent=1))
    tmp.replace(out / "grasps.json")
    if not args.quiet:
        print(f"{Path(args.mesh).name}: {pairs.shape[0]} antipodal pairs, {summary['n_candidates_checked']} poses checked, "
              f"{poses.shape[0]} grasps in {elapsed:.2f} s")
        if ok:
            print(f"{'rank':>4} {'cost':>7} {'width[m]':>9}  {'centre [m]':<26} approach")
            for i in range(min(10, poses.shape[0])):
                c = poses[i, :3, 3].tolist()
                z = poses[i, :3, 2].tolist()
                print(f"{i:>4} {float(costs[i]):7.3f} {float(widths[i]):9.4f}  "
                      f"({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f})     ({z[0]:+.2f}, {z[1]:+.2f}, {z[2]:+.2f})")
        else:
            print("no collision-free grasp for this approach direction")
        print(f"wrote {out / 'grasps.npz'} and {out / 'grasps.json'}")
    return 0 if ok else 1


def _add_evaluate(sub) -> None:
    p = sub.add_parser(
        "evaluate", help="generate grasps for one or many objects and confirm the top ones in MuJoCo (batch)",
        description="Objects: mesh files, single-object URDFs (mesh and scale read from the URDF), folders "
                    "(searched recursively; a folder with URDFs gives its URDFs) and globs. Writes "
                    "<out>/<object>/results.json and grasps.npz, and <out>/summary.csv|md|png. Exit code: 0 when "
                    "every object ran, 1 when any object failed (its error is in its results.json and the summary), "
                    "2 for bad arguments or a missing input.")
    p.add_argument("paths", nargs="+", metavar="PATH", help="mesh files, URDFs, folders or globs")
    p.add_argument("--scale", type=float, default=None, help="multiply vertices (e.g. 0.001 for mm); default 1")
    p.add_argument("--scales", default=None, metavar="FILE",
                   help="CSV with columns object,scale (a folder's own scales.csv is read too)")
    p.add_argument("--gripper", default="franka_hand", help="shipped gripper name or a gripper.yaml path")
    p.add_argument("--approach", type=float, nargs=3, default=[0.0, 0.0, -1.0], metavar=("X", "Y", "Z"))
    p.add_argument("--top-k", type=int, default=10, help="ranked grasps tried in simulation")
    p.add_argument("--workers", type=int, default=1,
                   help="processes: objects run in parallel (spare workers run one object's trials in parallel)")
    p.add_argument("--n-sample", type=int, default=20000, help="rays cast by the antipodal sampler")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="seconds one object may take; past it the object is recorded as failed (default: none)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local process pool (default) or Ray tasks (results are identical)")
    p.add_argument("--resume", action="store_true", help="skip objects whose results in --out are complete")
    p.add_argument("--rerun", action="store_true", help="also write <out>/<object>/run.rrd (Rerun recording)")
    p.add_argument("--out", default=None, help="output folder (default ./out/evaluate)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or table, only errors")


def run_evaluate(args) -> int:
    from .batch import collect_inputs, run_batch, summary_markdown, summary_row

    if args.top_k < 1:
        raise ValueError(f"--top-k must be >= 1, got {args.top_k}")
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.n_sample < 1:
        raise ValueError(f"--n-sample must be >= 1, got {args.n_sample}")
    if args.scale is not None and not args.scale > 0:
        raise ValueError(f"--scale must be positive, got {args.scale}")
    out = Path(args.out or "out/evaluate")
    objects = collect_inputs(args.paths, scale=args.scale, scales_file=args.scales)
    if not objects:
        raise ValueError(f"no mesh or URDF found in {' '.join(args.paths)}")
    res = run_batch(objects, out, gripper=args.gripper, top_k=args.top_k, n_sample=args.n_sample,
                    approach=args.approach, workers=args.workers, backend=args.backend, timeout=args.timeout,
                    resume=args.resume, rerun=args.rerun, progress=not args.quiet)
    if not args.quiet:
        if len(res.records) == 1 and res.records[0].get("status") == "ok":
            rec = res.records[0]
            c = rec["counts"]
            print(f"{rec['object']} with {rec['gripper']}: {c['pairs']} pairs, {c['collision_free_poses']} grasps, "
                  f"{c['trials']} trials in {rec['timings']['simulation']:.2f} s")
            print_trials(rec)
            best = rec["best_rank"]
            if best is None:
                print("no tried grasp held" if c["trials"] else "the generator found no collision-free grasp")
            else:
                print(f"confirmed best grasp: rank {best}, open length {rec['trials'][best]['open_length']:.4f} m")
        else:
            print(summary_markdown([summary_row(r) for r in res.records]), end="")
        if res.skipped:
            print(f"resumed: {len(res.skipped)} of {len(res.records)} objects were already complete")
        print(f"wrote {out}/<object>/results.json, grasps.npz{', run.rrd' if args.rerun else ''} and "
              f"{out / 'summary.md'}, summary.csv, summary.png in {res.wall_time:.1f} s")
    for name in res.failed:
        rec = next(r for r in res.records if r["object"] == name)
        print(f"graspkit evaluate: {name} failed: {rec['error']['type']}: {rec['error']['message']}", file=sys.stderr)
    return 1 if res.failed else 0


def _add_demo(sub) -> None:
    p = sub.add_parser("demo", help="the whole pipeline on the project mug: generate, simulate the top 10, log to Rerun")
    p.add_argument("--mesh", default=str(DEFAULT_OBJECT), help="mesh file (default: the project mug)")
    p.add_argument("--gripper", default=None, help="default franka_hand (parallel_jaw without pybullet)")
    p.add_argument("--top-k", type=int, default=10)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", default=None, help="output folder (default ./out/demo)")
    p.add_argument("--quiet", action="store_true")


def print_trials(record: dict) -> None:
    """The table of tried grasps: rank, cost, outcome, lift, drift."""
    print(f"{'rank':>4} {'cost':>7} {'width[mm]':>9} {'outcome':<19} {'lift[cm]':>8} {'drift[mm]':>9} {'drift[deg]':>10}")
    for tr in record["trials"]:
        print(f"{tr['rank']:>4} {tr['cost']:7.3f} {tr['open_length'] * 1000:9.1f} {tr['outcome']:<19} "
              f"{tr['lift_height'] * 100:8.1f} {tr['drift_position'] * 1000:9.1f} {math.degrees(tr['drift_angle']):10.1f}")


def run_demo(args) -> int:
    import importlib.util

    from .pipeline import ObjectJob, run_object
    from .rerun_log import log_object_run

    gripper = args.gripper or ("franka_hand" if importlib.util.find_spec("pybullet_data") else "parallel_jaw")
    out = Path(args.out or "out/demo")
    t0 = time.perf_counter()
    if not args.quiet:
        print(f"graspkit demo: {Path(args.mesh).name} with {gripper}: generate grasps, simulate the top {args.top_k}")
    record, _, extras = run_object(ObjectJob(args.mesh, gripper=gripper, top_k=args.top_k, workers=args.workers, record=True))
    t_log = time.perf_counter()
    rrd = log_object_run(out / "demo.rrd", record, extras, application_id="graspkit_demo")
    record["timings"]["logging"] = round(time.perf_counter() - t_log, 4)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "results.json.tmp"
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(out / "results.json")
    if not args.quiet:
        c = record["counts"]
        print(f"{c['pairs']} antipodal pairs, {c['candidates_checked']} poses checked, "
              f"{c['collision_free_poses']} collision-free grasps, {c['trials']} simulated")
        print_trials(record)
        best = record["best_rank"]
        if best is None:
            print("no simulated grasp held")
        else:
            tr = record["trials"][best]
            centre = ", ".join(f"{x:+.3f}" for x in np.asarray(tr["pose"])[:3, 3])
            print(f"confirmed best grasp: rank {best}, centre ({centre}) m, open {tr['open_length'] * 1000:.1f} mm, "
                  f"lifted {tr['lift_height'] * 100:.1f} cm")
        print(f"done in {time.perf_counter() - t0:.1f} s; wrote {out / 'results.json'} and {rrd}")
        print(f"open the recording with: rerun {rrd}")
    return 0 if record["best_rank"] is not None else 1


def _add_export(sub) -> None:
    p = sub.add_parser("export", help="write a batch's sim-confirmed grasps as a dataset (ACRONYM HDF5 or GraspGen JSON)")
    p.add_argument("out_dir", metavar="OUT_DIR", help="folder for one file per object")
    p.add_argument("--format", choices=("acronym", "graspgen"), required=True,
                   help="acronym: <object>.h5 (h5py); graspgen: <object>.json")
    p.add_argument("--from", dest="batch_dir", default="out/evaluate", metavar="BATCH_DIR",
                   help="the --out folder of `graspkit evaluate` (default ./out/evaluate)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def run_export(args) -> int:
    from .export import export_batch

    res = export_batch(args.batch_dir, args.out_dir, args.format)
    if not args.quiet:
        for name, why in res["skipped"].items():
            print(f"skipped {name}: {why}")
        print(f"wrote {len(res['written'])} {args.format} file(s) to {args.out_dir}")
    return 0 if res["written"] else 1


def _add_annotate(sub) -> None:
    p = sub.add_parser("annotate", help="pick the grasp region of a mesh by hand in the browser (viser page)")
    p.add_argument("--mesh_path", required=True, help="mesh file")
    p.add_argument("--scale", type=float, default=1.0, help="multiply vertices (e.g. 0.001 for mm)")
    p.add_argument("--viser_port", type=int, default=15531, help="port of the page (default 15531)")
    p.add_argument("--viser_host", default="127.0.0.1", help="interface to serve on (default 127.0.0.1 only)")
    p.add_argument("--n_sample", type=int, default=20000, help="rays cast by the antipodal sampler")
    p.add_argument("--max_length", type=float, default=0.1, help="longest antipodal pair (m)")
    p.add_argument("--min_length", type=float, default=0.001, help="shortest antipodal pair (m)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu", help="torch device of the pairs (cpu, cuda)")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="give up after S seconds without a confirmed selection")
    p.add_argument("--approach", type=float, nargs=3, default=[0.0, 0.0, -1.0], metavar=("X", "Y", "Z"), help="approach of the preview")
    p.add_argument("--out", default=None, help="output folder (default ./out/annotate)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def run_annotate(args) -> int:
    import numpy as np
    import torch

    from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg, load_mesh

    try:
        device = torch.device(args.device)
    except RuntimeError as exc:
        raise ValueError(f"--device {args.device!r}: {exc}") from exc
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"--device {args.device}: torch has no CUDA device here; use --device cpu")
    v, f = load_mesh(args.mesh_path, scale=args.scale)
    cfg = GraspGeneratorCfg(
        viser_port=args.viser_port, viser_host=args.viser_host,
        antipodal_sampler_cfg=AntipodalSamplerCfg(
            n_sample=args.n_sample, max_length=args.max_length, min_length=args.min_length, seed=args.seed
        ),
    )
    gen = GraspGenerator(v.to(device), f.to(device), cfg)
    pairs = gen.annotate(timeout=args.timeout, hold_preview=None, approach_direction=args.approach)
    res = gen.last_annotation
    out = Path(args.out or "out/annotate")
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "annotation.npz", pairs=pairs.cpu().numpy(), face_ids=res.face_ids,
             rect=np.array([res.rect_min, res.rect_max]))
    if not args.quiet:
        print(f"{Path(args.mesh_path).name}: confirmed {pairs.shape[0]} antipodal pairs on {res.face_ids.size} faces; "
              f"wrote {out / 'annotation.npz'}")
        if (args.max_length, args.min_length) == (0.1, 0.001):
            hint = (f"`graspkit generate {args.mesh_path}{'' if args.scale == 1.0 else f' --scale {args.scale}'} "
                    f"--n-sample {args.n_sample} --seed {args.seed}` uses these pairs")
        else:
            hint = "a whole-mesh generate() with the same sampler settings uses these pairs"
        print(f"stored as the mesh's annotation ({gen.annotation_cache_path()}): {hint}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="graspkit", description="grasp generation, URDF assembly and MuJoCo confirmation")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at info level")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_generate(sub)
    _add_evaluate(sub)
    _add_export(sub)
    _add_demo(sub)
    _add_annotate(sub)
    try:
        from assembly import cli as assembly_cli

        p = sub.add_parser("assemble", help="merge component URDFs from a spec file into one robot URDF")
        assembly_cli.add_arguments(p)
    except ImportError:  # pragma: no cover - assembly is part of the same distribution
        pass
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from graspkit.errors import GraspkitError

    try:
        if args.command == "generate":
            return run_generate(args)
        if args.command == "demo":
            return run_demo(args)
        if args.command == "evaluate":
            return run_evaluate(args)
        if args.command == "export":
            return run_export(args)
        if args.command == "annotate":
            return run_annotate(args)
        if args.command == "assemble":
            from assembly import cli as assembly_cli

            return assembly_cli.run(args)
    except (GraspkitError, ValueError, FileNotFoundError) as exc:
        print(f"graspkit {args.command}: error: {exc}", file=sys.stderr)
        return 2
    parser.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
