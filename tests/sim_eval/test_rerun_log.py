"""Rerun logs of an object's run, read back from the .rrd with the rerun CLI; and the demo."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from sim_eval.cli import main as cli_main
from sim_eval.pipeline import ObjectJob, run_object
from sim_eval.rerun_log import log_object_run

ROOT = Path(__file__).resolve().parents[2]
RERUN = Path(sys.executable).parent / "rerun"
BOX = ROOT / "data" / "objects" / "box.obj"


def rrd_stats(path: Path) -> str:
    out = subprocess.run([str(RERUN), "rrd", "stats", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout + out.stderr


@pytest.fixture(scope="module")
def box_run():
    return run_object(ObjectJob(str(BOX), top_k=3, n_sample=4000, record=True))


def test_rrd_has_scene_grasps_trials_plots_and_a_sim_time_timeline(box_run, tmp_path):
    record, _, extras = box_run
    path = log_object_run(tmp_path / "box.rrd", record, extras)
    assert path.is_file() and path.stat().st_size > 10_000
    assert not list(tmp_path.glob("*.tmp"))
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr
    stats = rrd_stats(path)
    for entity in ("/world/object/mesh", "/world/object/hulls/0", "/world/pairs", "/world/grasps/by_rank",
                   "/world/grasps/by_outcome", "/world/trials/0/object", "/world/trials/0/gripper",
                   "/world/trials/0/object/mesh", "/plots/trial_0/opening", "/plots/trial_0/lift",
                   "/plots/trial_0/drift", "/log"):
        assert entity in stats, f"{entity} missing"
    m = re.search(r"^sim_time: (\d+)", stats, re.M)
    assert m and int(m.group(1)) > 0, "no chunks on the sim_time timeline"
    assert "TextLog" in stats and "Transform3D" in stats and "Scalars" in stats
    printed = subprocess.run([str(RERUN), "rrd", "print", "-vv", str(path)], capture_output=True, text=True, timeout=60)
    assert "index_name: sim_time" in printed.stdout  # the trial data is indexed by sim_time


def test_recording_is_free_when_off_and_does_not_change_outcomes(box_run):
    record, _, extras = box_run
    assert all(r.trajectory is not None and len(r.trajectory["t"]) > 10 for r in extras["results"])
    plain, _, extras2 = run_object(ObjectJob(str(BOX), top_k=3, n_sample=4000, record=False))
    assert all(r.trajectory is None for r in extras2["results"])
    strip = lambda rec: [{k: v for k, v in t.items() if k != "wall_time"} for t in rec["trials"]]  # noqa: E731
    assert strip(plain) == strip(record)


def test_demo_writes_results_and_recording_and_says_how_to_open_it(tmp_path, capsys):
    rc = cli_main(["demo", "--mesh", str(BOX), "--top-k", "3", "--out", str(tmp_path)])
    assert rc == 0
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["best_rank"] == 0 and len(data["trials"]) == 3
    assert "logging" in data["timings"]
    assert (tmp_path / "demo.rrd").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert f"rerun {tmp_path / 'demo.rrd'}" in out and "confirmed best grasp: rank 0" in out
