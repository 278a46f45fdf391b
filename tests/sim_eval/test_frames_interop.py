"""The field's frames (issue J, section 3): our Franka files mean what ACRONYM's, GraspGen's and
Contact-GraspNet's mean, checked with their published geometry, not with graspkit's frame code.

* ACRONYM's gripper marker (acronym_tools' create_gripper_marker): finger segments at
  x = +-0.041 m from z = 0.066 to 0.112 m in the hand-base frame of grasps/transforms.
* The Franka's finger collision meshes at the full opening, placed by pybullet's panda.urdf
  (read with yourdfpy) in its panda_hand frame; ACRONYM's base is panda_hand turned so that x is
  the closing axis (+90 deg about z).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import open3d as o3d
import pybullet_data
import pytest
import trimesh
import yourdfpy

from graspkit_cli.main import main
from sim_eval.dataset import read_object_h5

ROOT = Path(__file__).resolve().parents[2]
PANDA = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
BASE_IN_PANDA_HAND = np.array([[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
MARKER_X, MARKER_Z = 0.041, (0.066, 0.112)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    objs = tmp_path_factory.mktemp("objs")
    for name in ("box", "cylinder"):
        shutil.copy(ROOT / "data" / "objects" / f"{name}.obj", objs / f"{name}.obj")
    out = tmp_path_factory.mktemp("ds") / "out"
    rc = main(["dataset", str(objs), "--grasps-per-object", "40", "--directions", "16", "--n-sample", "4000",
               "--depth-jitter", "0", "--out", str(out), "-q"])
    assert rc == 0
    return objs, out


def _scene(mesh: trimesh.Trimesh):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    return scene


def _fingers_at_full_opening() -> list[np.ndarray]:
    """Vertices of the two finger collision meshes at q = 0.04, in the panda_hand frame."""
    u = yourdfpy.URDF.load(str(PANDA), load_meshes=False, build_scene_graph=True,
                           filename_handler=yourdfpy.filename_handler_null)
    u.update_cfg({"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04})
    finger = trimesh.load(PANDA.parent / "meshes" / "collision" / "finger.obj", force="mesh")
    out = []
    for link in ("panda_leftfinger", "panda_rightfinger"):
        c = u.link_map[link].collisions[0]
        T = u.get_transform(link, "panda_hand") @ (c.origin if c.origin is not None else np.eye(4))
        out.append(finger.vertices @ T[:3, :3].T + T[:3, 3])
    return out


def _positives(d):
    keep = d["graspkit/success"].astype(bool) & (d["graspkit/depth_offset"] == 0)
    return d["grasps/transforms"][keep]


def _straddles(T: np.ndarray, scene) -> np.ndarray:
    """Per base pose: the marker's fingers straddle the object (a ray from one marker finger to
    the other, at some height along the fingers, meets it)."""
    zs = np.linspace(*MARKER_Z, 8)
    start = np.stack([np.full_like(zs, -MARKER_X), np.zeros_like(zs), zs, np.ones_like(zs)], 1)  # (Z, 4)
    o = np.einsum("nij,zj->nzi", T, start)[..., :3]
    dirn = np.broadcast_to(T[:, None, :3, 0], o.shape)
    rays = np.concatenate([o, dirn], -1).reshape(-1, 6).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().reshape(len(T), len(zs))
    return (t < 2 * MARKER_X).any(axis=1)


@pytest.mark.parametrize("name", ["box", "cylinder"])
def test_acronym_markers_straddle_the_object_on_our_positives(dataset, name):
    objs, out = dataset
    d = read_object_h5(out / f"{name}.h5")
    mesh = trimesh.load(objs / f"{name}.obj", force="mesh")
    scene = _scene(mesh)
    T = _positives(d)
    assert len(T) >= 10
    assert _straddles(T, scene).mean() >= 0.95
    # the marker's grasp line runs through the contacts of the grasp, along the closing axis
    G = d["graspkit/grasp_frames"][d["graspkit/success"].astype(bool) & (d["graspkit/depth_offset"] == 0)]
    np.testing.assert_allclose(np.abs(np.einsum("ni,ni->n", T[:, :3, 0], G[:, :3, 0])), 1.0, atol=1e-6)


def _deepest(hand: np.ndarray, scene) -> np.ndarray:
    """Per panda_hand pose: the deepest point of either finger mesh inside the object (m, < 0)."""
    deepest = []
    for v in _fingers_at_full_opening():
        pts = np.einsum("nij,vj->nvi", hand[:, :3, :3], v) + hand[:, None, :3, 3]
        sd = scene.compute_signed_distance(o3d.core.Tensor(pts.reshape(-1, 3).astype(np.float32))).numpy()
        deepest.append(sd.reshape(len(hand), -1).min(axis=1))
    return np.minimum(*deepest)


@pytest.mark.parametrize("name", ["box", "cylinder"])
def test_franka_finger_meshes_do_not_penetrate_the_object(dataset, name):
    objs, out = dataset
    d = read_object_h5(out / f"{name}.h5")
    scene = _scene(trimesh.load(objs / f"{name}.obj", force="mesh"))
    base = _positives(d)
    assert (_deepest(base @ np.linalg.inv(BASE_IN_PANDA_HAND), scene) > -0.002).all()  # none > 2 mm inside
    # the check sees a wrong frame: the same poses taken for panda_hand itself (the frame our files
    # used to hold, 90 deg off) put the fingers into the object on most grasps (measured: 97 % / 70 %)
    assert (_deepest(base, scene) < -0.002).mean() > 0.5


def test_graspgen_reads_the_json_after_the_dataset_folder_moved(dataset, tmp_path):
    objs, out = dataset
    moved = tmp_path / "elsewhere" / "dataset"
    shutil.copytree(out, moved)
    data = json.loads((moved / "box.json").read_text())
    # GraspGen: the object's id is object.file, joined to the object root it is given
    assert data["object"]["file"] == "box.obj" and (objs / data["object"]["file"]).is_file()
    h5 = read_object_h5(moved / "box.h5")
    np.testing.assert_allclose(data["grasps"]["transforms"], h5["grasps/transforms"], atol=1e-12)
    assert data["grasps"]["object_in_gripper"] == h5["grasps/qualities/flex/object_in_gripper"].astype(bool).tolist()
    assert "acronym" in data["frame_convention"] and data["file_frame"] == "acronym"
    # and graspkit label reads the moved file back the same way
    lab = tmp_path / "lab"
    assert main(["label", str(moved / "box.json"), "--mesh-root", str(objs), "--out", str(lab), "-q"]) == 0
    got = read_object_h5(lab / "box.h5")
    np.testing.assert_allclose(got["graspkit/grasp_frames"], h5["graspkit/grasp_frames"], atol=1e-9)
