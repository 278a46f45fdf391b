"""Batch evaluation (issue D, section 2): real files, real MuJoCo, real processes.

One reference batch (box, cylinder, a pybullet random_urdf and an unreadable mesh) runs once per
module; the other tests compare against it: a run killed with SIGKILL and resumed, the Ray
backend, other worker counts.  Small settings (--top-k 3, --n-sample 4000) keep this quick.
"""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from graspkit.errors import InputError
from graspkit_cli.main import main as cli_main
from sim_eval.batch import BatchObject, collect_inputs, read_scales, run_batch
from sim_eval.batch.store import complete_record, result_key

ROOT = Path(__file__).resolve().parents[2]
OBJ = ROOT / "data" / "objects"
PB = Path(pybullet_data.getDataPath())
URDF = PB / "random_urdfs" / "050" / "050.urdf"
SMALL = ["--top-k", "3", "--n-sample", "4000"]
NAMES = ["box", "cylinder", "050", "bad"]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    bad = d / "bad.obj"
    bad.write_text("this is not a mesh\nv 1 2\nf 9 9 9\n")
    return [str(OBJ / "box.obj"), str(OBJ / "cylinder.obj"), str(URDF), str(bad)]


@pytest.fixture(scope="module")
def reference(inputs, tmp_path_factory):
    """The uninterrupted batch, 2 workers."""
    out = tmp_path_factory.mktemp("reference")
    rc = cli_main(["evaluate", *inputs, *SMALL, "--workers", "2", "--out", str(out), "--quiet"])
    return rc, out


def comparable(out: Path, name: str) -> tuple[dict, dict]:
    """An object's record without timings (and trial wall times) and its grasps.npz arrays."""
    rec = json.loads((out / "objects" / name / "results.json").read_text())
    rec.pop("timings", None)
    for tr in rec.get("trials", []):
        tr.pop("wall_time", None)
    arrays = {}
    if (out / "objects" / name / "grasps.npz").exists():
        with np.load(out / "objects" / name / "grasps.npz", allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    return rec, arrays


def assert_same_results(a: Path, b: Path, names=NAMES) -> None:
    for name in names:
        ra, xa = comparable(a, name)
        rb, xb = comparable(b, name)
        assert ra == rb, name
        assert sorted(xa) == sorted(xb), name
        for k in xa:
            np.testing.assert_array_equal(xa[k], xb[k], err_msg=f"{name}: {k}")


def test_batch_writes_per_object_results_and_a_summary(reference):
    rc, out = reference
    assert rc == 1  # the unreadable mesh failed
    for name in ["box", "cylinder", "050"]:
        rec = json.loads((out / "objects" / name / "results.json").read_text())
        assert rec["status"] == "ok" and rec["error"] is None
        assert {"settings", "timings", "counts", "trials"} <= set(rec)
        assert {"decomposition_and_compile", "sampling", "collision_and_ranking", "simulation", "logging"} <= set(rec["timings"])
        assert rec["settings"]["top_k"] == 3 and rec["settings"]["n_sample"] == 4000
        assert len(rec["trials"]) == rec["counts"]["trials"] == 3
        tr = rec["trials"][0]
        assert {"rank", "pose", "open_length", "cost", "outcome", "lift_height", "drift_position"} <= set(tr)
        with np.load(out / "objects" / name / "grasps.npz", allow_pickle=False) as z:
            assert z["poses"].shape == (3, 4, 4)
            np.testing.assert_allclose(z["poses"][0], np.asarray(tr["pose"]), atol=1e-6)
            assert list(z["outcomes"]) == [t["outcome"] for t in rec["trials"]]
    box = json.loads((out / "objects" / "box" / "results.json").read_text())
    assert box["top1_outcome"] == "success"
    urdf = json.loads((out / "objects" / "050" / "results.json").read_text())
    assert urdf["mesh"].endswith("050.urdf") and isinstance(urdf["scale"], (float, list))
    bad = json.loads((out / "objects" / "bad" / "results.json").read_text())
    assert bad["status"] == "error" and bad["error"]["type"] == "MeshError"
    assert "bad.obj" in bad["error"]["message"]
    assert not (out / "objects" / "bad" / "grasps.npz").exists()

    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["object"] for r in rows] == NAMES
    by = {r["object"]: r for r in rows}
    assert by["box"]["status"] == "ok" and by["box"]["top1_outcome"] == "success"
    assert float(by["box"]["top_k_precision"]) == box["top_k_precision"]
    assert int(by["cylinder"]["pairs"]) > 0 and int(by["cylinder"]["collision_free_poses"]) >= 3
    assert by["bad"]["status"] == "error" and "MeshError" in by["bad"]["error"]
    md = (out / "summary.md").read_text()
    assert "| box |" in md and "collision-free poses" in md and "top-k precision" in md and "MeshError" in md
    png = (out / "summary.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    batch = json.loads((out / "batch.json").read_text())
    assert [o["name"] for o in batch["objects"]] == NAMES
    assert not list(out.rglob("*.tmp"))


def test_killed_batch_resumes_to_the_same_results(inputs, reference, tmp_path):
    """SIGKILL after the first object finished, resume, compare with the uninterrupted run."""
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "graspkit_cli.main", "evaluate", *inputs, *SMALL, "--workers", "1", "--out", str(out),
           "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first = out / "objects" / "box" / "results.json"
    deadline = time.monotonic() + 90
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert first.exists(), proc.stderr.read().decode() if proc.poll() is not None else "timed out"
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its object processes, mid-run
    proc.wait(10)
    proc.stderr.close()
    done = [p.parent.name for p in out.glob("objects/*/results.json")]
    assert "box" in done and len(done) < len(NAMES), done
    for p in out.rglob("results.json"):  # nothing half-written under a final name
        json.loads(p.read_text())
    box_mtime = first.stat().st_mtime_ns

    rc = cli_main(["evaluate", *inputs, *SMALL, "--workers", "2", "--out", str(out), "--resume", "--quiet"])
    assert rc == 1
    assert first.stat().st_mtime_ns == box_mtime  # skipped, not recomputed
    assert not list(out.rglob("*.tmp"))
    for p in out.rglob("results.json"):
        json.loads(p.read_text())
    assert_same_results(reference[1], out)
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["object"] for r in rows] == NAMES


def test_resume_reruns_an_object_whose_settings_changed(reference):
    out = reference[1]
    rec = json.loads((out / "objects" / "box" / "results.json").read_text())
    key = rec["key"]
    assert complete_record(out / "objects" / "box", key, rerun=False) is not None
    assert complete_record(out / "objects" / "box", "0" * 64, rerun=False) is None  # another job
    assert complete_record(out / "objects" / "box", key, rerun=True) is None  # no run.rrd yet
    bad = json.loads((out / "objects" / "bad" / "results.json").read_text())
    assert complete_record(out / "objects" / "bad", bad["key"], rerun=False) is None  # failed: run again
    job = {"mesh": "m.obj", "object_sha256": "a" * 64, "scale": 1.0, "gripper_sha256": "g" * 64,
           "approach": [0.0, 0.0, -1.0], "top_k": 3, "n_sample": 4000, "configs": {"generator": {}, "trial": {}}}
    base = result_key(job)
    assert result_key(dict(job)) == base
    for change in ({"object_sha256": "b" * 64}, {"scale": 2.0}, {"scale": (1.0, 1.0, 2.0)}, {"gripper_sha256": "h" * 64},
                   {"approach": [0.0, 0.0, 1.0]}, {"top_k": 4}, {"n_sample": 4001},
                   {"configs": {"generator": {"n_top_grasps": 7}, "trial": {}}},
                   {"configs": {"generator": {}, "trial": {"lift_height": 0.2}}}):
        assert result_key({**job, **change}) != base, change


def test_ray_backend_gives_the_same_results(inputs, reference, tmp_path):
    import ray
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        objects = collect_inputs(inputs)
        res = run_batch(objects, tmp_path, top_k=3, n_sample=4000, workers=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert res.failed == ["bad"]
    assert_same_results(reference[1], tmp_path)


def test_a_slow_object_times_out_and_the_batch_goes_on(tmp_path, capsys):
    import trimesh
    m = trimesh.creation.icosphere(subdivisions=6, radius=0.04)  # 82k faces: CoACD takes minutes
    m.vertices += np.random.default_rng(0).normal(0.0, 0.002, m.vertices.shape)
    slow = tmp_path / "bumpy.obj"
    m.export(slow)
    rc = cli_main(["evaluate", str(slow), str(OBJ / "box.obj"), *SMALL, "--workers", "2", "--timeout", "4",
                   "--out", str(tmp_path / "out")])
    assert rc == 1
    rec = json.loads((tmp_path / "out" / "objects" / "bumpy" / "results.json").read_text())
    assert rec["status"] == "error" and rec["error"]["type"] == "Timeout"
    assert json.loads((tmp_path / "out" / "objects" / "box" / "results.json").read_text())["status"] == "ok"
    assert not list((tmp_path / "out").rglob("*.tmp"))
    cap = capsys.readouterr()
    assert "bumpy failed: Timeout" in cap.err
    assert "[2/2]" in cap.err  # no terminal: one progress line per object, on stderr
    assert "\r" not in cap.err
    assert "| box |" in cap.out and "**failed**" in cap.out


def test_quiet_prints_nothing_and_single_mesh_prints_the_table(reference, tmp_path, capsys):
    rc = cli_main(["evaluate", str(OBJ / "box.obj"), *SMALL, "--out", str(reference[1]), "--resume", "--quiet"])
    assert rc == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""
    rc = cli_main(["evaluate", str(OBJ / "box.obj"), *SMALL, "--out", str(reference[1]), "--resume"])
    cap = capsys.readouterr()
    assert rc == 0 and "confirmed best grasp: rank 0" in cap.out and "resumed: 1 of 1" in cap.out
    assert "[1/1]" not in cap.err and "resume: 1 object(s) already complete" in cap.err


def test_inputs_files_folders_globs_and_scales(tmp_path):
    d = tmp_path / "set"
    (d / "sub").mkdir(parents=True)
    for name in ("a.obj", "b.stl", "notes.txt"):
        (d / name).write_text("x")
    (d / "sub" / "a.obj").write_text("x")  # same stem as d/a.obj: a unique folder name
    (d / "scales.csv").write_text("object,scale\na.obj,0.001\nsub/a,0.5 0.5 1\n")
    objs = collect_inputs([str(d), str(d / "a.obj"), str(PB / "random_urdfs" / "00[01]")], scale=2.0)
    names = [o.name for o in objs]
    a1, a2 = names[0], names[2]  # same stem: each gets a suffix from its path
    assert a1.startswith("a-") and a2.startswith("a-") and a1 != a2
    assert names[1] == "b" and names[3:] == ["000", "001"] and len(names) == 5  # d/a.obj given twice: once
    by = {o.name: o for o in objs}
    assert by[a1].scale == 0.001 and by["b"].scale == 2.0 and by[a2].scale == (0.5, 0.5, 1.0)
    assert by["000"].path.endswith("000.urdf")  # a folder with a URDF gives the URDF, not its mesh
    glob_objs = collect_inputs([str(d / "*.obj")])
    assert [o.name for o in glob_objs] == ["a"] and glob_objs[0].scale == 1.0  # alone in this batch: no suffix
    extra = tmp_path / "scales.csv"
    extra.write_text("file,scale\nb,3\n")
    assert read_scales(extra) == {"b": 3.0}
    assert {o.name: o.scale for o in collect_inputs([str(d)], scales_file=extra)}["b"] == 3.0
    with pytest.raises(FileNotFoundError, match="does not exist"):
        collect_inputs([str(tmp_path / "nope.obj")])
    with pytest.raises(FileNotFoundError, match="matches no file"):
        collect_inputs([str(tmp_path / "*.ply")])
    (tmp_path / "bad.csv").write_text("object,size\na,1\n")
    with pytest.raises(ValueError, match="'object' and 'scale'"):
        read_scales(tmp_path / "bad.csv")
    with pytest.raises(InputError, match="no object"):
        run_batch([], tmp_path / "o")
    with pytest.raises(InputError, match="backend"):
        run_batch([BatchObject("a", str(d / "a.obj"))], tmp_path / "o", backend="spark")


def test_rerun_writes_one_recording_per_object(reference, tmp_path, rerun_bin):
    out = tmp_path / "rr"
    rc = cli_main(["evaluate", str(OBJ / "box.obj"), str(URDF), *SMALL, "--workers", "2", "--rerun", "--out", str(out),
                   "--quiet"])
    assert rc == 0
    for name in ("box", "050"):
        rrd = out / "objects" / name / "run.rrd"
        assert rrd.is_file() and rrd.stat().st_size > 1000
        rec = json.loads((out / "objects" / name / "results.json").read_text())
        assert rec["timings"]["logging"] > 0
        verify = subprocess.run([str(rerun_bin), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60)
        assert verify.returncode == 0, verify.stderr
    assert not list(out.rglob("*.tmp"))
    # recording or not, the results are the same
    assert_same_results(reference[1], out, names=["box", "050"])
