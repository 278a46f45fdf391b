"""Hardening of the batch and the simulator (issue H): nothing written outside --out, names
safe and unique, --resume keyed by content, the robot cache keyed by content under
concurrency, an unwritable cache, and typed errors for non-rigid poses and bad open lengths."""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from graspkit.errors import InputError
from graspkit_cli.main import main
from sim_eval.batch import collect_inputs, safe_name

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"
CYL = ROOT / "data" / "objects" / "cylinder.obj"
FAST = ["--gripper", "parallel_jaw", "--top-k", "1", "--n-sample", "3000", "--no-progress"]


def files_under(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def test_object_names_cannot_leave_out_nor_delete_user_files(tmp_path, capsys):
    src = tmp_path / "p" / "in"
    src.mkdir(parents=True)
    for name in ("...obj", "..obj", "summary.csv.obj", "batch.json.obj"):
        shutil.copy(BOX, src / name)
    keep = tmp_path / "p" / "keep.tmp"
    keep.write_text("x")
    (tmp_path / "p" / "out").mkdir()
    mine = tmp_path / "p" / "out" / "notes.tmp"  # a user's file inside --out: also kept
    mine.write_text("y")
    before = files_under(tmp_path / "p") - {"out"}
    inputs = [str(src / n) for n in ("...obj", "..obj", "summary.csv.obj", "batch.json.obj")]
    rc = main(["evaluate", *inputs, *FAST, "--out", str(tmp_path / "p" / "out")])
    assert rc == 0, capsys.readouterr().err
    assert keep.read_text() == "x" and mine.read_text() == "y"
    outside = files_under(tmp_path / "p") - before
    assert all(p == "out" or p.startswith("out/") for p in outside), outside
    out = tmp_path / "p" / "out"
    names = [o["name"] for o in json.loads((out / "batch.json").read_text())["objects"]]
    assert names[2:] == ["summary.csv", "batch.json"] and len(set(names)) == 4
    assert all(n.startswith("object-") and len(n) == len("object-") + 8 for n in names[:2]), names
    for n in names:
        assert (out / "objects" / n / "results.json").is_file()
    assert (out / "summary.csv").read_text().startswith("object,status")  # the batch's own file, not a folder
    assert json.loads((out / "batch.json").read_text())["version"] == 2


def test_safe_names_and_same_stem_inputs_get_distinct_stable_folders(tmp_path):
    for s, want in [("...", "object"), ("..", "object"), (".", "object"), (".hidden", "hidden"), ("a b/c", "a_b_c"),
                    ("mug", "mug"), ("-rf", "rf"), ("é", "_"), ("x" * 200, "x" * 80)]:
        assert safe_name(s) == want, s
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    shutil.copy(BOX, tmp_path / "a" / "mug.obj")
    shutil.copy(CYL, tmp_path / "b" / "mug.obj")
    shutil.copy(BOX, tmp_path / "a" / "Box.obj")
    shutil.copy(BOX, tmp_path / "b" / "box.obj")  # a case-insensitive file system would merge these
    one = collect_inputs([str(tmp_path / "a"), str(tmp_path / "b")])
    two = collect_inputs([str(tmp_path / "b"), str(tmp_path / "a")])
    assert len({o.name.lower() for o in one}) == 4
    assert {o.path: o.name for o in one} == {o.path: o.name for o in two}  # order-independent
    assert all(o.name.startswith(("mug-", "Box-", "box-")) for o in one)


def test_resume_reruns_when_the_mesh_content_or_the_gripper_changes(tmp_path, capsys):
    mesh = tmp_path / "obj.obj"
    shutil.copy(BOX, mesh)
    out = tmp_path / "out"
    assert main(["evaluate", str(mesh), *FAST, "--out", str(out)]) == 0
    first = json.loads((out / "objects" / "obj" / "results.json").read_text())
    capsys.readouterr()
    assert main(["evaluate", str(mesh), *FAST, "--out", str(out), "--resume"]) == 0
    assert "resumed: 1 of 1" in capsys.readouterr().out
    shutil.copy(CYL, mesh)  # same path, new content
    assert main(["evaluate", str(mesh), *FAST, "--out", str(out), "--resume"]) == 0
    cap = capsys.readouterr()
    assert "resumed" not in cap.out
    second = json.loads((out / "objects" / "obj" / "results.json").read_text())
    assert second["key"] != first["key"] and second["counts"]["pairs"] != first["counts"]["pairs"]
    # a gripper description edited in place (same name, same path) is a new gripper
    gdir = tmp_path / "grip"
    shutil.copytree(ROOT / "data" / "grippers" / "parallel_jaw", gdir)
    args = ["evaluate", str(mesh), *FAST[2:], "--gripper", str(gdir / "gripper.yaml"), "--out", str(out)]
    assert main(args) == 0
    capsys.readouterr()
    y = gdir / "gripper.yaml"
    y.write_text(y.read_text().replace("max_finger_force: ", "max_finger_force: 1"))
    assert main([*args, "--resume"]) == 0
    assert "resumed" not in capsys.readouterr().out
    assert main([*args, "--resume"]) == 0
    assert "resumed: 1 of 1" in capsys.readouterr().out
    # other settings are part of the key too
    assert main([*args, "--resume", "--top-k", "2"]) == 0
    assert "resumed" not in capsys.readouterr().out


def _same_name_gripper(root: Path, tag: str, finger: float) -> Path:
    d = root / tag
    shutil.copytree(ROOT / "data" / "grippers" / "parallel_jaw", d)
    urdf = next(d.glob("*.urdf"))
    text = urdf.read_text()
    assert 'box size="0.12 0.03 0.08"' in text
    urdf.write_text(text.replace('box size="0.12 0.03 0.08"', f'box size="0.12 0.03 {finger}"'))
    return d / "gripper.yaml"


def _read_robot(args) -> list[bool]:
    import os

    yaml_path, marker, cache, n = args
    os.environ["GRASPKIT_CACHE_DIR"] = cache
    from graspkit.gripper import load_gripper
    from sim_eval.physics.scene import robot_urdf

    g = load_gripper(yaml_path)
    ok = []
    for _ in range(n):
        text = robot_urdf(g).read_text()
        ok.append(marker in text)
    return ok


def test_robot_cache_is_keyed_by_content_and_safe_under_concurrency(tmp_path):
    a = _same_name_gripper(tmp_path, "a", 0.08)
    b = _same_name_gripper(tmp_path, "b", 0.079)
    from graspkit.gripper import load_gripper

    ga, gb = load_gripper(a), load_gripper(b)
    assert ga.name == gb.name and ga.digest != gb.digest
    cache = str(tmp_path / "cache")
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        res = pool.map(_read_robot, [(str(a), '"0.12 0.03 0.08"', cache, 12), (str(b), '"0.12 0.03 0.079"', cache, 12)])
    assert all(res[0]) and all(res[1]), res
    folders = sorted(p.name for p in (tmp_path / "cache" / "robots").iterdir())
    assert len(folders) == 2 and all(f.startswith(ga.name + "-") for f in folders), folders  # no temp left


@pytest.mark.parametrize("kind", ["file", "under_a_file"])
def test_evaluate_works_without_a_writable_cache(tmp_path, kind):
    """A fresh process (the forkserver's stderr is the one it started with)."""
    blocker = tmp_path / "cachefile"
    blocker.write_text("not a folder")
    env = {**os.environ, "GRASPKIT_CACHE_DIR": str(blocker if kind == "file" else blocker / "sub"), "MUJOCO_GL": "egl"}
    proc = subprocess.run([sys.executable, "-m", "graspkit_cli.main", "evaluate", str(BOX), *FAST, "--out",
                           str(tmp_path / "out")], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rec = json.loads((tmp_path / "out" / "objects" / "box" / "results.json").read_text())
    assert rec["status"] == "ok" and rec["top1_outcome"] == "success"
    assert proc.stderr.count("robot cache") == 1 and "cannot be written" in proc.stderr  # said once
    assert "Traceback" not in proc.stderr
    assert blocker.read_text() == "not a folder"


@pytest.fixture(scope="module")
def evaluator():
    from graspkit import load_mesh
    from sim_eval import GraspEvaluator

    v, f = load_mesh(BOX)
    return GraspEvaluator(v, f, gripper="parallel_jaw")


def _grasp():
    P = np.eye(4)
    P[:3, :3] = np.diag([1.0, -1.0, -1.0])  # from above, closing along x
    P[:3, 3] = [0.0, 0.0, 0.09]
    return P


def test_evaluator_refuses_non_rigid_poses_and_bad_open_lengths(evaluator):
    good = _grasp()
    r = evaluator.evaluate(good[None], [0.06])[0]  # from above across the box's 5 cm side, 6 cm apart
    assert r.outcome == "success" and r.lift_height == pytest.approx(0.1, abs=0.001)
    scaled, sheared, zero = good.copy(), good.copy(), good.copy()
    scaled[:3, :3] *= 2
    sheared[0, 1] = 0.3
    zero[:3, :3] = 0
    for bad in (scaled, sheared, zero):
        with pytest.raises(InputError, match="rigid"):
            evaluator.evaluate(bad[None], [0.06])
    nan = good.copy()
    nan[0, 3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        evaluator.evaluate(nan[None], [0.06])
    for w in (-0.05, 10.0, float("nan")):
        with pytest.raises(InputError, match="open_lengths"):
            evaluator.evaluate(good[None], [w])
    with pytest.raises(InputError, match="shape"):
        evaluator.evaluate(good[None], [0.06, 0.06])
    with pytest.raises(InputError, match="workers"):
        evaluator.evaluate(good[None], [0.06], workers=0)


def test_check_grasps_keeps_poses_in_float64_to_a_fraction_of_a_millimetre(evaluator):
    """The evaluator's input check keeps float64: a pose 1000.0004 m out (with its object) keeps its
    0.4 mm exactly (float32 holds it only to its 61 um steps there); the same pose with the object at the
    origin is out of the mount's reach.  That such an object gets the outcomes it gets at the
    origin is tests/sim_eval/test_trial_support.py's
    test_an_object_far_from_the_origin_gets_the_outcomes_it_gets_at_the_origin."""
    from sim_eval import GraspEvaluator

    pose = np.array([[[1, 0, 0, 1000.0004], [0, 1, 0, 0], [0, 0, 1, 0.06], [0, 0, 0, 1]]])
    T = evaluator.object_pose.copy()
    T[0, 3] += 1000.0
    far = GraspEvaluator(evaluator.vertices, evaluator.triangles, gripper="parallel_jaw", object_pose=T,
                         hulls=evaluator.hulls)
    P, W = far.check_grasps(pose, [0.05])
    assert P.dtype == np.float64 and P[0, 0, 3] == 1000.0004
    with pytest.raises(InputError, match="1000.00 m from the object"):
        evaluator.check_grasps(pose, [0.05])


def test_a_gripper_mujoco_cannot_simulate_is_refused_before_any_object(tmp_path, capsys, monkeypatch):
    """A gripper.yaml naming a finger joint its URDF lacks: rc 2 up front, naming the file and the
    joint, instead of a failure per object after the grasps were generated."""
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    gdir = tmp_path / "g"
    shutil.copytree(ROOT / "data" / "grippers" / "parallel_jaw", gdir)
    y = gdir / "gripper.yaml"
    y.write_text(y.read_text().replace("{name: right_finger_joint,", "{name: rihgt_finger_joint,"))
    out = tmp_path / "out"
    rc = main(["evaluate", str(BOX), "--gripper", str(y), "--top-k", "1", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "rihgt_finger_joint" in err and str(y) in err and "cannot be simulated" in err
    assert not (out / "objects").exists()
    assert not (tmp_path / "cache" / "hulls").exists()  # no object was decomposed
