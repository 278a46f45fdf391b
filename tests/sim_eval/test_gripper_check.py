"""`graspkit gripper check`: what it catches (each bad case names the file, link or joint) and
that the shipped grippers pass, self-test included."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from graspkit_cli.main import main
from sim_eval.grippers.check import check_gripper_description, self_test_box, self_test_grasps

ROOT = Path(__file__).resolve().parents[2]
PJ = ROOT / "data" / "grippers" / "parallel_jaw"


@pytest.mark.parametrize("name", ["parallel_jaw", "franka_hand"])
def test_shipped_grippers_pass_every_check(name, capsys):
    assert main(["gripper", "check", name]) == 0
    out = capsys.readouterr().out
    assert "all checks passed" in out and "10/10 grasps of the self-test box" in out


def _variant(tmp_path, yaml_edit=None, urdf_edit=None) -> Path:
    d = tmp_path / "g"
    shutil.copytree(PJ, d)
    if yaml_edit:
        y = d / "gripper.yaml"
        y.write_text(yaml_edit(y.read_text()))
    if urdf_edit:
        u = d / "parallel_jaw.urdf"
        u.write_text(urdf_edit(u.read_text()))
    return d / "gripper.yaml"


def _drop_block(text: str, start: str, end: str) -> str:
    i = text.index(start)
    return text[:i] + text[text.index(end, i) + len(end):]


def _drop_in_link(link: str, start: str, end: str):
    """A URDF edit: remove the first ``start``...``end`` block inside ``<link name=link>``."""
    def edit(u: str) -> str:
        i = u.index(f'<link name="{link}"')
        return u[:i] + _drop_block(u[i:], start, end)
    return edit


CASES = {
    "unknown joint": (lambda y: y.replace("{name: right_finger_joint,", "{name: rihgt_finger_joint,"), None,
                      "finger_joints", "'rihgt_finger_joint' is not in"),
    "range beyond limits": (lambda y: y.replace("opening_range: [0.0, 0.1]", "opening_range: [0.0, 0.14]")
                            .replace("max_open_length: 0.1", "max_open_length: 0.14"), None,
                            "finger_joints", "outside its limits"),
    "wrong root link": (lambda y: y.replace("root_link: palm", "root_link: hand"), None, "root_link", "'hand'"),
    "finger without collision": (None, _drop_in_link("right_finger", "<collision>", "</collision>"), "pads",
                                 "right_finger_joint"),
    "malformed yaml": (lambda y: y + "\n  bad: [unclosed\n", None, "description", "gripper.yaml"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_gripper_check_catches(case, tmp_path, capsys):
    yaml_edit, urdf_edit, check, message = CASES[case]
    path = _variant(tmp_path, yaml_edit, urdf_edit)
    checks = check_gripper_description(path, sim_trials=0)
    failed = [c for c in checks if not c.ok]
    assert failed and failed[0].name == check and message in failed[0].message, [(c.name, c.message) for c in checks]
    assert main(["gripper", "check", str(path), "--trials", "0", "-q"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("FAIL") and message in out


def test_a_massless_finger_gets_the_simulations_small_mass_and_a_warning(tmp_path):
    """A finger without <inertial> (compas_fab's Panda has none): the simulation's merge gives it
    0.01 kg with its collision geometry's inertia, as it does for an assembled robot; check warns
    naming the link and the self-test runs on that mass and holds the box."""
    path = _variant(tmp_path, None, _drop_in_link("left_finger", "<inertial>", "</inertial>"))
    checks = {c.name: c for c in check_gripper_description(path, sim_trials=4)}
    assert all(c.ok for c in checks.values()), [(c.name, c.message) for c in checks.values() if not c.ok]
    assert checks["masses"].warn and "'left_finger'" in checks["masses"].message and "0.01 kg" in checks["masses"].message
    assert "4/4 grasps" in checks["self_test"].message


def test_a_weak_gripper_fails_the_self_test(tmp_path):
    """Everything loads, but 0.3 N per finger cannot lift the self-test box: the sim self-test says so."""
    path = _variant(tmp_path, lambda y: y.replace("max_finger_force: 60.0", "max_finger_force: 0.3"))
    checks = check_gripper_description(path, sim_trials=3)
    assert [c.name for c in checks if not c.ok] == ["self_test"]
    assert "0/3 grasps" in checks[-1].message


def test_the_self_test_box_fits_the_gripper():
    """Half the Franka's 80 mm across, 1.25 x 80 mm deep (wider than it opens: every grasp is
    across the narrow side), on the floor, taller than its fingers."""
    from graspkit.gripper import load_gripper

    g = load_gripper("franka_hand")
    v, _ = self_test_box(g)
    size = v.max(0) - v.min(0)
    assert size[0] == pytest.approx(0.04) and size[1] == pytest.approx(0.1) and size[1] > g.max_opening
    assert v[:, 2].min() == 0.0 and size[2] >= g.box_model.finger_length


# --- version 2 (the Robotiq 2F-85 description shipped from `gripper init`) -------------------
RQ = ROOT / "data" / "grippers" / "robotiq_2f_85" / "gripper.yaml"


def _v2_variant(tmp_path, edit) -> Path:
    import yaml

    data = yaml.safe_load(RQ.read_text())
    edit(data)
    path = tmp_path / "rq" / "gripper.yaml"
    path.parent.mkdir()
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _set(*keys_value):
    def edit(d):
        *keys, value = keys_value
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value(d[keys[-1]]) if callable(value) else value
    return edit


def _swap_rows(rows):
    rows = list(rows)
    rows[3], rows[4] = rows[4], rows[3]
    return rows


def _off_by_5mm(rows):
    rows = list(rows)
    rows[10] = rows[10] + 0.005 if rows[10] + 0.005 < rows[9] else rows[10] - 0.001
    return rows


def _pad_middle_3mm_forward(rows):
    """The pad middle of the middle row 3 mm further along the approach than the URDF puts it
    (the openings stay right: only the pad-middle column can tell)."""
    rows = [list(r) for r in rows]
    rows[10][2] += 0.003
    return rows


def _bare_schunk(d):
    import airo_models

    d["urdf"] = str(Path(airo_models.__file__).parent / "grippers" / "schunk_egk40" / "urdf" / "schunk_egk40.urdf")
    d["root_link"] = "base_link"
    d["drive"]["joints"], d["drive"]["mimics"] = ["right_finger_mount_joint", "left_finger_mount_joint"], []
    d["pads"] = ["left_finger_mount", "right_finger_mount"]
    d["kinematics"]["q"] = [[-0.05 * k / 20, 0.05 * k / 20] for k in range(21)]


#: case -> (edit, failing check, message, what the message names besides: "FILE" the yaml's path,
#: else that link or joint)
V2_CASES = {
    "table not monotonic": (_set("kinematics", "opening", _swap_rows), "description", "monotonically", "FILE"),
    "range beyond the table": (lambda d: (_set("opening_range", [0.0015, 0.09])(d), _set("box_model", "max_open_length", 0.09)(d)),
                               "description", "not covered by the kinematics table", "FILE"),
    "axes off the tcp": (_set("axes", "approach", [1.0, 0.0, 0.0]), "description", "axes.approach", "FILE"),
    "table off the URDF": (_set("kinematics", "opening", _off_by_5mm), "kinematics", "forward kinematics of the URDF gives",
                           "FILE"),
    "pad middle off the URDF": (_set("kinematics", "tcp", _pad_middle_3mm_forward), "kinematics",
                                "the table's pad middle (kinematics.tcp) is", "FILE"),
    "box model too small": (lambda d: (_set("box_model", "root_x_width", 0.02)(d), _set("box_model", "x_thickness", 0.002)(d)),
                            "box_model", "below 90 %", "FILE"),
    "pad without geometry": (_set("pads", ["base_link", "right_inner_finger_pad"]), "pads",
                             "'base_link' has no collision geometry", "'base_link'"),
    "mimic that is not one": (_set("drive", "mimics", ["finger_joint"]), "finger_joints", "'finger_joint' is not a <mimic>",
                              "'finger_joint'"),
    "driving a mimic joint": (_set("drive", "joints", ["right_outer_knuckle_joint"]), "finger_joints",
                              "'right_outer_knuckle_joint' mimics 'finger_joint'", "'right_outer_knuckle_joint'"),
    "body without fingertips": (_bare_schunk, "pads", "sold without fingertips", "'left_finger_mount'"),
}


@pytest.mark.parametrize("case", list(V2_CASES))
def test_gripper_check_catches_version_2_problems(case, tmp_path, capsys):
    edit, check, message, names = V2_CASES[case]
    path = _v2_variant(tmp_path, edit)
    checks = check_gripper_description(path, sim_trials=0)
    failed = {c.name: c.message for c in checks if not c.ok}
    assert check in failed and message in failed[check], [(c.name, c.message) for c in checks]
    assert (str(path) if names == "FILE" else names) in failed[check]  # names the file, link or joint
    assert main(["gripper", "check", str(path), "--trials", "0", "-q"]) == 1


def test_the_shipped_linkage_passes_the_file_checks_pad_middles_included():
    """The Robotiq 2F-85's table (gripper init's, unedited) matches forward kinematics of its URDF
    in both columns the trial uses: the opening and the pad middle, which moves 14 mm."""
    checks = check_gripper_description(RQ, sim_trials=0)
    assert [c.name for c in checks if not c.ok] == []
    kin = next(c for c in checks if c.name == "kinematics")
    assert "and its pad middles within 0.00 mm over 21 rows" in kin.message


def test_a_failed_self_test_names_the_likely_cause_per_outcome():
    """Each failed outcome points at the measurement to edit: collisions at the box model (or the
    TCP depth where the box model covers the hulls), misses at the TCP / pad depth, drops at the
    force only when two pads' friction cannot carry 5x the box's weight."""
    from graspkit.gripper import load_gripper
    from sim_eval import GraspEvaluator, GraspTrialCfg
    from sim_eval.grippers.check import self_test_cause

    g = load_gripper("parallel_jaw")  # box model covers its hulls fully
    v, f = self_test_box(g)
    light = GraspEvaluator(v, f, gripper=g)
    heavy = GraspEvaluator(v, f, gripper=g, trial_cfg=GraspTrialCfg(object_mass=20.0))
    assert "the box model or the TCP depth" in self_test_cause(g, ["collision_at_start"], light)
    assert "likely cause: the TCP / pad depth" in self_test_cause(g, ["missed"], light)
    assert "not the force (60 N at the jaws" in self_test_cause(g, ["dropped"], light)
    assert "likely cause: the grip: 60 N at the jaws (drive.force) hold 96 N by friction against the 196.2 N box" \
        in self_test_cause(g, ["slipped"], heavy)


def test_check_warns_when_the_grip_cannot_carry_the_test_box_with_margin(tmp_path, capsys):
    """The 2.94 N self-test box (parallel jaw: 50 x 125 x 120 mm at 400 kg/m^3) against two pads'
    friction (0.8) at 0.5 N each: 0.8 N, less than twice its weight: a warning line (not a failure
    of its own); at 60 N (96 N by friction): ok."""
    from sim_eval.grippers.check import check_gripper_description

    weak = _variant(tmp_path, yaml_edit=lambda t: t.replace("max_finger_force: 60.0", "max_finger_force: 0.5"))
    grip = {c.name: c for c in check_gripper_description(weak, sim_trials=2)}["grip"]
    assert grip.ok and grip.warn and "hold 0.8 N by friction (0.8), 0.3x the self-test box's 2.94 N: less than 2x" in grip.message
    main(["gripper", "check", str(weak), "--trials", "2"])
    assert "warn grip" in capsys.readouterr().out
    strong = {c.name: c for c in check_gripper_description("parallel_jaw", sim_trials=0)}
    assert "grip" not in strong  # only with the self-test (sim_trials > 0)
    ok = {c.name: c for c in check_gripper_description("parallel_jaw", sim_trials=1)}["grip"]
    assert ok.ok and not ok.warn and "32.6x" in ok.message


def test_light_mimic_fingers_hold_their_mimic_under_the_drive_force(tmp_path):
    """The zoo's pads-only Franka at example-robot-data's effort (100 N on one driven joint, 50 N at
    the jaws, on 15 g fingers): MuJoCo's mimic equality, stiff in acceleration, gave way by 8 mm
    under 50 N on so light a pair and the self-test missed or dropped 7 of 10.  The slide joints
    get armature up to the largest slide servo's force / FINGER_ACCEL_LINEAR (100 / 700 kg with the
    finger's 15 g: the one servo pushes its own finger with both jaws' force before the mimic
    passes half on; with 50 N the mimic still gave way by 6.5 mm, and roboplan's FR3, 29 g box
    fingers, missed 1 of 8), all hold and the fingers stay within 4 mm of symmetric."""
    from zoo import PADS_ONLY

    from graspkit.gripper import load_gripper
    from sim_eval import GraspEvaluator
    from sim_eval.physics.config import FINGER_ACCEL_LINEAR

    urdf = tmp_path / "hand.urdf"
    urdf.write_text(PADS_ONLY.replace('effort="20"', 'effort="100"'))
    assert main(["gripper", "init", str(urdf), "--out", str(tmp_path / "g"), "--root-link", "panda_hand"]) == 0
    path = tmp_path / "g" / "gripper.yaml"
    checks = check_gripper_description(path, sim_trials=10)
    assert all(c.ok for c in checks), [(c.name, c.message) for c in checks if not c.ok]
    g = load_gripper(path)
    v, f = self_test_box(g)
    ev = GraspEvaluator(v, f, gripper=g)
    m = ev._runner.model
    dofs = [m.jnt_dofadr[m.joint(n).id] for n in ("panda_finger_joint1", "panda_finger_joint2")]
    assert m.dof_armature[dofs] == pytest.approx(100.0 / FINGER_ACCEL_LINEAR - 0.015)
    P, W = self_test_grasps(g, v, f, ev, 10)
    for pose, r in zip(P, ev.evaluate(P, W, record=True)):
        names, L = list(r.trajectory["link_names"]), np.asarray(r.trajectory["links"])
        hand, a, b = (names.index(n) for n in ("panda_hand", "panda_leftfinger", "panda_rightfinger"))
        xa, xb = (((L[:, k, :3] - L[:, hand, :3]) @ pose[:3, :3])[:, 0] for k in (a, b))
        assert r.success and np.abs(xa + xb).max() < 0.004, (r.outcome, np.abs(xa + xb).max())
    # the pybullet Franka's 0.1 kg fingers at 70 N are heavy enough: no armature
    franka = load_gripper("franka_hand")
    ev = GraspEvaluator(*self_test_box(franka), gripper=franka)
    assert (ev._runner.model.dof_armature[ev._runner.idx.finger_dof] == 0).all()
