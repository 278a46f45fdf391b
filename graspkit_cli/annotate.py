"""``graspkit annotate MESH``: pick the grasp region of a mesh by hand in the browser."""
from __future__ import annotations

import argparse
from pathlib import Path

from .common import (sentence, EXIT_CODES_HELP, Formatter, add_approach, add_common, check_approach, check_out, nonneg_float,
                     bounded_int, check_n_sample_fits, n_sample_arg, positive_float, seed_arg)

HELP = "pick the grasp region of a mesh by hand in the browser (viser page)"


def add_parser(sub) -> None:
    p = sub.add_parser("annotate", help=HELP, formatter_class=Formatter, epilog=EXIT_CODES_HELP,
                       description=f"{sentence(HELP)}. Writes OUT/annotation.npz (pairs, face ids, rectangle) "
                                   "and stores the region as the mesh's annotation, which `graspkit generate "
                                   "--use-annotation` then uses.")
    p.add_argument("mesh", nargs="?", default=None, help="mesh file")
    p.add_argument("--mesh-path", "--mesh_path", dest="mesh_path", default=None, help=argparse.SUPPRESS)
    p.add_argument("--scale", type=positive_float, default=1.0, help="multiply vertices (0.001 for a mesh in mm)")
    p.add_argument("--viser-port", "--viser_port", dest="viser_port", type=bounded_int(1, 65535), default=15531,
                   help="port of the page")
    p.add_argument("--viser-host", "--viser_host", dest="viser_host", default="127.0.0.1",
                   help="interface to serve on (127.0.0.1: this machine only)")
    p.add_argument("--n-sample", "--n_sample", dest="n_sample", type=n_sample_arg, default=20000,
                   help="rays cast by the antipodal sampler")
    p.add_argument("--max-length", "--max_length", dest="max_length", type=positive_float, default=0.1,
                   help="longest antipodal pair (m)")
    p.add_argument("--min-length", "--min_length", dest="min_length", type=nonneg_float, default=0.001,
                   help="shortest antipodal pair (m)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the sampler")
    p.add_argument("--device", default="cpu", help="torch device of the pairs (cpu, cuda)")
    p.add_argument("--timeout", type=positive_float, default=None, metavar="S",
                   help="give up after S seconds without a confirmed selection (default: wait)")
    add_approach(p, "approach of the preview")
    p.add_argument("--out", default="out/annotate", help="output folder")
    add_common(p, progress=False)


def run(args) -> int:
    from .common import UsageError

    mesh = args.mesh or args.mesh_path
    if mesh is None:
        raise UsageError("give the mesh file: graspkit annotate MESH")
    if args.mesh and args.mesh_path and args.mesh != args.mesh_path:
        raise UsageError("give the mesh once (MESH), not also --mesh-path")
    if args.viser_port > 65535:
        raise UsageError(f"--viser-port {args.viser_port}: must be a port number (1-65535)")
    approach = check_approach(args.approach)
    out = check_out(args.out)
    from graspkit.paths import require_file

    require_file(mesh, "mesh file")
    check_n_sample_fits(args.n_sample)
    import torch

    from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg, load_mesh
    from graspkit.fileio import atomic_write_npz

    try:
        device = torch.device(args.device)
    except RuntimeError as exc:
        raise UsageError(f"--device {args.device!r}: {exc}") from exc
    if device.type == "cuda" and not torch.cuda.is_available():
        raise UsageError(f"--device {args.device}: torch has no CUDA device here; use --device cpu")
    v, f = load_mesh(mesh, scale=args.scale)
    cfg = GraspGeneratorCfg(
        viser_port=args.viser_port, viser_host=args.viser_host,
        antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=args.n_sample, max_length=args.max_length,
                                                  min_length=args.min_length, seed=args.seed),
    )
    gen = GraspGenerator(v.to(device), f.to(device), cfg)
    pairs = gen.annotate(timeout=args.timeout, hold_preview=None, approach_direction=approach)
    res = gen.last_annotation
    atomic_write_npz(out / "annotation.npz", {"pairs": pairs.cpu().numpy(), "face_ids": res.face_ids,
                                              "rect": [res.rect_min, res.rect_max]})
    if not getattr(args, "quiet", False):
        print(f"{Path(mesh).name}: confirmed {pairs.shape[0]} antipodal pairs on {res.face_ids.size} faces; "
              f"wrote {out / 'annotation.npz'}")
        from graspkit.gripper import list_grippers, load_gripper

        same = [g for g in list_grippers() if abs(load_gripper(g).max_opening - args.max_length) < 1e-12]
        if args.min_length == 0.001 and same:
            hint = (f"`graspkit generate {mesh}{'' if args.scale == 1.0 else f' --scale {args.scale}'} "
                    f"--gripper {same[0]} --n-sample {args.n_sample} --seed {args.seed} --use-annotation` "
                    "uses these pairs")
        else:
            hint = "a whole-mesh generate(use_annotation=True) with the same sampler settings uses these pairs"
        print(f"stored as the mesh's annotation ({gen.annotation_cache_path()}): {hint}")
    return 0
