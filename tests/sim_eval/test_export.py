"""Dataset export (issue D, section 3): read the files back and compare with the batch results."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from graspkit.gripper import load_gripper
from graspkit_cli.main import main as cli_main

import h5py
from mujoco_reference import assert_same_frames, root_link_in_mesh_frame

ROOT = Path(__file__).resolve().parents[2]
OBJ = ROOT / "data" / "objects"
URDF = Path(pybullet_data.getDataPath()) / "random_urdfs" / "050" / "050.urdf"


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    d = tmp_path_factory.mktemp("export_batch")
    bad = d / "broken.obj"
    bad.write_text("not a mesh\n")
    out = d / "batch"
    rc = cli_main(["evaluate", str(OBJ / "box.obj"), str(URDF), str(bad), "--top-k", "3", "--n-sample", "4000",
                   "--workers", "2", "--out", str(out), "--quiet"])
    assert rc == 1  # broken.obj
    return out


# ACRONYM's Franka hand base (z = approach, x = closing axis, at the flange), written from its
# published convention: pybullet's panda_hand (fingers along its y) turned +90 deg about z
ACRONYM_BASE_IN_PANDA_HAND = np.array([[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                                       [0.0, 0.0, 0.0, 1.0]])


def mujoco_root_links(rec: dict) -> np.ndarray:
    """(N, 4, 4) the gripper's root link in the object's mesh frame where MuJoCo has it when the
    hand stands at each of the record's trials (the batch's object, pose and gripper)."""
    from sim_eval import GraspEvaluator
    from sim_eval.batch.pipeline import load_object

    v, f, _ = load_object(rec["mesh"], rec["scale"])
    ev = GraspEvaluator(v, f, gripper=load_gripper(rec["gripper"]), object_pose=np.asarray(rec["object_pose"]))
    return root_link_in_mesh_frame(ev, np.array([t["pose"] for t in rec["trials"]]),
                                   np.array([t["open_length"] for t in rec["trials"]]))


def expected(batch: Path, name: str):
    """(record, the ACRONYM transforms: the Franka's hand base where MuJoCo puts panda_hand,
    success, tcp)."""
    rec = json.loads((batch / "objects" / name / "results.json").read_text())
    assert rec["gripper"] == "franka_hand"
    tcp = np.asarray(load_gripper(rec["gripper"]).tcp)
    transforms = mujoco_root_links(rec) @ ACRONYM_BASE_IN_PANDA_HAND[None]
    success = np.array([t["outcome"] == "success" for t in rec["trials"]])
    return rec, transforms, success, tcp


def test_acronym_hdf5(batch, tmp_path, capsys):
    out = tmp_path / "acronym"
    assert cli_main(["export", str(batch), "--format", "acronym", "--out", str(out)]) == 1  # broken.obj failed
    assert "skipped broken: failed in the batch: MeshError: " in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["050.h5", "box.h5"]
    for name in ("box", "050"):
        rec, T, success, tcp = expected(batch, name)
        n = len(rec["trials"])
        with h5py.File(out / f"{name}.h5", "r") as f:
            for key in ("grasps/transforms", "grasps/qualities/flex/object_in_gripper", "object/file", "object/scale",
                        "gripper/type", "gripper/width", "gripper/configuration"):
                assert key in f, key
            assert f["grasps/transforms"].shape == (n, 4, 4)
            assert f["grasps/qualities/flex/object_in_gripper"].shape == (n,)
            assert_same_frames(f["grasps/transforms"][()], T)  # within 1 mm, 1e-3 rad
            np.testing.assert_array_equal(f["grasps/qualities/flex/object_in_gripper"][()], success.astype(float))
            # ACRONYM's meaning for its panda: the open finger joint, (1,); each grasp's open length beside it
            np.testing.assert_allclose(f["gripper/configuration"][()], [0.04])
            np.testing.assert_allclose(f["grasps/open_lengths"][()], [t["open_length"] for t in rec["trials"]], atol=1e-6)
            assert [o.decode() for o in f["grasps/outcomes"][()]] == [t["outcome"] for t in rec["trials"]]
            assert f["gripper/type"][()].decode() == "panda" and f["gripper/name"][()].decode() == rec["gripper"]
            assert f["gripper/width"][()] == pytest.approx(load_gripper(rec["gripper"]).max_opening)
            mesh_file = f["object/file"][()].decode()
            np.testing.assert_allclose(f["object/scale"][()], rec["scale"])
            # back to our world-frame grasp frames
            world = (np.asarray(f["object/pose"][()])[None] @ f["grasps/transforms"][()]
                     @ np.linalg.inv(ACRONYM_BASE_IN_PANDA_HAND)[None] @ f["gripper/tcp"][()][None])
            np.testing.assert_allclose(world, [t["pose"] for t in rec["trials"]], atol=1e-6)
        if name == "box":
            assert mesh_file == str(OBJ / "box.obj")
        else:  # a URDF exports the mesh it names, with its scale
            assert mesh_file.endswith("050.obj") and Path(mesh_file).is_file()


def test_graspgen_json(batch, tmp_path):
    out = tmp_path / "graspgen"
    assert cli_main(["export", str(batch), "--format", "graspgen", "--out", str(out), "--quiet"]) == 1  # broken.obj
    assert sorted(p.name for p in out.iterdir()) == ["050.json", "box.json"]
    for name in ("box", "050"):
        rec, T, success, _ = expected(batch, name)
        data = json.loads((out / f"{name}.json").read_text())
        assert {"transforms", "object_in_gripper"} <= set(data["grasps"])
        assert np.asarray(data["grasps"]["transforms"]).shape == (len(rec["trials"]), 4, 4)
        assert_same_frames(np.asarray(data["grasps"]["transforms"]), T)
        assert data["grasps"]["object_in_gripper"] == success.tolist()
        np.testing.assert_allclose(np.broadcast_to(data["object"]["scale"], np.shape(rec["scale"])), rec["scale"])
        assert data["gripper"]["name"] == rec["gripper"]
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def test_export_errors(tmp_path, capsys):
    assert cli_main(["export", str(tmp_path / "none"), "--format", "acronym", "--out", str(tmp_path / "x")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert cli_main(["export", str(tmp_path / "empty"), "--format", "graspgen", "--out", str(tmp_path / "x")]) == 2


def test_results_and_exports_carry_the_gripper_they_were_made_with(tmp_path):
    """A batch with the user's own gripper.yaml, which is edited (another TCP) and then deleted
    after the batch: the export still uses the copy stored with the results, so its transforms
    are those of the trials, and the files hold that copy and its digest."""
    import shutil

    gdir = tmp_path / "my_gripper"
    shutil.copytree(ROOT / "data" / "grippers" / "parallel_jaw", gdir)
    yaml_path = gdir / "gripper.yaml"
    original = yaml_path.read_text()
    grip = load_gripper(yaml_path)
    out = tmp_path / "batch"
    rc = cli_main(["evaluate", str(OBJ / "box.obj"), "--gripper", str(yaml_path), "--top-k", "2", "--n-sample", "3000",
                   "--out", str(out), "--quiet"])
    assert rc == 0
    rec = json.loads((out / "objects" / "box" / "results.json").read_text())
    assert rec["gripper_yaml"] == original and rec["gripper_sha256"] == grip.digest
    with np.load(out / "objects" / "box" / "grasps.npz", allow_pickle=False) as z:
        assert str(z["gripper_yaml"]) == original
    yaml_path.write_text(original.replace("xyz: [0.0, 0.0, 0.12]", "xyz: [0.0, 0.0, 0.2]"))
    assert np.asarray(load_gripper(yaml_path).tcp)[2, 3] == pytest.approx(0.2)
    yaml_path.unlink()
    assert cli_main(["export", str(out), "--format", "acronym", "--out", str(tmp_path / "ds"), "--quiet"]) == 0
    poses = np.array([t["pose"] for t in rec["trials"]])
    want = np.linalg.inv(np.asarray(rec["object_pose"]))[None] @ poses @ np.linalg.inv(np.asarray(grip.tcp))[None]
    with h5py.File(tmp_path / "ds" / "box.h5", "r") as f:
        np.testing.assert_allclose(f["grasps/transforms"][()], want, atol=1e-9)
        assert f["gripper/description"][()].decode() == original
        assert f["gripper/sha256"][()].decode() == grip.digest
        np.testing.assert_allclose(f["gripper/tcp"][()], grip.tcp, atol=0)


def test_a_linkage_batch_exports_the_root_link_where_mujoco_puts_it(tmp_path):
    """The Robotiq 2F-85 (its pads 14 mm further along the approach when closed than open): both
    formats export, per trial, the root link with the grasp frame's axes (its file frame) where
    MuJoCo had the hand's base_link at that grasp, within 1 mm and 1e-3 rad, and read back to the
    trials' grasp frames; the widest opening's TCP would be more than 2 mm off."""
    out = tmp_path / "batch"
    assert cli_main(["evaluate", str(OBJ / "box.obj"), "--gripper", "robotiq_2f_85", "--top-k", "3", "--n-sample", "3000",
                     "--out", str(out), "--quiet"]) == 0
    rec = json.loads((out / "objects" / "box" / "results.json").read_text())
    g = load_gripper("robotiq_2f_85")
    assert rec["gripper"] == "robotiq_2f_85" and len(rec["trials"]) == 3
    axes = np.eye(4)
    axes[:3, :3] = g.tcp[:3, :3]
    want = mujoco_root_links(rec) @ axes
    poses = np.array([t["pose"] for t in rec["trials"]])
    widest = np.linalg.inv(np.asarray(rec["object_pose"]))[None] @ poses @ np.linalg.inv(g.tcp)[None] @ axes
    assert np.linalg.norm(widest[:, :3, 3] - want[:, :3, 3], axis=1).min() > 0.002
    assert cli_main(["export", str(out), "--format", "acronym", "--out", str(tmp_path / "a"), "--quiet"]) == 0
    with h5py.File(tmp_path / "a" / "box.h5", "r") as f:
        assert_same_frames(f["grasps/transforms"][()], want)
        assert_same_frames(np.asarray(f["object/pose"][()])[None] @ f["grasps/grasp_frames"][()], poses)
    assert cli_main(["export", str(out), "--format", "graspgen", "--out", str(tmp_path / "g"), "--quiet"]) == 0
    data = json.loads((tmp_path / "g" / "box.json").read_text())
    assert_same_frames(np.asarray(data["grasps"]["transforms"]), want)
