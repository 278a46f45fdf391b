"""Hardening round 2, items 5 and 9.

5. `graspkit export` and `graspkit review` on a batch folder with one damaged object: each
   damage (truncated grasps.npz, a missing array, poses of the wrong shape, NaN or non-rigid
   poses, NaN widths, a record whose "error" is a string, no "mesh", a scale that is a dict, an
   unreadable results.json, ...) skips that object with a message naming the file and the
   problem, exports / shows the others, and exits 1; no traceback.  One real batch (box and
   cylinder, parallel_jaw, top 2 grasps) runs once per module and is copied per test.
9. `graspkit gripper init` on a whole robot: a synthetic chain of revolute links ending in the
   shipped parallel-jaw hand (300 links) is described exactly as the hand alone, quickly, with a
   note that --root-link narrows the search.
"""
from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from lxml import etree

from graspkit_cli.main import main as cli_main

ROOT = Path(__file__).resolve().parents[2]
OBJ = ROOT / "data" / "objects"
HAND = ROOT / "data" / "grippers" / "parallel_jaw" / "parallel_jaw.urdf"


# --- item 5: export and review of a batch with one damaged object --------------------------------

@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("round2_batch") / "batch"
    rc = cli_main(["evaluate", str(OBJ / "box.obj"), str(OBJ / "cylinder.obj"), "--gripper", "parallel_jaw",
                   "--top-k", "2", "--n-sample", "2000", "--workers", "2", "--out", str(out), "--quiet"])
    assert rc == 0
    for name in ("box", "cylinder"):
        rec = json.loads((out / "objects" / name / "results.json").read_text())
        assert rec["status"] == "ok" and len(rec["trials"]) == 2
    return out


def _npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _rewrite_npz(path: Path, edit) -> None:
    arrays = _npz(path)
    edit(arrays)
    path.unlink()
    np.savez(path, **arrays)
    assert path.is_file()


def _rewrite_json(path: Path, edit) -> None:
    rec = json.loads(path.read_text())
    edit(rec)
    path.write_text(json.dumps(rec))


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _nan_pose(a):
    a["poses"][1, 0, 3] = np.nan


def _stretched_pose(a):
    a["poses"][0, :3, :3] *= 1.5


def _failed_with_string_error(r):
    r["status"], r["error"] = "error", "boom"


def _no_mesh(r):
    del r["mesh"]


def _scale_dict(r):
    r["scale"] = {"x": 1}


def _trial_nan_open_length(r):
    r["trials"][0]["open_length"] = float("nan")


#: damage id -> (file of the box object, what to do to it, words of the expected problem)
DAMAGE = {
    "npz_truncated": ("grasps.npz", _truncate, "is not a readable .npz archive"),
    "npz_missing_key": ("grasps.npz", lambda p: _rewrite_npz(p, lambda a: a.pop("open_lengths")),
                        "has no 'open_lengths' array"),
    "npz_pose_shape": ("grasps.npz", lambda p: _rewrite_npz(p, lambda a: a.update(poses=a["poses"].reshape(2, 16))),
                       "'poses' is float32 (2, 16), not (N, 4, 4) floats"),
    "npz_nan_pose": ("grasps.npz", lambda p: _rewrite_npz(p, _nan_pose), "pose 1 is not finite"),
    "npz_non_rigid_pose": ("grasps.npz", lambda p: _rewrite_npz(p, _stretched_pose), "pose 0 is not a rigid transform"),
    "npz_nan_width": ("grasps.npz", lambda p: _rewrite_npz(p, lambda a: a["open_lengths"].__setitem__(0, np.nan)),
                      "open length 0 is nan"),
    "npz_widths_shape": ("grasps.npz",
                         lambda p: _rewrite_npz(p, lambda a: a.update(open_lengths=a["open_lengths"][:1])),
                         "'open_lengths' is float32 (1,), not (2,) floats"),
    "npz_other_run": ("grasps.npz", lambda p: _rewrite_npz(p, lambda a: a.update(
        {k: a[k][:1] for k in ("poses", "open_lengths", "costs", "success", "outcomes")})),
        "holds 1 grasps but results.json lists 2 trials"),
    "npz_missing": ("grasps.npz", lambda p: p.unlink(), "is missing"),
    "json_error_string": ("results.json", lambda p: _rewrite_json(p, _failed_with_string_error),
                          "'error' is a string ('boom')"),
    "json_no_mesh": ("results.json", lambda p: _rewrite_json(p, _no_mesh), "no 'mesh'"),
    "json_scale_dict": ("results.json", lambda p: _rewrite_json(p, _scale_dict),
                        "'scale' is {'x': 1}, not a positive number"),
    "json_truncated": ("results.json", _truncate, "is not valid JSON"),
    "json_not_object": ("results.json", lambda p: p.write_text("[1, 2]"), "holds a list"),
    "json_nan_trial": ("results.json", lambda p: _rewrite_json(p, _trial_nan_open_length),
                       "trial 0's open_length is nan"),
}


@pytest.fixture
def damaged(batch, tmp_path, request):
    """A copy of the batch with the box object damaged as ``DAMAGE[request.param]`` says;
    returns ``(copy, damaged file, expected problem)``."""
    copy = tmp_path / "batch"
    shutil.copytree(batch, copy)
    file, damage, problem = DAMAGE[request.param]
    path = copy / "objects" / "box" / file
    damage(path)
    return copy, path, problem


def _expected_transforms(batch: Path, name: str) -> np.ndarray:
    from graspkit.gripper import load_gripper

    rec = json.loads((batch / "objects" / name / "results.json").read_text())
    tcp = np.asarray(load_gripper(rec["gripper"]).tcp)
    poses = np.array([t["pose"] for t in rec["trials"]])
    return np.linalg.inv(np.asarray(rec["object_pose"]))[None] @ poses @ np.linalg.inv(tcp)[None]


@pytest.mark.parametrize("damaged", list(DAMAGE), indirect=True)
def test_export_skips_the_damaged_object_names_its_file_and_exports_the_rest(damaged, tmp_path, capsys):
    copy, path, problem = damaged
    out = tmp_path / "export"
    assert cli_main(["export", str(copy), "--format", "acronym", "--out", str(out)]) == 1
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    assert f"skipped box: {path}: " in cap.err, cap.err
    assert problem in cap.err, cap.err
    assert "wrote 1 acronym file(s)" in cap.out and "skipped 1 object(s)" in cap.out
    assert sorted(p.name for p in out.iterdir()) == ["cylinder.h5"]  # nothing of the box, not even a temporary
    with h5py.File(out / "cylinder.h5", "r") as f:
        np.testing.assert_allclose(f["grasps/transforms"][()], _expected_transforms(copy, "cylinder"), atol=1e-6)
        assert np.isfinite(f["grasps/transforms"][()]).all()


@pytest.mark.parametrize("damaged", ["npz_nan_pose", "json_scale_dict"], indirect=True)
def test_graspgen_export_skips_it_too(damaged, tmp_path, capsys):
    copy, path, problem = damaged
    out = tmp_path / "export"
    assert cli_main(["export", str(copy), "--format", "graspgen", "--out", str(out), "-q"]) == 1
    cap = capsys.readouterr()
    assert f"skipped box: {path}: " in cap.err and problem in cap.err and "Traceback" not in cap.err
    assert cap.out == ""  # -q: only the per-object failures, on stderr
    assert sorted(p.name for p in out.iterdir()) == ["cylinder.json"]
    data = json.loads((out / "cylinder.json").read_text())
    np.testing.assert_allclose(data["grasps"]["transforms"], _expected_transforms(copy, "cylinder"), atol=1e-6)


def test_an_intact_batch_still_exports_with_exit_0(batch, tmp_path, capsys):
    out = tmp_path / "export"
    assert cli_main(["export", str(batch), "--format", "acronym", "--out", str(out)]) == 0
    assert capsys.readouterr().err == ""
    assert sorted(p.name for p in out.iterdir()) == ["box.h5", "cylinder.h5"]


@pytest.mark.parametrize("damaged", list(DAMAGE), indirect=True)
def test_review_leaves_the_damaged_object_out_and_shows_the_rest(damaged, tmp_path, capsys):
    from rerun.chunk import RrdReader

    copy, path, problem = damaged
    rrd = tmp_path / "review.rrd"
    assert cli_main(["review", str(copy), "--out", str(rrd)]) == 1
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    assert f"skipped box: {path}: " in cap.err and problem in cap.err, cap.err
    assert "1 object(s) not shown" in cap.out
    store = RrdReader(rrd).stream().collect()
    summary = store.summary()
    assert "/batch/objects/cylinder/best/box_model" in summary  # the rest is shown
    assert "/batch/objects/box/best/box_model" not in summary and "/batch/objects/box/mesh" not in summary
    t = store.reader(None, contents="/batch/objects/box/label").to_arrow_table()
    label = t.column("/batch/objects/box/label:Points3D:labels").to_pylist()[0][0]
    assert label.startswith("box: NOT SHOWN") and str(path) in label


def test_review_python_api_warns_for_each_object_not_shown(batch, tmp_path, caplog):
    from sim_eval.records.review import review_batch, write_batch_review

    copy = tmp_path / "batch"
    shutil.copytree(batch, copy)
    _truncate(copy / "objects" / "cylinder" / "grasps.npz")
    res = review_batch(copy, tmp_path / "a.rrd")
    assert list(res.skipped) == ["cylinder"] and "grasps.npz: is not a readable .npz archive" in res.skipped["cylinder"]
    with caplog.at_level(logging.WARNING, logger="sim_eval.records.review"):
        assert write_batch_review(copy, tmp_path / "b.rrd") == tmp_path / "b.rrd"
    assert f"cylinder: not shown: {copy / 'objects' / 'cylinder' / 'grasps.npz'}" in caplog.text


def test_a_damaged_batch_json_is_named_and_unsafe_names_are_not_read(batch, tmp_path, capsys):
    copy = tmp_path / "batch"
    shutil.copytree(batch, copy)
    index = json.loads((copy / "batch.json").read_text())
    index["objects"].append({"name": "../../outside"})
    (copy / "batch.json").write_text(json.dumps(index))
    out = tmp_path / "export"
    assert cli_main(["export", str(copy), "--format", "acronym", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"skipped ../../outside: {copy / 'batch.json'}: object name '../../outside' is not a safe folder name" in err
    assert sorted(p.name for p in out.iterdir()) == ["box.h5", "cylinder.h5"]
    (copy / "batch.json").write_text('{"objects": 3}')
    assert cli_main(["export", str(copy), "--format", "acronym", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{copy / 'batch.json'}: 'objects' is a number, not the list of the batch's objects" in err
    assert "Traceback" not in err
    # review: warns about batch.json and shows the objects found in objects/
    assert cli_main(["review", str(copy), "--out", str(tmp_path / "r.rrd")]) == 0
    err = capsys.readouterr().err
    assert f"{copy / 'batch.json'}: 'objects' is a number" in err and "showing the objects found under objects/" in err


def test_a_damaged_dataset_index_entry_is_skipped_with_its_reason(tmp_path, capsys):
    root = tmp_path / "ds"
    root.mkdir()
    (root / "a.h5").write_bytes(b"the a file")
    (root / "dataset.json").write_text(json.dumps({"objects": [
        {"name": "a", "status": "ok"}, {"name": "b", "status": "error", "error": "boom"}, 5,
        {"name": "c", "status": "error", "error": {"type": "MeshError", "message": "no faces"}}]}))
    out = tmp_path / "out"
    assert cli_main(["export", str(root), "--format", "acronym", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"skipped b: failed in the dataset: {root / 'dataset.json'} says status 'error', error 'boom'" in err
    assert f"skipped #2: {root / 'dataset.json'}: object 2 is '5', not an object with a 'name'" in err
    assert "skipped c: failed in the dataset: MeshError: no faces" in err
    assert (out / "a.h5").read_bytes() == b"the a file"
    (root / "dataset.json").write_text('{"objects": {"a": 1}}')
    assert cli_main(["export", str(root), "--format", "acronym", "--out", str(out)]) == 2
    assert "'objects' is not a list" in capsys.readouterr().err


def test_the_validating_reader_accepts_what_evaluate_writes(batch):
    from sim_eval.records.outputs import read_batch_index, read_object

    index, names = read_batch_index(batch)
    assert names == ["box", "cylinder"] and index["objects"][0]["name"] == "box"
    for name in names:
        obj = read_object(batch, name)
        assert obj.status == "ok" and len(obj.grasps) == len(obj.record["trials"]) == 2
        np.testing.assert_allclose(obj.grasps.poses, [t["pose"] for t in obj.record["trials"]], atol=0)
        assert obj.grasps.outcomes == tuple(t["outcome"] for t in obj.record["trials"])
        assert obj.grasps.poses.dtype == np.float64 and obj.grasps.success.dtype == bool


def test_a_truncated_visuals_cache_is_recomputed(tmp_path, monkeypatch):
    """The same class in the recordings' cache: a truncated visuals-*.npz (a zip cut short) is
    recomputed, not a BadZipFile traceback."""
    from graspkit.gripper import load_gripper
    from sim_eval.physics.replay import cached_link_visuals
    from sim_eval.physics.scene import robot_urdf

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path))
    urdf = robot_urdf(load_gripper("parallel_jaw"))
    links = ["palm", "left_finger", "right_finger"]
    first = cached_link_visuals(urdf, links)
    (stored,) = urdf.parent.glob("visuals-*.npz")
    _truncate(stored)
    again = cached_link_visuals(urdf, links)
    assert sorted(again) == sorted(first)
    for name in first:
        for a, b in zip(again[name], first[name], strict=True):
            np.testing.assert_array_equal(a.vertices, b.vertices)
    assert sorted(_npz(stored)["links"]) == sorted(links)  # rewritten whole


# --- item 9: gripper init on a whole robot -------------------------------------------------------

def robot_with_hands(path: Path, n_links: int, hands: int = 1) -> Path:
    """A URDF of ``n_links`` links: a base, ``hands`` chains of revolute links (alternating
    axes, each link a small cylinder) from the base, each ending in the shipped parallel-jaw hand
    (welded by a fixed joint; with several hands, their links and joints are prefixed ``h<i>_``)."""
    hand = etree.parse(str(HAND)).getroot()
    hand_links = len(hand.findall("link"))
    per_arm = (n_links - 1) // hands - hand_links
    assert per_arm >= 1 and 1 + hands * (per_arm + hand_links) == n_links
    robot = etree.Element("robot", name=f"robot{n_links}")
    for m in hand.findall("material"):
        robot.append(m)
    base = etree.SubElement(robot, "link", name="base")
    col = etree.SubElement(base, "collision")
    etree.SubElement(etree.SubElement(col, "geometry"), "box", size="0.2 0.2 0.05")

    def sub(parent, tag, **attrs):
        return etree.SubElement(parent, tag, **attrs)

    for h in range(hands):
        pre = f"h{h}_" if hands > 1 else ""
        above = "base"
        for i in range(per_arm):
            link = sub(robot, "link", name=f"{pre}arm_{i}")
            inertial = sub(link, "inertial")
            sub(inertial, "mass", value="0.5")
            sub(inertial, "inertia", ixx="1e-3", ixy="0", ixz="0", iyy="1e-3", iyz="0", izz="1e-3")
            col = sub(link, "collision")
            sub(col, "origin", xyz="0 0 0.025", rpy="0 0 0")
            sub(sub(col, "geometry"), "cylinder", radius="0.02", length="0.05")
            j = sub(robot, "joint", name=f"{pre}arm_joint_{i}", type="revolute")
            sub(j, "parent", link=above)
            sub(j, "child", link=f"{pre}arm_{i}")
            sub(j, "origin", xyz=f"{0.3 * h} 0 0.05", rpy="0 0 0")
            sub(j, "axis", xyz="0 1 0" if i % 2 else "0 0 1")
            sub(j, "limit", lower="-0.5", upper="0.5", effort="50", velocity="1")
            above = f"{pre}arm_{i}"
        for el in hand:
            if el.tag not in ("link", "joint"):
                continue
            el = etree.fromstring(etree.tostring(el))
            el.set("name", pre + el.get("name"))
            for ref in el.iter("parent", "child"):
                ref.set("link", pre + ref.get("link"))
            for ref in el.iter("mimic"):
                ref.set("joint", pre + ref.get("joint"))
            robot.append(el)
        j = sub(robot, "joint", name=f"{pre}flange_joint", type="fixed")
        sub(j, "parent", link=above)
        sub(j, "child", link=f"{pre}palm")
        sub(j, "origin", xyz="0 0 0.05", rpy="0 0 0")
    etree.ElementTree(robot).write(str(path), pretty_print=True, xml_declaration=True, encoding="utf-8")
    return path


def _description(path: Path) -> dict:
    """A written gripper.yaml without what names the file (name, urdf)."""
    data = yaml.safe_load(path.read_text())
    return {k: v for k, v in data.items() if k not in ("name", "urdf")}


def _init_cli(urdf: Path, out: Path, *extra) -> int:
    return cli_main(["gripper", "init", str(urdf), "--out", str(out), "--name", "g", *extra])


def test_init_on_a_300_link_robot_finds_the_hand_it_finds_alone(tmp_path, capsys):
    robot = robot_with_hands(tmp_path / "robot300.urdf", 300)
    assert _init_cli(HAND, tmp_path / "alone", "-q") == 0
    capsys.readouterr()
    assert _init_cli(robot, tmp_path / "robot") == 0
    cap = capsys.readouterr()
    alone, found = _description(tmp_path / "alone" / "gripper.yaml"), _description(tmp_path / "robot" / "gripper.yaml")
    assert found["root_link"] == alone["root_link"] == "palm"
    assert found["pads"] == alone["pads"] == ["left_finger", "right_finger"]
    assert found["drive"] == alone["drive"] and found["drive"]["joints"] == ["left_finger_joint"]
    assert found["drive"]["mimics"] == ["right_finger_joint"]  # not one of the 295 arm joints
    assert found["opening_range"] == alone["opening_range"] == [0.0, 0.1]
    assert found == alone  # kinematics table, TCP, axes and box model too
    # said early (before any measurement), and how the hand was found is in the file
    note = "robot300.urdf has 300 links and no root link was given"
    assert note in cap.err and "--root-link LINK" in cap.err and "narrow the search" in cap.err
    text = (tmp_path / "robot" / "gripper.yaml").read_text()
    assert "# guessed: a robot; the hand is the subtree under 'palm'" in text and "--root-link palm" in text
    assert sorted(p.name for p in (tmp_path / "robot").iterdir()) == ["gripper.yaml"]


def test_with_root_link_the_robot_gives_the_same_and_no_note(tmp_path, capsys):
    robot = robot_with_hands(tmp_path / "robot300.urdf", 300)
    assert _init_cli(HAND, tmp_path / "alone", "-q") == 0
    assert _init_cli(robot, tmp_path / "robot", "--root-link", "palm") == 0
    cap = capsys.readouterr()
    assert "no root link was given" not in cap.err and "WARNING" not in cap.err
    assert _description(tmp_path / "robot" / "gripper.yaml") == _description(tmp_path / "alone" / "gripper.yaml")
    assert "guessed: a robot" not in (tmp_path / "robot" / "gripper.yaml").read_text()


def test_the_root_link_note_is_for_urdfs_over_the_threshold_only(tmp_path, caplog):
    from sim_eval.grippers.init import ROOT_LINK_HINT, measure_gripper

    small = robot_with_hands(tmp_path / "small.urdf", ROOT_LINK_HINT)
    big = robot_with_hands(tmp_path / "big.urdf", ROOT_LINK_HINT + 1)
    with caplog.at_level(logging.WARNING, logger="sim_eval.grippers.init"):
        assert measure_gripper(small).pads == ("left_finger", "right_finger")
        assert "no root link was given" not in caplog.text
        assert measure_gripper(big, root_link="palm").pads == ("left_finger", "right_finger")
        assert "no root link was given" not in caplog.text
        assert measure_gripper(big).pads == ("left_finger", "right_finger")
    (rec,) = [r for r in caplog.records if "no root link was given" in r.getMessage()]
    assert rec.levelno == logging.WARNING and f"big.urdf has {ROOT_LINK_HINT + 1} links" in rec.getMessage()


def test_the_panda_arm_without_root_link_is_described_as_its_hand(tmp_path):
    """A real robot: the whole pybullet Panda (arm and hand) gives the description that
    --root-link panda_hand gives (the hand is the lowest link carrying both finger joints)."""
    import pybullet_data

    from sim_eval.grippers.init import _load, description_yaml, hand_roots, measure_gripper

    panda = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
    assert hand_roots(_load(panda)) == ["panda_hand"]
    assert hand_roots(_load(HAND)) == []  # a gripper alone: its own root, as before
    whole, hand = measure_gripper(panda), measure_gripper(panda, root_link="panda_hand")
    assert whole.root_link == "panda_hand" and whole.pads == hand.pads and whole.drive == hand.drive
    strip = lambda text: [line for line in text.splitlines() if "guessed: a robot" not in line]  # noqa: E731
    assert strip(description_yaml(whole, tmp_path)) == strip(description_yaml(hand, tmp_path))


def test_two_hands_are_an_explained_error_asking_for_root_link(tmp_path, capsys):
    from sim_eval.grippers.init import GripperInitError, measure_gripper

    robot = robot_with_hands(tmp_path / "two.urdf", 1 + 2 * 10, hands=2)
    with pytest.raises(GripperInitError, match=r"2 subtrees that measure as parallel grippers, under "
                                               r"\['h0_palm', 'h1_palm'\] \(6 actuated joints above, 6 actuated "
                                               r"joints above\); give --root-link"):  # a tie: no arm is longer
        measure_gripper(robot)
    assert measure_gripper(robot, root_link="h1_palm").pads == ("h1_left_finger", "h1_right_finger")
    assert _init_cli(robot, tmp_path / "g") == 2
    err = capsys.readouterr().err
    assert "give --root-link of the one to describe" in err and "Traceback" not in err
    assert not (tmp_path / "g" / "gripper.yaml").exists()


def test_forward_kinematics_agree_with_yourdfpy(tmp_path):
    """The one-pass forward kinematics of gripper init against yourdfpy's scene graph: a
    linkage with mimic joints (Robotiq 2F-85) and an arm chain with every joint moved."""
    import airo_models
    import yourdfpy

    from sim_eval.grippers.init import _base_link, _Hand, _load

    robotiq = Path(airo_models.__file__).parent / "grippers" / "robotiq_2f_85" / "urdf" / "robotiq_2f_85.urdf"
    chain = robot_with_hands(tmp_path / "chain.urdf", 12)
    rng = np.random.default_rng(0)
    for urdf in (robotiq, chain):
        robot = _load(urdf)
        root = _base_link(robot)
        hand = _Hand(robot, root, urdf)
        ref = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False,
                                 filename_handler=yourdfpy.filename_handler_null)
        for _ in range(3):
            q = {n: float(rng.uniform(robot.joint_map[n].limit.lower, robot.joint_map[n].limit.upper))
                 for n in robot.actuated_joint_names}
            ref.update_cfg(q)
            T = hand.transforms(q)
            assert set(T) == set(robot.link_map)
            for link, t in T.items():
                np.testing.assert_allclose(t, ref.get_transform(link, root), atol=1e-12, err_msg=f"{urdf.name} {link}")


def test_stages_are_reported_and_the_cli_prints_them_when_it_takes_long(tmp_path, capsys, monkeypatch):
    import graspkit_cli.gripper as cli_gripper
    from sim_eval.grippers.init import measure_gripper

    robot = robot_with_hands(tmp_path / "robot40.urdf", 40)
    stages: list[str] = []
    measure_gripper(robot, progress=stages.append)
    assert stages[0] == f"reading {robot}"
    assert [s.split(" ")[0] for s in stages] == ["reading", "a", "reading", "sweeping", "tabulating", "sizing"]
    assert "looking for the hand under 1 candidate root link(s): palm" in stages[1]
    monkeypatch.setattr(cli_gripper, "PROGRESS_AFTER_S", 0.0)  # every run "takes long"
    assert _init_cli(robot, tmp_path / "g") == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("graspkit gripper init: ")]
    assert len(lines) == 7 and "sweeping 1 driven joint(s) under 'palm'" in lines[3]
    assert lines[-1].startswith("graspkit gripper init: reading the description back and checking the box model")
    assert _init_cli(robot, tmp_path / "h", "--no-progress") == 0
    assert "graspkit gripper init: " not in capsys.readouterr().err


@pytest.mark.parametrize("joints, message", [
    ('<joint name="j1" type="prismatic"><parent link="base"/><child link="a"/><axis xyz="1 0 0"/>'
     '<limit lower="0" upper="0.05" effort="10" velocity="1"/></joint>'
     '<joint name="j2" type="fixed"><parent link="a"/><child link="b"/></joint>'
     '<joint name="j3" type="fixed"><parent link="b"/><child link="a"/></joint>',
     r"link 'a' is the child of the joints \['j1', 'j3'\]; a URDF's links form a tree"),
    ('<joint name="j2" type="fixed"><parent link="a"/><child link="b"/></joint>'
     '<joint name="j3" type="prismatic"><parent link="b"/><child link="a"/><axis xyz="1 0 0"/>'
     '<limit lower="0" upper="0.05" effort="10" velocity="1"/></joint>',
     r"the links a, b are in a loop of joints \(no root link above them\)"),
])
def test_a_urdf_whose_joints_are_no_tree_is_refused_not_walked_forever(tmp_path, joints, message):
    """The one-pass kinematics walk down the tree; without yourdfpy's scene graph (which used to
    refuse these by accident) the tree is checked first."""
    from sim_eval.grippers.init import GripperInitError, measure_gripper

    box = '<collision><geometry><box size="0.01 0.03 0.08"/></geometry></collision>'
    urdf = tmp_path / "loop.urdf"
    urdf.write_text(f'<robot name="loop"><link name="base">{box}</link><link name="a">{box}</link>'
                    f'<link name="b">{box}</link>{joints}</robot>')
    with pytest.raises(GripperInitError, match=message):
        measure_gripper(urdf)


def test_a_root_link_above_the_arm_is_told_where_the_hand_is(tmp_path):
    from sim_eval.grippers.init import GripperInitError, measure_gripper

    robot = robot_with_hands(tmp_path / "robot40.urdf", 40)
    with pytest.raises(GripperInitError, match=r"the subtree under 'arm_0' holds an arm - actuated joints carrying "
                                               r"others - and the hand looks to be under palm: give that --root-link"):
        measure_gripper(robot, root_link="arm_0")


def test_an_object_without_trials_is_valid_and_exported_with_zero_grasps(batch, tmp_path, capsys):
    """What `evaluate` writes for an object without a collision-free grasp passes the checks."""
    copy = tmp_path / "batch"
    shutil.copytree(batch, copy)

    def no_trials(r):
        r.update(trials=[], best_rank=None, top_k_precision=None, top1_outcome=None)
        r["counts"].update(trials=0, successes=0, collision_free_poses=0)

    _rewrite_json(copy / "objects" / "box" / "results.json", no_trials)
    _rewrite_npz(copy / "objects" / "box" / "grasps.npz", lambda a: a.update(
        {k: a[k][:0] for k in ("poses", "open_lengths", "costs", "success", "outcomes")}))
    out = tmp_path / "export"
    assert cli_main(["export", str(copy), "--format", "acronym", "--out", str(out), "-q"]) == 0
    assert capsys.readouterr().err == ""
    with h5py.File(out / "box.h5", "r") as f:
        assert f["grasps/transforms"].shape == (0, 4, 4)
    assert cli_main(["review", str(copy), "--out", str(tmp_path / "r.rrd"), "-q"]) == 0
