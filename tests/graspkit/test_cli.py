"""`graspkit generate` through graspkit_cli.main: outputs, their consistency, errors."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from graspkit_cli.main import main

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"


def _run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_generate_box(tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, stderr = _run(capsys, "generate", str(BOX), "--out", str(out), "--n-sample", "5000")
    assert rc == 0, stderr
    npz, js = out / "grasps.npz", out / "grasps.json"
    assert npz.is_file() and js.is_file()
    assert not list(out.glob("*.tmp"))
    with np.load(npz, allow_pickle=False) as data:
        poses, widths, costs, pairs = data["poses"], data["open_lengths"], data["costs"], data["pairs"]
    summary = json.loads(js.read_text())
    K = poses.shape[0]
    assert poses.shape == (K, 4, 4) and widths.shape == (K,) and costs.shape == (K,)
    assert 0 < K <= 50
    assert pairs.ndim == 3 and pairs.shape[1:] == (2, 3)
    assert summary["success"] is True
    assert summary["n_grasps"] == K == len(summary["grasps"])
    assert summary["n_pairs"] == pairs.shape[0]
    assert summary["n_candidates_checked"] >= K
    assert summary["settings"]["antipodal_sampler_cfg"]["n_sample"] == 5000
    assert summary["settings"]["n_top_grasps"] == 50
    assert summary["approach"] == [0.0, 0.0, -1.0] and summary["scale"] == 1.0
    assert Path(summary["mesh"]) == BOX.resolve()
    for i, g in enumerate(summary["grasps"]):
        assert g["rank"] == i
        np.testing.assert_allclose(np.array(g["pose"]), poses[i], atol=1e-6)
        assert g["open_length"] == pytest.approx(float(widths[i]), abs=1e-6)
        assert g["cost"] == pytest.approx(float(costs[i]), abs=1e-6)
    assert np.all(np.diff(costs) >= -1e-7)
    # grasps from above on the 5 x 8 x 12 cm box: z points down, opening <= max_length
    assert np.all(poses[:, 2, 2] < -math.cos(math.pi / 12) + 1e-5)
    assert np.all((widths > 0.04) & (widths < 0.1))
    # the printed table
    assert "box.obj" in stdout and "grasps.npz" in stdout and "rank" in stdout


def test_generate_options(tmp_path, capsys):
    out = tmp_path / "o"
    rc, stdout, stderr = _run(
        capsys, "generate", str(BOX), "--out", str(out), "--n-sample", "3000", "--top-k", "3",
        "--approach", "0", "1", "0", "--seed", "2", "--scale", "0.9", "--quiet",
    )
    assert rc == 0, stderr
    assert stdout == ""
    summary = json.loads((out / "grasps.json").read_text())
    assert summary["n_grasps"] <= 3
    assert summary["settings"]["n_top_grasps"] == 3
    assert summary["settings"]["antipodal_sampler_cfg"]["seed"] == 2
    assert summary["approach"] == [0.0, 1.0, 0.0] and summary["scale"] == 0.9
    poses = np.load(out / "grasps.npz")["poses"]
    assert np.all(poses[:, 1, 2] > math.cos(math.pi / 12) - 1e-5)  # approach along +y
    # scale 0.9: the narrow side is 4.5 cm (the only one perpendicular to +y and < 10 cm)
    widths = np.load(out / "grasps.npz")["open_lengths"]
    assert len(widths) and np.all((widths > 0.045 - 1e-4) & (widths < 0.045 / math.cos(math.pi / 12) + 1e-4))


def test_missing_mesh(tmp_path, capsys):
    missing = tmp_path / "no_such_mesh.obj"
    rc, stdout, stderr = _run(capsys, "generate", str(missing), "--out", str(tmp_path / "out"))
    assert rc == 2
    assert "error" in stderr and "no_such_mesh.obj" in stderr
    assert not (tmp_path / "out").exists()


def test_garbage_mesh_and_bad_values(tmp_path, capsys):
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00\x01garbage" * 50)
    rc, _, stderr = _run(capsys, "generate", str(bad), "--out", str(tmp_path / "a"))
    assert rc == 2 and "bad.stl" in stderr
    rc, _, stderr = _run(capsys, "generate", str(BOX), "--out", str(tmp_path / "b"), "--n-sample", "0")
    assert rc == 2 and "--n-sample" in stderr and "must be an integer from 1 to" in stderr
    rc, _, stderr = _run(capsys, "generate", str(BOX), "--out", str(tmp_path / "c"), "--scale", "-1")
    assert rc == 2 and "scale" in stderr


def test_no_grasp_exit_code(tmp_path, capsys):
    """An object wider than the gripper: no crash, exit code 1, empty outputs written."""
    import trimesh
    big = trimesh.creation.box([0.2, 0.2, 0.2])
    big.apply_translation([0, 0, 0.1])
    path = tmp_path / "big.obj"
    big.export(path)
    rc, stdout, stderr = _run(capsys, "generate", str(path), "--out", str(tmp_path / "o"), "--n-sample", "2000")
    assert rc == 1
    summary = json.loads((tmp_path / "o" / "grasps.json").read_text())
    assert summary["success"] is False and summary["n_grasps"] == 0 and summary["grasps"] == []
    assert "no collision-free grasp" in stdout


def test_usage_error(capsys):
    assert main(["generate", str(BOX), "--n-sample", "many"]) == 2
    assert "'many' is not an integer" in capsys.readouterr().err


def test_generate_uses_the_gripper_it_is_given(tmp_path, capsys):
    """--gripper (default franka_hand, like evaluate): its largest opening bounds the pairs and
    its box model checks the poses; the file records which gripper it was."""
    out = {}
    for g in ("franka_hand", "parallel_jaw"):
        rc, stdout, _ = _run(capsys, "generate", str(BOX), "--gripper", g, "--n-sample", "3000", "--out", str(tmp_path / g))
        assert rc == 0 and f"with {g}" in stdout
        out[g] = json.loads((tmp_path / g / "grasps.json").read_text())
        assert out[g]["gripper"] == g and len(out[g]["gripper_sha256"]) == 64
    from graspkit.gripper import load_gripper

    for g, summary in out.items():
        cap = load_gripper(g).max_opening
        assert summary["settings"]["antipodal_sampler_cfg"]["max_length"] == cap
        assert all(gr["open_length"] <= cap + 1e-9 for gr in summary["grasps"])
    # the 8 cm side of the box fits the 10 cm parallel jaw but not the Franka's 8 cm opening
    assert any(gr["open_length"] > 0.079 for gr in out["parallel_jaw"]["grasps"])
    assert not any(gr["open_length"] > 0.079 for gr in out["franka_hand"]["grasps"])
    assert main(["generate", str(BOX), "--gripper", "no_such", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()
