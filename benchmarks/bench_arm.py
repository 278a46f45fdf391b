"""Trial cost with the arm in the loop against the floating hand, on the same grasps, in one process.

airo-models' UR5e with airo-models' Robotiq 2F-85 merged by the assembly, the hand's gripper.yaml by
``gripper init`` on the merged robot; the project's box, bottle, mug and cylinder resting at the
origin, the base at (-0.55, 0.1, 0, 0); the generator's top 5 grasps from above of each, run with the
floating mount and with the arm (default trial, no shake).  Reports seconds per trial of each (the
arm's: its IK included) and their ratio, the outcomes, how often the two agree on success where the
arm reaches the grasp, and what ``evaluate --robot`` runs: the arm's ranking of 5 x top-k
candidates (seconds per candidate) and the trials of its top k (top-1 success).

    python benchmarks/bench_arm.py [--top-k 5] [--out F.json]
    python benchmarks/bench_trials.py --arm        (the same, from the trial benchmark)
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.bench_common import emit, machine  # noqa: E402

OBJECTS = ("box", "bottle", "mug", "cylinder")
BASE = (-0.55, 0.1, 0.0, 0.0)
SEED = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)


def robot(folder: Path) -> tuple[Path, Path]:
    import airo_models

    from assembly import URDFAssemblyManager
    from graspkit_cli.main import main as cli

    airo = Path(os.path.dirname(airo_models.__file__))
    mgr = URDFAssemblyManager(robot_name="ur5e_robotiq")
    mgr.add_component("arm", airo / "arms" / "ur5e" / "ur5e.urdf", attach_link="tool0")
    mgr.add_component("hand", airo / "grippers" / "robotiq_2f_85" / "urdf" / "robotiq_2f_85.urdf")
    urdf = folder / "robot" / "ur5e_robotiq.urdf"
    mgr.merge_urdfs(str(urdf))
    cli(["gripper", "init", str(urdf), "--root-link", "hand_base_link", "--out", str(folder / "hand"), "-q"])
    return urdf, folder / "hand" / "gripper.yaml"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--top-k", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    import trimesh

    from graspkit import GraspGenerator
    from graspkit.gripper import load_gripper
    from sim_eval import GraspEvaluator
    from sim_eval.physics.config import GraspTrialCfg
    from sim_eval.arm.rank import arm_trials, rank_with_arm
    from sim_eval.physics.evaluator import resting_pose

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-arm-") as tmp:
        urdf, yaml = robot(Path(tmp))
        grip = load_gripper(yaml)
        for name in OBJECTS:
            m = trimesh.load(ROOT / "data" / "objects" / f"{name}.obj", force="mesh")
            V, F = np.asarray(m.vertices), np.asarray(m.faces)
            T = resting_pose(V)
            floating = GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg())
            arm = GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(), hulls=floating.hulls,
                                 robot=urdf, robot_base=BASE, robot_seed=SEED)
            gen = GraspGenerator(V, F, gripper_collision_cfg=grip.collision_cfg(), hulls=floating.hulls)
            gen.generate()
            ok, P_all, W_all, C_all = gen.get_valid_grasp_poses(T, [0, 0, -1])
            P, W = P_all[: args.top_k].double().numpy(), W_all[: args.top_k].double().numpy()
            t = time.perf_counter()
            rf = floating.evaluate(P, W)
            t_float = (time.perf_counter() - t) / max(len(P), 1)
            t = time.perf_counter()
            ra = arm.evaluate(P, W)
            t_arm = (time.perf_counter() - t) / max(len(P), 1)
            reached = [(f, a) for f, a in zip(rf, ra) if a.outcome != "unreachable"]
            # what `evaluate --robot` runs: the arm ranks 5 x top_k candidates, trials of its top_k
            arm_ranked = GraspEvaluator(V, F, grip, object_pose=T, trial_cfg=GraspTrialCfg(), hulls=floating.hulls,
                                        robot=urdf, robot_base=BASE, robot_seed=SEED)
            Pc, Wc, Cc = (x[: 5 * args.top_k].double().numpy() for x in (P_all, W_all, C_all))
            t = time.perf_counter()
            rank = rank_with_arm(arm_ranked, Pc, Wc, Cc)
            t_rank = time.perf_counter() - t
            order, res, _ = arm_trials(arm_ranked, Pc, Wc, Cc, args.top_k)
            tried = [r for r in res if r.outcome != "unreachable"]
            rows.append({"object": name, "trials": len(P), "s_per_trial_floating": round(t_float, 4),
                         "s_per_trial_arm": round(t_arm, 4), "ratio": round(t_arm / t_float, 2) if t_float else None,
                         "floating": [r.outcome for r in rf], "arm": [r.outcome for r in ra],
                         "same_grasp_success_agreement": (sum(f.success == a.success for f, a in reached), len(reached)),
                         "ranking_candidates": len(Pc), "ranking_s": round(t_rank, 3),
                         "ranking_s_per_candidate": round(t_rank / max(len(Pc), 1), 4),
                         "ranked_reachable": rank.n_reachable,
                         "ranked_trials": [r.outcome for r in tried],
                         "top1_ranked_success": bool(tried and tried[0].success),
                         "top1_reachable_success": bool(tried and tried[0].success)})
    report = {"benchmark": "bench_arm", "machine": machine(), "robot": "airo-models UR5e + Robotiq 2F-85 (assembly)",
              "base": BASE, "objects": rows,
              "median_ratio": float(np.median([r["ratio"] for r in rows if r["ratio"]])),
              "top1_confirmed": sum(r["top1_reachable_success"] for r in rows),
              "same_grasp_success_agreement": [sum(r["same_grasp_success_agreement"][0] for r in rows),
                                               sum(r["same_grasp_success_agreement"][1] for r in rows)],
              "ranking_s_per_candidate_median": float(np.median([r["ranking_s_per_candidate"] for r in rows]))}
    return emit(report, args.out)


if __name__ == "__main__":
    main()
