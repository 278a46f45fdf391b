"""`graspkit gripper init`: a gripper.yaml measured from a URDF by forward kinematics, checked
against descriptions measured by hand (the shipped ones) and through `gripper check`."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from graspkit.gripper import load_gripper
from graspkit_cli.main import main
from sim_eval.gripper_init import GripperInitError, measure_gripper

ROOT = Path(__file__).resolve().parents[2]
PANDA = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"


def _init(tmp_path, urdf, *extra) -> Path:
    out = tmp_path / "g"
    assert main(["gripper", "init", str(urdf), "--out", str(out), "-q", *extra]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["gripper.yaml"]  # nothing else is written
    return out / "gripper.yaml"


def test_parallel_jaw_is_measured_as_its_hand_written_description(tmp_path):
    shipped = load_gripper("parallel_jaw")
    g = load_gripper(_init(tmp_path, shipped.urdf_path))
    assert [j.name for j in g.finger_joints] == [j.name for j in shipped.finger_joints]
    assert [j.gain for j in g.finger_joints] == pytest.approx([1.0, 1.0], abs=1e-6)
    assert g.opening_offset == pytest.approx(0.0, abs=1e-6)
    assert g.opening_range == pytest.approx(shipped.opening_range, abs=1e-6)
    np.testing.assert_allclose(g.tcp, shipped.tcp, atol=1e-6)
    for f in ("max_open_length", "finger_length", "y_thickness", "x_thickness", "root_z_width"):
        assert getattr(g.box_model, f) == pytest.approx(getattr(shipped.box_model, f), abs=1e-6), f
    assert (g.actuation.max_finger_force, g.actuation.speed) == pytest.approx((60.0, 0.1))
    assert main(["gripper", "check", str(g.source), "-q"]) == 0


def test_the_franka_hand_subtree_gets_its_tcp_at_the_pad_middle(tmp_path):
    """--root-link takes the hand out of the whole Panda; the TCP lands on the middle of the
    contact pads (hand z 0.0946 .. 0.1121, measured by hand in franka_hand/gripper.yaml)."""
    g = load_gripper(_init(tmp_path, PANDA, "--root-link", "panda_hand", "--name", "franka_init"))
    shipped = load_gripper("franka_hand")
    assert g.name == "franka_init" and g.root_link == "panda_hand"
    assert [j.gain for j in g.finger_joints] == pytest.approx([1.0, 1.0], abs=1e-3)
    assert g.opening_range[1] == pytest.approx(0.08, abs=1e-3)
    assert g.tcp[2, 3] == pytest.approx((0.0946 + 0.1121) / 2, abs=1e-3)
    np.testing.assert_allclose(g.tcp[:3, 2], shipped.tcp[:3, 2], atol=1e-9)  # same approach axis
    assert abs(g.tcp[:3, 0] @ shipped.tcp[:3, 0]) == pytest.approx(1.0, abs=1e-9)  # same closing line
    assert g.box_model.root_x_width == pytest.approx(shipped.box_model.root_x_width, abs=1e-3)
    assert g.actuation.max_finger_force == 20.0  # the URDF's effort, and the report says to check it
    assert main(["gripper", "check", str(g.source), "-q"]) == 0


def test_q0_open_jaws_get_negative_gains_and_the_offset(tmp_path):
    from test_trial import _q0_open_variant  # the mirrored parallel_jaw of the trial tests

    variant = _q0_open_variant(tmp_path)
    m = measure_gripper(variant.parent / "parallel_jaw.urdf")
    assert [g for _, g in m.joints] == pytest.approx([-1.0, -1.0], abs=1e-6)
    assert m.offset == pytest.approx(0.1, abs=1e-6) and m.opening_range == pytest.approx((0.0, 0.1), abs=1e-6)


def test_a_linkage_gripper_is_refused_with_the_reason(tmp_path, capsys):
    import airo_models

    urdf = airo_models.get_urdf_path("robotiq_2f_85")
    with pytest.raises(GripperInitError, match="linkage"):
        measure_gripper(urdf)
    assert main(["gripper", "init", str(urdf), "--out", str(tmp_path / "rq")]) == 1
    assert "version 2" in capsys.readouterr().err and not (tmp_path / "rq" / "gripper.yaml").exists()


def test_init_refuses_to_overwrite_and_bad_inputs(tmp_path, capsys):
    path = _init(tmp_path, ROOT / "data" / "grippers" / "parallel_jaw" / "parallel_jaw.urdf")
    before = path.read_text()
    assert main(["gripper", "init", str(ROOT / "data" / "grippers" / "parallel_jaw" / "parallel_jaw.urdf"),
                 "--out", str(path.parent)]) == 1
    assert "--force" in capsys.readouterr().err and path.read_text() == before
    assert main(["gripper", "init", str(tmp_path / "none.urdf"), "--out", str(tmp_path / "x")]) == 2
    with pytest.raises(GripperInitError, match="no link 'nope'"):
        measure_gripper(PANDA, root_link="nope")
    with pytest.raises(GripperInitError, match="no prismatic or revolute"):
        measure_gripper(PANDA, root_link="panda_leftfinger")


def test_a_gripper_body_without_fingertips_is_told_so():
    """airo-models' Schunk EGK40 ships the jaws as bare mounts (the issue's first example)."""
    import airo_models

    urdf = Path(airo_models.get_urdf_path("robotiq_2f_85")).parents[2] / "schunk_egk40" / "urdf" / "schunk_egk40.urdf"
    with pytest.raises(GripperInitError, match=r"'right_finger_mount'.*no collision geometry.*without fingertips"):
        measure_gripper(urdf)
