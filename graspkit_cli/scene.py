"""``graspkit scene PATH...``: cluttered table-top scenes with grasps labelled among neighbours and cameras."""
from __future__ import annotations

import sys

from .common import (EXIT_CODES_HELP, Formatter, add_common, bounded_int, check_out, positive_float, progress_enabled,
                     seed_arg, sentence, workers_arg)

HELP = "cluttered table-top scenes: objects settled in MuJoCo, grasps labelled among neighbours, depth/segmentation cameras"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "scene", help=HELP, formatter_class=Formatter, epilog=EXIT_CODES_HELP,
        description=f"{sentence(HELP)}.\n\nEach scene draws K objects from the inputs (repeats only where fewer are "
                    "given), puts each in one of its stable poses on the table without overlap, settles them in MuJoCo "
                    "until still, checks every object's candidates against all other objects and the table, labels them "
                    "in MuJoCo with the neighbours present (the dataset trial; the label is whether the target ends in "
                    "the hand), and renders C cameras (depth in metres, segmentation, RGB, K, the OpenCV camera pose). "
                    "Writes OUT/scenes.json, OUT/meshes/, OUT/scene_<k>/{scene.json,grasps.h5,camera_<c>.npz} and "
                    "Contact-GraspNet's OUT/scene_contacts/scene_<k>.npz. A scene that cannot be made is recorded with "
                    "its error in scenes.json and the others are written (exit 1).")
    p.add_argument("paths", nargs="+", metavar="PATH", help="mesh files, URDFs, folders or globs")
    p.add_argument("--scenes", type=bounded_int(1, 100000, "scenes"), default=3, help="scenes to make")
    p.add_argument("--objects-per-scene", type=bounded_int(1, 50, "objects per scene"), default=4, metavar="K")
    p.add_argument("--cameras", type=bounded_int(0, 64, "cameras per scene"), default=2, metavar="C")
    p.add_argument("--grasps-per-object", type=bounded_int(1, 100000, "grasps per object"), default=100, metavar="N",
                   help="trials per object (candidates covering directions and surface, half moved back along the approach)")
    p.add_argument("--gripper", default="franka_hand", help="shipped gripper name or a gripper.yaml path")
    p.add_argument("--table-size", type=positive_float, nargs=2, default=(0.8, 0.6), metavar=("W", "D"),
                   help="table top (m)")
    p.add_argument("--table-height", type=float, default=0.3, metavar="Z",
                   help="world z of the table top in the files (Contact-GraspNet's renderer uses 0.3)")
    p.add_argument("--scale", type=positive_float, default=None, help="scale of every mesh (default 1, or scales.csv)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the objects, placements, grasps and cameras")
    p.add_argument("--workers", type=workers_arg, default=1, help="scenes made at once (processes)")
    p.add_argument("--timeout", type=positive_float, default=None, metavar="S", help="seconds one scene may take")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="local processes or Ray tasks")
    p.add_argument("--resume", action="store_true", help="skip scenes whose files are complete for the same inputs, "
                   "gripper and settings")
    p.add_argument("--point-clouds", action="store_true", help="also store each camera's partial point cloud (world "
                   "points and their object index, -1 table) in its camera_<c>.npz")
    p.add_argument("--rerun", action="store_true", help="also write OUT/scene_<k>/scene.rrd (Rerun)")
    p.add_argument("--out", default="out/scene", help="output folder")
    add_common(p)


def run(args) -> int:
    out = check_out(args.out)
    from sim_eval.scene.run import SceneCfg, build_scenes

    cfg = SceneCfg(objects_per_scene=args.objects_per_scene, cameras=args.cameras, grasps_per_object=args.grasps_per_object,
                   table_size=tuple(args.table_size), table_height=args.table_height, seed=args.seed,
                   point_clouds=args.point_clouds)
    res = build_scenes(args.paths, out, scenes=args.scenes, gripper=args.gripper, cfg=cfg, workers=args.workers,
                       backend=args.backend, timeout=args.timeout, resume=args.resume, rerun=args.rerun,
                       scale=args.scale, progress=progress_enabled(args))
    t = res["totals"]
    if not getattr(args, "quiet", False):
        print(f"{t['made']} of {t['scenes']} scenes: {t['grasps']} grasps labelled, {t['positives']} held; wrote "
              f"{out}/scenes.json, scene_<k>/, scene_contacts/")
    for s in res["scenes"]:
        if s["status"] != "ok":
            err = s.get("error") or {}
            print(f"graspkit scene: scene_{s['scene']} failed: {err.get('type')}: {err.get('message')}", file=sys.stderr)
    return 1 if t["failed"] else 0
