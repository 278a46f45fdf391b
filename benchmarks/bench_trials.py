"""Speed and label agreement of the dataset trial (issue G). Prints JSON.

Two configurations of the same protocol (close, lift, hold, grasp-frame shake):

* ``reference``: ``GraspTrialCfg.dataset(fast=False)``: 2 ms steps, 10-step chunks, 5 noslip
  iterations, full phases, no early exits;
* ``fast``: ``GraspTrialCfg.dataset()``: the speed settings of ``sim_eval.physics.config.DATASET_FAST``.

Grasps: per (object, gripper), the generator's valid grasps (``get_valid_grasp_poses``, up to
``--per-set`` per approach, spread evenly over its ranking) for each approach: from above, from
the side (+y, and -x: grasp z along world -x, where the mount's roll-pitch-yaw joints lock) and
oblique; and each of them again moved back along its approach by U(0, 0.75 finger lengths), as
a dataset moves half of its grasps (approach names ``...+depth``).  Objects data/objects/*.obj and pybullet_data's objects/mug.obj, resting on the floor;
grippers franka_hand and robotiq_2f_85.  Every grasp runs in both configurations, under two
conditions (``CONDITIONS``: as a dataset runs it, and "marginal": 1 kg objects, 15 N per pad).
The report gives per condition trials/s (1 worker: ``GraspEvaluator.evaluate``'s trial loop;
2 workers: ``evaluate(..., workers=2)``, pool start included, one pool per (object, gripper)),
steps, wall time and its share per phase, how often the fast label (success, outcome) agrees
with the reference, the confusion counts and the grasps whose success label differs.

Hulls and antipodal pairs are cached under $GRASPKIT_CACHE_DIR.  Usage:
    python benchmarks/bench_trials.py [--quick] [--out FILE] [--per-set N] [--ablation]
                                      [--verdicts FILE] [--against FILE]

``--verdicts`` writes every grasp and its outcomes; ``--against`` a run in another environment
(``.venv-latest``, a newer MuJoCo) judges the very same grasps and reports how often the outcomes
agree: whether the labels move with an upstream release.

``--ablation`` also runs the reference with each fast setting alone, and with the speed changes
left out of the preset (``REJECTED``), and reports how often each keeps the reference's label.

``--arm`` times trials with and without the arm in the loop on the same grasps (airo-models' UR5e
+ Robotiq 2F-85, :mod:`benchmarks.bench_arm`), and the arm's ranking per candidate.

``--variant KEY=VALUE`` (repeatable; issue N, section 2) runs, per gripper (``--grippers``,
default every shipped one), the reference, the fast preset and the fast preset with the change,
and reports per gripper each one's success agreement with the reference, microseconds per
physics step and steps per trial (1 worker, interleaved in this process):
    python benchmarks/bench_trials.py --variant multiccd=False --grippers all --per-set 6
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from benchmarks.bench_common import emit, machine  # noqa: E402

OBJECTS = ("box", "mug", "bottle", "cylinder", "bowl", "l_bracket", "pb_mug")
GRIPPERS = ("franka_hand", "robotiq_2f_85")
ALL_GRIPPERS = ("franka_hand", "robotiq_2f_85", "parallel_jaw", "schunk_egk40")  # every shipped one
APPROACHES = {
    "top": (0.0, 0.0, -1.0),
    "side_y": (0.0, 1.0, 0.0),
    "side_-x": (-1.0, 0.0, 0.0),
    "oblique": (1.0, -1.0, -1.0),
}
QUICK_OBJECTS = ("box", "pb_mug")
QUICK_APPROACHES = ("top", "side_y")
PER_SET = 12
QUICK_PER_SET = 6
#: settings on top of the dataset trial: "default" as a dataset runs it; "marginal" makes the
#: objects 1 kg and the squeeze 15 N per pad, so that about half the grasps hold (most of the
#: generator's grasps hold a light object whatever the settings, which would hide disagreements)
CONDITIONS = {"default": {}, "marginal": {"object_mass": 1.0, "finger_force": 15.0}}
#: speed changes measured with ``--ablation`` and left out of the fast preset
REJECTED = [
    {"noslip_iterations": 0},  # fine on centred grasps, not on the fingertip grasps of a dataset
    {"timestep": 0.0025, "chunk_steps": 8},  # 20 ms chunks as before
    {"timestep": 0.004, "chunk_steps": 5},  # contacts then 8 ms (scene.py: at least 2 x timestep)
    {"chunk_steps": 20},
    {"control_every_step": False},  # the original per-chunk targets (not a speed setting: its effect)
    {"multiccd": False},  # one contact point per mesh pair: 79-92 % per shipped gripper (--variant)
]
AGREEMENT_TARGET = 0.97
TRIALS_PER_S_TARGET = 100.0  # fast preset, 2 workers, this 2-core machine


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def load_object(name: str):
    from graspkit import load_mesh

    if name == "pb_mug":
        from sim_eval.assets import pybullet_object

        return load_mesh(pybullet_object("objects/mug.obj"))
    return load_mesh(ROOT / "data" / "objects" / f"{name}.obj")


def grasp_sets(objects, grippers, approaches, per_set: int):
    """One set per (object, gripper): the generator's valid grasps for each approach, ``per_set``
    of them spread evenly over its ranking: ``poses (n, 4, 4)``, ``widths (n,)``, and per grasp
    its ``approach`` and ``rank``."""
    from graspkit import GraspGenerator
    from graspkit.arrays import to_numpy
    from graspkit.gripper import load_gripper
    from sim_eval import resting_pose
    from sim_eval.dataset.build import DatasetCfg, moved_back

    out = []
    for gname in grippers:
        grip = load_gripper(gname)
        for oname in objects:
            v, f = load_object(oname)
            gen = GraspGenerator(v, f, gripper_collision_cfg=grip.collision_cfg())
            gen.generate()
            pose = resting_pose(v.double().numpy())
            P, W, A, R = [], [], [], []
            for aname in approaches:
                ok, poses, widths, _ = gen.get_valid_grasp_poses(pose, list(APPROACHES[aname]))
                n = int(poses.shape[0]) if ok else 0
                if n == 0:
                    log(f"[bench_trials] {gname} {oname} {aname}: no valid grasp")
                    continue
                pick = np.unique(np.linspace(0, n - 1, min(per_set, n)).round().astype(int))
                P.append(to_numpy(poses)[pick].astype(np.float64))
                W.append(to_numpy(widths)[pick].astype(np.float64))
                A += [aname] * len(pick)
                R += pick.tolist()
            if P:
                P, W = np.concatenate(P), np.concatenate(W)
                out.append(dict(object=oname, gripper=gname, poses=P, widths=W,
                                approach=A, rank=R, mesh=(v, f), hulls=gen.hulls, grip=grip))
                # the same grasps moved back along the approach as a dataset moves half of its grasps
                # (DatasetCfg.depth_jitter): fingertip grasps and misses, the marginal cases of a dataset
                rng = np.random.default_rng([len(out), 7])
                depth = rng.uniform(0.0, DatasetCfg().depth_jitter * grip.collision_cfg().finger_length, len(W))
                out.append(dict(object=oname, gripper=gname, poses=moved_back(P, depth), widths=W,
                                approach=[a + "+depth" for a in A], rank=R, mesh=(v, f), hulls=gen.hulls, grip=grip))
    return out


def run_config(sets, cfg, name: str, two_workers: bool = True):
    """Every set through ``cfg`` (one evaluator per set): results per set, 1-worker and (with
    ``two_workers``) 2-worker walls, phase timings (from the 1-worker run)."""
    from sim_eval import GraspEvaluator

    results, wall1, wall2, same = [], 0.0, 0.0, True
    timing, steps = {}, {}
    n = 0
    for s in sets:
        ev = GraspEvaluator(*s["mesh"], gripper=s["grip"], trial_cfg=cfg, hulls=s["hulls"])
        P, W = ev.check_grasps(s["poses"], s["widths"])
        runner = ev._runner
        rs = []
        t0 = time.perf_counter()
        for p, w in zip(P, W):  # GraspEvaluator.evaluate(workers=1)'s loop, reading each trial's phase timing
            rs.append(runner.run(p, w))
            for k, v in runner.last_timing.items():
                timing[k] = timing.get(k, 0.0) + v
            for k, v in runner.last_steps.items():
                steps[k] = steps.get(k, 0) + v
        wall1 += time.perf_counter() - t0
        if two_workers:
            t0 = time.perf_counter()
            rs2 = ev.evaluate(P, W, workers=2)
            wall2 += time.perf_counter() - t0
            same &= [_key(a) for a in rs] == [_key(b) for b in rs2]
        results.append(rs)
        n += len(rs)
    phase_names = [k for k in ("approach", "close", "lift", "hold", "shake") if k in timing]
    total = timing.get("total", 0.0)
    n_steps = sum(r.steps for rs in results for r in rs)
    rec = {
        "config": name,
        "n_trials": n,
        "trials_per_s_workers1": n / wall1 if wall1 > 0 else None,
        "trials_per_s_workers2": n / wall2 if wall2 > 0 else None,
        "wall_s_workers1": wall1,
        "wall_s_workers2": wall2,
        "ms_per_trial_workers1": 1000 * wall1 / n if n else None,
        "identical_workers1_vs_2": bool(same) if two_workers else None,
        "steps_per_trial": n_steps / n if n else None,
        "sim_s_per_trial": sum(r.sim_time for rs in results for r in rs) / n if n else None,
        "steps_per_trial_by_phase": {k: steps[k] / n for k in phase_names if k in steps},
        "ms_per_trial_by_phase": {k: 1000 * timing[k] / n for k in phase_names},
        "wall_share_by_phase": {k: timing[k] / total for k in phase_names} if total > 0 else None,
        "us_per_step_in_trials": 1e6 * sum(timing.get(k, 0.0) for k in phase_names if k != "approach") / max(1, n_steps),
    }
    return results, rec


def _key(r) -> dict:
    d = r.to_dict()
    d.pop("wall_time")
    return d


def agreement(sets, ref, fast) -> dict:
    from sim_eval import OUTCOMES

    pairs = [(a, b, s, i) for s, ra, rb in zip(sets, ref, fast) for i, (a, b) in enumerate(zip(ra, rb))]
    n = len(pairs)
    succ = sum(a.success == b.success for a, b, _, _ in pairs)
    outc = sum(a.outcome == b.outcome for a, b, _, _ in pairs)
    conf = {o: {p: 0 for p in OUTCOMES} for o in OUTCOMES}
    for a, b, _, _ in pairs:
        conf[a.outcome][b.outcome] += 1
    conf = {o: {p: c for p, c in row.items() if c} for o, row in conf.items() if any(row.values())}
    by = {}
    for a, b, s, i in pairs:
        for key in (s["gripper"], s["approach"][i]):
            g = by.setdefault(key, [0, 0])
            g[0] += a.success == b.success
            g[1] += 1
    differ = [{"object": s["object"], "gripper": s["gripper"], "approach": s["approach"][i], "rank": s["rank"][i],
               "reference": a.outcome, "fast": b.outcome,
               "drift_mm": [round(a.drift_position * 1000, 1), round(b.drift_position * 1000, 1)],
               "drift_deg": [round(math.degrees(a.drift_angle), 1), round(math.degrees(b.drift_angle), 1)],
               "lift_cm": [round(a.lift_height * 100, 1), round(b.lift_height * 100, 1)]}
              for a, b, s, i in pairs if a.success != b.success]

    def median_diff(attr):
        both = [abs(getattr(a, attr) - getattr(b, attr)) for a, b, _, _ in pairs if a.success and b.success]
        return float(np.median(both)) if both else None

    return {
        "n_grasps": n,
        "success_agreement": succ / n if n else None,
        "outcome_agreement": outc / n if n else None,
        "target_success_agreement": AGREEMENT_TARGET,
        "meets_agreement_target": bool(n and succ / n >= AGREEMENT_TARGET),
        "success_confusion": {
            "both_success": sum(a.success and b.success for a, b, _, _ in pairs),
            "both_failure": sum(not a.success and not b.success for a, b, _, _ in pairs),
            "reference_failure_fast_success": sum(not a.success and b.success for a, b, _, _ in pairs),
            "reference_success_fast_failure": sum(a.success and not b.success for a, b, _, _ in pairs)},
        "outcome_confusion_reference_to_fast": conf,
        "success_agreement_by_gripper_and_approach": {k: round(v[0] / v[1], 4) for k, v in by.items()},
        "object_in_gripper_agreement": sum(a.object_in_gripper == b.object_in_gripper for a, b, _, _ in pairs) / n if n else None,
        "median_abs_difference_where_both_succeed": {
            "motion_closing_linear_m": median_diff("motion_closing_linear"),
            "motion_closing_angular_rad": median_diff("motion_closing_angular"),
            "motion_shaking_linear_m": median_diff("motion_shaking_linear"),
            "motion_shaking_angular_rad": median_diff("motion_shaking_angular"),
        },
        "success_disagreements": differ,
    }


def save_verdicts(path: Path, sets, verdicts: dict) -> None:
    """Every grasp of ``sets`` (poses, open lengths, what it is) and its outcome per condition and
    configuration (``verdicts[(condition, config)] = results per set``), for ``--against``."""
    import json

    arrays = {"meta": np.array(json.dumps([{k: s[k] for k in ("object", "gripper", "approach", "rank")} for s in sets]))}
    for k, s in enumerate(sets):
        arrays[f"poses_{k}"], arrays[f"widths_{k}"] = s["poses"], s["widths"]
    for (cname, config), results in verdicts.items():
        for k, rs in enumerate(results):
            arrays[f"outcome/{cname}/{config}/{k}"] = np.array([r.outcome for r in rs])
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)


def load_verdicts(path: Path, sets) -> dict:
    """Put the grasps of a ``--verdicts`` file into ``sets`` (the same objects and grippers, in the
    same order) and return its outcomes: ``{(condition, config): [outcomes per set]}``."""
    import json

    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        if [(m["object"], m["gripper"]) for m in meta] != [(s["object"], s["gripper"]) for s in sets]:
            raise SystemExit(f"{path}: its (object, gripper) sets are not this run's; run both with the same flags")
        for k, (m, s) in enumerate(zip(meta, sets)):
            s.update(poses=z[f"poses_{k}"], widths=z[f"widths_{k}"], approach=m["approach"], rank=m["rank"])
        out: dict = {}
        for key in z.files:
            if key.startswith("outcome/"):
                _, cname, config, k = key.split("/")
                out.setdefault((cname, config), {})[int(k)] = z[key].tolist()
    return {ck: [v[k] for k in sorted(v)] for ck, v in out.items()}


def against(sets, verdicts: dict, other: dict) -> dict:
    """Agreement of this run's outcomes with another run's on the same grasps, per condition and
    configuration: success and outcome agreement, and the outcome changes."""
    out = {}
    for ck, results in verdicts.items():
        theirs = other.get(ck)
        if theirs is None:
            continue
        pairs = [(o, r.outcome) for rs, os_ in zip(results, theirs) for r, o in zip(rs, os_)]
        n = len(pairs)
        changes: dict = {}
        for o, mine in pairs:
            if o != mine:
                changes[f"{o} -> {mine}"] = changes.get(f"{o} -> {mine}", 0) + 1
        out["/".join(ck)] = {"n_grasps": n,
                             "success_agreement": sum((o == "success") == (m == "success") for o, m in pairs) / n if n else None,
                             "outcome_agreement": sum(o == m for o, m in pairs) / n if n else None,
                             "outcome_changes_other_to_this": dict(sorted(changes.items(), key=lambda kv: -kv[1]))}
    return out


def counts(results) -> dict:
    c = {}
    for rs in results:
        for r in rs:
            c[r.outcome] = c.get(r.outcome, 0) + 1
    return dict(sorted(c.items()))


def _parse_change(text: str) -> dict:
    import json

    key, _, value = text.partition("=")
    try:
        v = json.loads(value.lower() if value in ("True", "False") else value)
    except ValueError:
        v = value
    return {key.strip(): v}


def run_variants(sets, grippers, changes, objects, approaches, per_set) -> dict:
    """Per gripper: reference, fast, fast + each change (1 worker each, in this order)."""
    from sim_eval import GraspTrialCfg

    change = {}
    for c in changes:
        change.update(_parse_change(c))
    label = ", ".join(f"{k}={v}" for k, v in change.items())
    per = {}
    for g in grippers:
        gs = [s for s in sets if s["gripper"] == g]
        if not gs:
            continue
        row = {"grasps": sum(len(s["widths"]) for s in gs)}
        for cname, extra in CONDITIONS.items():
            log(f"[bench_trials] {g} {cname}: reference, fast, fast + {label} ...")
            ref, _ = run_config(gs, GraspTrialCfg.dataset(fast=False, **extra), "reference", two_workers=False)
            fast, frec = run_config(gs, GraspTrialCfg.dataset(**extra), "fast", two_workers=False)
            var, vrec = run_config(gs, GraspTrialCfg.dataset(**{**extra, **change}), label, two_workers=False)
            a_fast, a_var = agreement(gs, ref, fast), agreement(gs, ref, var)
            row[cname] = {
                "fast": {"success_agreement_with_reference": round(a_fast["success_agreement"], 4),
                         "us_per_step": round(frec["us_per_step_in_trials"], 1),
                         "steps_per_trial": round(frec["steps_per_trial"], 1),
                         "ms_per_trial": round(frec["ms_per_trial_workers1"], 2)},
                "variant": {"success_agreement_with_reference": round(a_var["success_agreement"], 4),
                            "success_agreement_with_fast": round(agreement(gs, fast, var)["success_agreement"], 4),
                            "us_per_step": round(vrec["us_per_step_in_trials"], 1),
                            "steps_per_trial": round(vrec["steps_per_trial"], 1),
                            "ms_per_trial": round(vrec["ms_per_trial_workers1"], 2)},
                "trial_time_ratio": round(vrec["ms_per_trial_workers1"] / frec["ms_per_trial_workers1"], 3),
                "variant_disagreements": a_var["success_disagreements"][:12],
            }
        per[g] = row
    return {"benchmark": "bench_trials --variant", "change": change, "objects": list(objects),
            "approaches": list(approaches), "grasps_per_approach": per_set, "per_gripper": per, "machine": machine()}


def main(argv=None) -> dict:
    import logging

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"smoke run: {', '.join(QUICK_OBJECTS)}; {', '.join(QUICK_APPROACHES)}")
    ap.add_argument("--per-set", type=int, default=None,
                    help=f"grasps per (object, gripper, approach) (default {PER_SET}, quick {QUICK_PER_SET})")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON to this file")
    ap.add_argument("--ablation", action="store_true",
                    help="also run the reference with each fast setting alone (1 worker): its agreement and steps")
    ap.add_argument("--verdicts", type=Path, default=None,
                    help="write every grasp and its outcomes (npz), for a later run's --against")
    ap.add_argument("--against", type=Path, default=None,
                    help="a --verdicts file of another run (say, another MuJoCo release): judge its very grasps "
                         "and report the agreement of the outcomes (same flags otherwise)")
    ap.add_argument("--variant", action="append", default=[], metavar="KEY=VALUE",
                    help="a GraspTrialCfg change on top of the fast preset, judged per gripper against the reference")
    ap.add_argument("--arm", action="store_true",
                    help="time per trial with and without the arm in the loop (UR5e + Robotiq, benchmarks/bench_arm.py)")
    ap.add_argument("--grippers", default=None, help="comma-separated shipped grippers, or 'all' (default: "
                                                     f"{','.join(GRIPPERS)}; with --variant: all)")
    args = ap.parse_args(argv)
    logging.disable(logging.WARNING)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.arm:  # the arm in the loop against the floating hand (issue M)
        from benchmarks.bench_arm import main as bench_arm

        return bench_arm(["--out", str(args.out)] if args.out else [])

    from sim_eval import GraspTrialCfg
    from sim_eval.physics.config import DATASET_FAST, DATASET_PROTOCOL

    objects = QUICK_OBJECTS if args.quick else OBJECTS
    approaches = QUICK_APPROACHES if args.quick else tuple(APPROACHES)
    per_set = args.per_set or (QUICK_PER_SET if args.quick else PER_SET)
    t_start = time.perf_counter()
    grippers = (ALL_GRIPPERS if args.grippers == "all" or (args.grippers is None and args.variant)
                else tuple(args.grippers.split(",")) if args.grippers else GRIPPERS)
    log("[bench_trials] generating grasps ...")
    sets = grasp_sets(objects, grippers, approaches, per_set)
    if args.variant:
        return emit(run_variants(sets, grippers, args.variant, objects, approaches, per_set), args.out)
    t_gen = time.perf_counter() - t_start
    other = load_verdicts(args.against, sets) if args.against else None
    verdicts: dict = {}
    n_grasps = sum(len(s["widths"]) for s in sets)
    log(f"[bench_trials] {n_grasps} grasps on {len(sets)} (object, gripper) pairs ({t_gen:.0f} s)")
    conditions = {}
    for cname, extra in CONDITIONS.items():
        ref_cfg, fast_cfg = GraspTrialCfg.dataset(fast=False, **extra), GraspTrialCfg.dataset(**extra)
        log(f"[bench_trials] {cname}: reference ...")
        ref, ref_rec = run_config(sets, ref_cfg, "reference")
        log(f"[bench_trials]   {ref_rec['trials_per_s_workers1']:.1f} trials/s (1 worker), {ref_rec['trials_per_s_workers2']:.1f} (2)")
        log(f"[bench_trials] {cname}: fast ...")
        fast, fast_rec = run_config(sets, fast_cfg, "fast")
        log(f"[bench_trials]   {fast_rec['trials_per_s_workers1']:.1f} trials/s (1 worker), {fast_rec['trials_per_s_workers2']:.1f} (2)")
        verdicts[(cname, "reference")], verdicts[(cname, "fast")] = ref, fast
        agree = agreement(sets, ref, fast)
        log(f"[bench_trials]   success agreement {agree['success_agreement']:.3f}, outcome {agree['outcome_agreement']:.3f}")
        ablation = None
        if args.ablation:
            ablation = {}
            variants = [{k: v} for k, v in DATASET_FAST.items()] + REJECTED
            for change in variants:
                label = ", ".join(f"{k}={v}" for k, v in change.items())
                log(f"[bench_trials] {cname}: reference with {label} ...")
                alone, rec = run_config(sets, GraspTrialCfg.dataset(fast=False, **{**extra, **change}), label, two_workers=False)
                a = agreement(sets, ref, alone)
                ablation[label] = {"in_fast_preset": change in [{k: v} for k, v in DATASET_FAST.items()],
                                   "success_agreement": a["success_agreement"], "outcome_agreement": a["outcome_agreement"],
                                   "steps_per_trial": rec["steps_per_trial"], "trials_per_s_workers1": rec["trials_per_s_workers1"]}
        conditions[cname] = {
            "settings": extra,
            "ablation_each_fast_setting_alone": ablation,
            "speed": {
                "reference": ref_rec,
                "fast": fast_rec,
                "speedup_workers1": fast_rec["trials_per_s_workers1"] / ref_rec["trials_per_s_workers1"],
                "speedup_workers2": fast_rec["trials_per_s_workers2"] / ref_rec["trials_per_s_workers2"],
                "target_trials_per_s_fast_workers2": TRIALS_PER_S_TARGET,
                "meets_trials_per_s_target": bool(fast_rec["trials_per_s_workers2"] >= TRIALS_PER_S_TARGET),
            },
            "outcomes": {"reference": counts(ref), "fast": counts(fast)},
            "agreement": agree,
        }

    report = {
        "benchmark": "bench_trials",
        "quick": bool(args.quick),
        "objects": list(objects), "grippers": list(grippers),
        "approaches": {k: list(APPROACHES[k]) for k in approaches},
        "grasps_per_approach": per_set,
        "n_grasps": n_grasps,
        "n_grasps_by_approach": {a: sum(s["approach"].count(a) for s in sets)
                                 for a in [*approaches, *(f"{x}+depth" for x in approaches)]},
        "dataset_protocol": DATASET_PROTOCOL,
        "fast_settings": DATASET_FAST,
        "machine": machine(),
        "conditions": conditions,
        "against": None if other is None else {"file": str(args.against), **against(sets, verdicts, other)},
        "grasp_generation_s": t_gen,
        "total_wall_s": time.perf_counter() - t_start,
    }
    if args.verdicts:
        save_verdicts(args.verdicts, sets, verdicts)
    return emit(report, args.out)


if __name__ == "__main__":
    main()
