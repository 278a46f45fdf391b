"""`graspkit gripper check`: what it catches (each bad case names the file, link or joint) and
that the shipped grippers pass, self-test included."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from graspkit_cli.main import main
from sim_eval.gripper_check import check_gripper_description, self_test_box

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
    "massless finger": (None, _drop_in_link("left_finger", "<inertial>", "</inertial>"), "masses", "left_finger"),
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


def test_a_weak_gripper_fails_the_self_test(tmp_path):
    """Everything loads, but 0.3 N per finger cannot lift the self-test box: the sim self-test says so."""
    path = _variant(tmp_path, lambda y: y.replace("max_finger_force: 60.0", "max_finger_force: 0.3"))
    checks = check_gripper_description(path, sim_trials=3)
    assert [c.name for c in checks if not c.ok] == ["self_test"]
    assert "0/3 grasps" in checks[-1].message


def test_the_self_test_box_fits_the_gripper():
    from graspkit.gripper import load_gripper

    g = load_gripper("franka_hand")
    v, _ = self_test_box(g)
    size = v.max(0) - v.min(0)
    assert size[0] == pytest.approx(0.04) and v[:, 2].min() == 0.0 and size[2] >= g.box_model.finger_length
