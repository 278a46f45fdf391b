"""``graspkit generate MESH``: ranked collision-free grasps for one mesh (no simulation)."""
from __future__ import annotations

import time

from .common import (sentence, DEFAULT_OBJECT, EXIT_CODES_HELP, Formatter, add_approach, add_common, check_approach, check_out,
                     bounded_int, check_n_sample_fits, n_sample_arg, positive_float, seed_arg)

HELP = "sample antipodal pairs and rank collision-free grasps for a mesh"


def add_parser(sub) -> None:
    p = sub.add_parser("generate", help=HELP, description=f"{sentence(HELP)}. Writes OUT/grasps.npz and "
                       "OUT/grasps.json (poses, open lengths, costs, settings) and prints the best ten.",
                       epilog=EXIT_CODES_HELP + " (1: no collision-free grasp for this approach)",
                       formatter_class=Formatter)
    p.add_argument("mesh", nargs="?", default=str(DEFAULT_OBJECT), help="mesh file (obj, stl, ply, off, glb, ...)")
    p.add_argument("--scale", type=positive_float, default=1.0, help="multiply vertices (0.001 for a mesh in mm)")
    p.add_argument("--gripper", default="franka_hand",
                   help="shipped gripper name or a gripper.yaml path: its box model and largest opening")
    add_approach(p)
    p.add_argument("--n-sample", type=n_sample_arg, default=20000, help="rays cast by the antipodal sampler")
    p.add_argument("--top-k", type=bounded_int(1, 1_000_000), default=50, help="grasps kept after suppression of duplicates")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the sampler (results are reproducible)")
    p.add_argument("--use-annotation", action="store_true",
                   help="use the region confirmed with `graspkit annotate` for this mesh and settings, if any")
    p.add_argument("--out", default="out/generate", help="output folder")
    add_common(p, progress=False)


def run(args) -> int:
    approach = check_approach(args.approach)
    out = check_out(args.out)
    from graspkit.paths import require_file

    mesh = require_file(args.mesh, "mesh file")
    check_n_sample_fits(args.n_sample)
    import torch

    from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg, load_mesh
    from graspkit.fileio import atomic_write_json, atomic_write_npz
    from graspkit.gripper import load_gripper

    grip = load_gripper(args.gripper)  # a bad gripper is a bad argument, before any work
    t0 = time.perf_counter()
    v, f = load_mesh(mesh, scale=args.scale)
    cfg = GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=args.n_sample, seed=args.seed,
                                                                      max_length=grip.max_opening),
                            n_top_grasps=args.top_k)
    gen = GraspGenerator(v, f, cfg, gripper_collision_cfg=grip.collision_cfg())
    pairs = gen.generate(use_annotation=args.use_annotation)
    used_annotation = bool(gen.last_from_annotation)
    ok, poses, widths, costs = gen.get_valid_grasp_poses(torch.eye(4), approach)
    elapsed = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    P, W, C = poses.cpu().numpy(), widths.cpu().numpy(), costs.cpu().numpy()
    atomic_write_npz(out / "grasps.npz", {"poses": P, "open_lengths": W, "costs": C, "pairs": pairs.cpu().numpy()})
    summary = {
        "mesh": str(mesh.resolve()), "scale": args.scale, "approach": approach, "settings": cfg.to_dict(),
        "gripper": grip.name, "gripper_file": str(grip.source), "gripper_sha256": grip.digest,
        "annotation": used_annotation,
        "n_pairs": int(pairs.shape[0]), "n_candidates_checked": int(getattr(gen, "last_n_checked", 0)),
        "n_grasps": int(P.shape[0]), "success": bool(ok), "seconds": round(elapsed, 3),
        "timings": {k: round(t, 4) for k, t in gen.timings.items()},
        "grasps": [{"rank": i, "pose": P[i].tolist(), "open_length": float(W[i]), "cost": float(C[i])}
                   for i in range(P.shape[0])],
    }
    atomic_write_json(out / "grasps.json", summary)
    if not getattr(args, "quiet", False):
        src = " (from the annotated region)" if used_annotation else ""
        print(f"{mesh.name} with {grip.name}: {pairs.shape[0]} antipodal pairs{src}, {summary['n_candidates_checked']} poses checked, "
              f"{P.shape[0]} grasps in {elapsed:.2f} s")
        if ok:
            print(f"{'rank':>4} {'cost':>7} {'width[mm]':>9}  {'centre [mm]':<27} approach")
            for i in range(min(10, P.shape[0])):
                c = (P[i, :3, 3] * 1000).tolist()
                z = P[i, :3, 2].tolist()
                print(f"{i:>4} {float(C[i]):7.3f} {float(W[i]) * 1000:9.1f}  "
                      f"({c[0]:+7.1f}, {c[1]:+7.1f}, {c[2]:+7.1f})   ({z[0]:+.2f}, {z[1]:+.2f}, {z[2]:+.2f})")
        else:
            print("no collision-free grasp for this approach direction")
        print(f"wrote {out / 'grasps.npz'} and {out / 'grasps.json'}")
    return 0 if ok else 1

