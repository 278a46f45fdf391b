"""visualize_collision / visualize_pose log to an active Rerun recording (read back from .rrd)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import rerun as rr
import torch

from graspkit import GraspGenerator, load_mesh

ROOT = Path(__file__).resolve().parents[2]
RERUN = Path(sys.executable).parent / "rerun"


def test_visualize_flags_write_mesh_hulls_and_grasp_boxes(tmp_path):
    v, f = load_mesh(ROOT / "data" / "objects" / "box.obj")
    gen = GraspGenerator(v, f)
    gen.generate()
    path = tmp_path / "grasp.rrd"
    rec = rr.RecordingStream("graspkit_test_visualize")
    rec.save(str(path))
    with rec:
        ok, pose, width = gen.get_grasp_poses(torch.eye(4), [0, 0, -1], visualize_collision=True, visualize_pose=True)
    rec.flush()
    rec.disconnect()
    assert ok
    assert path.stat().st_size > 0
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr
    stats = subprocess.run([str(RERUN), "rrd", "stats", str(path)], capture_output=True, text=True)
    text = stats.stdout + stats.stderr
    for entity in ("/graspkit/object/mesh", "/graspkit/object/hulls/0", "/graspkit/grasps"):
        assert entity in text, f"{entity} missing from the recording:\n{text}"


def test_visualize_without_recording_is_a_logged_no_op(caplog):
    v, f = load_mesh(ROOT / "data" / "objects" / "box.obj")
    gen = GraspGenerator(v, f)
    gen.generate()
    caplog.set_level("INFO", logger="graspkit.visualize")
    ok, _, _ = gen.get_grasp_poses(torch.eye(4), [0, 0, -1], visualize_pose=True)
    assert ok
    assert any("no active Rerun recording" in r.message for r in caplog.records)
