"""`graspkit label`: simulation labels for grasps made elsewhere (issue J, section 1).

The input files are written here from the published layouts alone: an ACRONYM h5
(grasps/transforms of the Franka hand base: z = approach, x = closing axis, the pads' line
0.1034 m out along z; grasps/qualities/flex/object_in_gripper; object/file relative to a mesh
root) and a GraspGen JSON (object.file, object.scale, grasps.transforms,
grasps.object_in_gripper). None of graspkit's own frame code builds them."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from graspkit_cli.main import main
from sim_eval.dataset import read_object_h5

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"  # 5 x 8 x 12 cm (x, y, z), its base at z = 0
PAD_LINE = 0.1034  # ACRONYM's Franka: the pads' middle this far out along z from the hand base
TCP_DEPTH = 0.0891  # graspkit's Franka grasp point (gripper.yaml tcp) from the same base


def acronym_base(contact, x, z):
    x, z = np.asarray(x, float), np.asarray(z, float)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    T[:3, 3] = np.asarray(contact, float) - PAD_LINE * z
    return T


C = np.array([0.0, 0.0, 0.06])
GRASPS = np.stack([
    acronym_base(C + [0, 0, 0.03], (1, 0, 0), (0, 0, -1)),   # from above across the 5 cm side: holds
    acronym_base(C + [0, 0.02, 0], (1, 0, 0), (0, -1, 0)),   # from the side (+y), pads 2 cm in: holds
    acronym_base(C - [0, 0, 0.03], (1, 0, 0), (0, 0, 1)),    # from below: holds when free, floor in the way else
    acronym_base(C + [0, 0.15, 0], (1, 0, 0), (0, 0, -1)),   # 15 cm beside the box: missed
    acronym_base(C + [0, 0, 0.09], (1, 0, 0), (0, 0, -1)),   # pads 3 cm above the top: missed
])
LABELS = np.array([1, 1, 1, 0, 1], np.int8)  # the "other simulator" got the last one wrong
FREE = ["success", "success", "success", "missed", "missed"]


def write_acronym(path: Path, mesh_ref: str, T=GRASPS, labels=LABELS, scale=1.0, **physics) -> Path:
    with h5py.File(path, "w") as f:
        for k, v in physics.items():  # object/mass, object/friction as ACRONYM writes them
            f[f"object/{k}"] = v
        f["grasps/transforms"] = T
        f["grasps/qualities/flex/object_in_gripper"] = labels
        f["object/file"] = mesh_ref
        f["object/scale"] = scale
        f["gripper/type"] = "panda"
        f["gripper/configuration"] = np.array([0.04])
    return path


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("acronym")
    (root / "meshes" / "Box").mkdir(parents=True)
    shutil.copy(BOX, root / "meshes" / "Box" / "b1.obj")
    (root / "grasps").mkdir()
    write_acronym(root / "grasps" / "Box_b1_1.0.h5", "meshes/Box/b1.obj")
    return root


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def labelled(tree, tmp_path_factory):
    out = tmp_path_factory.mktemp("labelled") / "out"
    assert main(["label", str(tree / "grasps" / "Box_b1_1.0.h5"), "--mesh-root", str(tree), "--out", str(out), "-q"]) == 0
    return out


def test_an_acronym_file_is_labelled_free_floating_in_its_order(labelled):
    d = read_object_h5(labelled / "Box_b1_1.0.h5")
    assert list(d["graspkit/outcome"]) == FREE
    np.testing.assert_array_equal(d["grasps/qualities/flex/object_in_gripper"], [1, 1, 1, 0, 0])
    np.testing.assert_array_equal(d["graspkit/input_label"], LABELS)  # the input's own label beside ours
    np.testing.assert_array_equal(d["grasps/transforms"], GRASPS)  # the input's poses, as read
    # the grasp frame: the same axes, the grasp point 0.0891 m out along the approach from the base
    want = GRASPS.copy()
    want[:, :3, 3] += TCP_DEPTH * GRASPS[:, :3, 2]
    np.testing.assert_allclose(d["graspkit/grasp_frames"], want, atol=1e-12)
    np.testing.assert_allclose(d["graspkit/open_length"], 0.08)  # ACRONYM gives the full opening
    assert d["gripper/type"] == "panda" and d["object/file"] == "meshes/Box/b1.obj"
    assert "unstable" not in set(d["graspkit/outcome"])


def test_the_summary_says_how_the_labels_compare(labelled):
    index = json.loads((labelled / "label.json").read_text())
    conf = index["totals"]["confusion"]
    assert conf == {"input_1_ours_1": 3, "input_1_ours_0": 1, "input_0_ours_1": 0, "input_0_ours_0": 1, "n": 5,
                    "agreement": 0.8}
    assert index["support"] == "free" and index["inputs"][0]["format"] == "acronym"
    md = (labelled / "label_summary.md").read_text()
    assert "**80.0 %** of 5 labelled grasps" in md and "| 1 | 3 | 1 |" in md and "| 0 | 0 | 1 |" in md


def test_on_a_floor_the_grasp_from_below_hits_it(tree, tmp_path):
    out = tmp_path / "out"
    assert main(["label", str(tree / "grasps" / "Box_b1_1.0.h5"), "--mesh-root", str(tree), "--support", "floor",
                 "--out", str(out), "-q"]) == 0
    d = read_object_h5(out / "Box_b1_1.0.h5")
    assert list(d["graspkit/outcome"]) == ["success", "success", "collision_at_start", "missed", "missed"]


def test_a_graspgen_json_gets_the_same_labels(tree, labelled, tmp_path):
    j = tmp_path / "box_grasps.json"
    j.write_text(json.dumps({"object": {"file": "meshes/Box/b1.obj", "scale": 1.0},
                             "grasps": {"transforms": GRASPS.tolist(), "object_in_gripper": LABELS.astype(bool).tolist()}}))
    out = tmp_path / "out"
    assert main(["label", str(j), "--mesh-root", str(tree), "--out", str(out), "-q"]) == 0
    d = read_object_h5(out / "box_grasps.h5")
    assert list(d["graspkit/outcome"]) == FREE and d["record"]["format"] == "graspgen"


def test_a_mesh_far_from_its_own_origin_gets_the_same_labels(tree, labelled, tmp_path):
    """ShapeNet-derived sets: the mesh lies metres from its own origin, and so do the grasps."""
    import trimesh

    far = trimesh.load(BOX, force="mesh")
    far.apply_translation([2.7, -1.3, 0.4])
    (tmp_path / "m").mkdir()
    far.export(tmp_path / "m" / "far.obj")
    T = GRASPS.copy()
    T[:, :3, 3] += [2.7, -1.3, 0.4]
    write_acronym(tmp_path / "far.h5", "m/far.obj", T=T)
    out = tmp_path / "out"
    assert main(["label", str(tmp_path / "far.h5"), "--mesh-root", str(tmp_path), "--out", str(out), "-q"]) == 0
    assert list(read_object_h5(out / "far.h5")["graspkit/outcome"]) == FREE


def test_resume_keeps_a_complete_output_and_redoes_a_damaged_one(tree, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["label", str(tree / "grasps" / "Box_b1_1.0.h5"), "--mesh-root", str(tree), "--out", str(out)]
    assert main(args + ["-q"]) == 0
    h5 = out / "Box_b1_1.0.h5"
    stamp = h5.stat().st_mtime_ns
    rc, _, err = run(capsys, *args, "--resume")
    assert rc == 0 and "1 file(s) already labelled" in err and h5.stat().st_mtime_ns == stamp
    with h5py.File(h5, "r+") as f:
        f["grasps/transforms"][0, 0, 0] = np.nan
    rc, _, err = run(capsys, *args, "--resume")
    assert rc == 0 and "already labelled" not in err
    assert np.isfinite(read_object_h5(h5)["grasps/transforms"]).all()


@pytest.mark.parametrize("case, message", [
    ("missing mesh", "was not found (tried"),
    ("nan", "holds NaN or infinite values"),
    ("not rigid", "is not rigid"),
    ("label count", "holds 4 labels for 5 grasps"),
    ("labels not 0/1", "values other than 0/1"),
    ("no transforms", "has no grasps/transforms"),
    ("negative mass", "object/mass is -1.0; it must be a positive number"),
    ("friction not a number", "object/friction 'rubber' is not a number"),
    ("suffix", "give ACRONYM .h5, GraspGen .json or graspkit .npz files"),
])
def test_bad_grasp_files_are_refused_naming_the_file(tree, tmp_path, capsys, case, message):
    path = tmp_path / "bad.h5"
    if case == "missing mesh":
        write_acronym(path, "meshes/Box/nope.obj")
    elif case == "nan":
        T = GRASPS.copy()
        T[2, 1, 3] = np.nan
        write_acronym(path, "meshes/Box/b1.obj", T=T)
    elif case == "not rigid":
        write_acronym(path, "meshes/Box/b1.obj", T=GRASPS * 1.5)
    elif case == "label count":
        write_acronym(path, "meshes/Box/b1.obj", labels=LABELS[:4])
    elif case == "labels not 0/1":
        write_acronym(path, "meshes/Box/b1.obj", labels=np.array([0, 1, 2, 0, 1], np.int8))
    elif case == "negative mass":
        write_acronym(path, "meshes/Box/b1.obj", mass=-1.0)
    elif case == "friction not a number":
        write_acronym(path, "meshes/Box/b1.obj", friction="rubber")
    elif case == "no transforms":
        with h5py.File(path, "w") as f:
            f["object/file"] = "meshes/Box/b1.obj"
    else:
        path = tmp_path / "bad.csv"
        path.write_text("x")
    out = tmp_path / "out"
    rc, _, err = run(capsys, "label", path, "--mesh-root", tree, "--out", out)
    assert rc == 2 and message in err and str(path) in err and "Traceback" not in err, err
    assert not out.exists()  # refused before anything is written


def test_labels_carry_a_margin_and_the_summary_counts_the_marginal_ones(labelled):
    d = read_object_h5(labelled / "Box_b1_1.0.h5")
    m = d["graspkit/margin"]
    held = d["graspkit/outcome"] == "success"
    assert (m[held] > 0).all() and (m[held] <= 1).all() and np.isnan(m[~held]).all()  # the misses: no threshold
    rec = d["record"]
    assert rec["marginal"] == int((np.abs(m[held]) < 0.25).sum())
    assert f"{rec['marginal']} labels are marginal" in (labelled / "label_summary.md").read_text()


def test_the_mass_and_friction_a_file_states_are_what_its_grasps_are_judged_with(tree, tmp_path):
    """ACRONYM's files state the object's mass and friction their simulator used: a 5 kg box at
    friction 0.15 cannot be held by the Franka's 2 x 70 N (2 x 0.15 x 70 = 21 N < 49 N), while the
    same grasps at the trial's own density (0.48 kg) and friction 0.8 hold; --no-file-physics
    goes back to those."""
    path = write_acronym(tmp_path / "heavy.h5", "meshes/Box/b1.obj", T=GRASPS[:2], labels=LABELS[:2],
                         mass=5.0, friction=0.15)
    out = tmp_path / "out"
    assert main(["label", str(path), "--mesh-root", str(tree), "--out", str(out), "-q"]) == 0
    d = read_object_h5(out / "heavy.h5")
    rec = d["record"]
    assert rec["physics_from_file"] == ["friction", "object_mass"]
    assert rec["object_mass"] == pytest.approx(5.0, rel=1e-9) and rec["friction"] == pytest.approx(0.15)
    assert not d["graspkit/success"].any(), list(d["graspkit/outcome"])
    out2 = tmp_path / "own"
    assert main(["label", str(path), "--mesh-root", str(tree), "--out", str(out2), "--no-file-physics", "-q"]) == 0
    d2 = read_object_h5(out2 / "heavy.h5")
    assert d2["record"]["physics_from_file"] == [] and d2["record"]["object_mass"] == pytest.approx(400 * 0.05 * 0.08 * 0.12, rel=0.02)
    assert list(d2["graspkit/outcome"]) == ["success", "success"]
