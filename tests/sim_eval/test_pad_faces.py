"""The pads' facing surfaces (issue K, section 1: "measure the pads, not a tip frame"): a pad link
that is more than its pad (a fixed jaw screwed to its servo, a rotating jaw with its hub) is
measured between the surfaces that face each other and close, not the links' extreme points.
The URDFs are written here from their dimensions, so the references (faces, opening, pad middle)
come from the numbers in them, not from the code under test."""
from __future__ import annotations

import numpy as np
import pytest

from graspkit.errors import GripperError
from graspkit.gripper import gripper_from_copy
from graspkit_cli.main import main
from sim_eval.grippers.init import fk_openings
from test_one_moving_jaw import _described  # init on a URDF text, the description loaded

_IN = '<inertial><mass value="{m}"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>'


def _box(origin, size):
    return f'<collision><origin xyz="{origin}"/><geometry><box size="{size}"/></geometry></collision>'


#: a fixed jaw plate (face at x = 40 mm, z 50-110 mm) on the same link as a servo block that reaches
#: under the whole travel of the moving jaw (x -45..45 mm), and a jaw sliding toward the plate
#: (face at 40 mm - opening): the fixed link's extreme point along x is not its pad
SERVO_SLIDE = f"""<robot name="servo_slide">
  <link name="palm">{_IN.format(m=0.3)}{_box("0 0 0.02", "0.12 0.04 0.04")}</link>
  <link name="fixed_jaw">{_IN.format(m=0.05)}{_box("0 0 0.03", "0.01 0.02 0.06")}{_box("-0.045 0 -0.005", "0.09 0.03 0.01")}</link>
  <link name="moving_jaw">{_IN.format(m=0.05)}{_box("0 0 0.03", "0.01 0.02 0.06")}</link>
  <joint name="fixed" type="fixed"><parent link="palm"/><child link="fixed_jaw"/><origin xyz="0.045 0 0.05"/></joint>
  <joint name="slide" type="prismatic"><parent link="palm"/><child link="moving_jaw"/><origin xyz="0.035 0 0.05"/>
    <axis xyz="-1 0 0"/><limit lower="0" upper="0.07" effort="40" velocity="0.05"/></joint>
</robot>"""

#: a fixed jaw plate on a wide servo housing, and a jaw hinged at the palm whose link also holds a hub
#: beside the housing (the SO-100/Koch kind): the hub keeps its distance to the housing as the jaw turns
SERVO_HINGE = f"""<robot name="servo_hinge">
  <link name="palm">{_IN.format(m=0.3)}{_box("0 0 0.02", "0.08 0.04 0.04")}</link>
  <link name="fixed_jaw">{_IN.format(m=0.05)}{_box("0 0 0.035", "0.01 0.02 0.07")}{_box("-0.03 0 -0.01", "0.07 0.02 0.02")}</link>
  <link name="moving_jaw">{_IN.format(m=0.05)}{_box("0 0 0.035", "0.01 0.02 0.07")}{_box("0 0.018 0", "0.016 0.01 0.016")}</link>
  <joint name="fixed" type="fixed"><parent link="palm"/><child link="fixed_jaw"/><origin xyz="0.03 0 0.04"/></joint>
  <joint name="hinge" type="revolute"><parent link="palm"/><child link="moving_jaw"/><origin xyz="-0.025 0 0.04"/>
    <axis xyz="0 1 0"/><limit lower="-0.3" upper="0.55" effort="2" velocity="3"/></joint>
</robot>"""


def test_a_fixed_jaw_on_its_servo_is_measured_at_its_pad_face(tmp_path):
    g = _described(tmp_path, SERVO_SLIDE)
    # the opening is the slide's travel, 0-70 mm, as between the plate and the moving jaw alone
    assert g.opening_range == pytest.approx((0.0, 0.07), abs=1e-6)
    np.testing.assert_allclose(g.table_opening, g.table_q[:, 0], atol=1e-6)  # opening = the slide's q
    x = g.tcp[:3, 0] * np.sign(g.tcp[0, 0])
    for w in (0.07, 0.03):  # the pad middle: x = 40 mm - w / 2, z = 80 mm (the faces span z 50-110 mm)
        T = g.tcp_at(w)
        assert T[:3, 3] @ x == pytest.approx(0.04 - w / 2, abs=1e-3), w
        assert T[2, 3] == pytest.approx(0.08, abs=1e-3)
    # the fixed pad's face is the plate's face (link frame x = -5 mm), not the servo block under it
    face = g.pad_faces["fixed_jaw"]
    assert face["box"][0][0] == pytest.approx(-0.005, abs=1e-3) and face["box"][1][0] == pytest.approx(-0.005, abs=1e-3)
    assert face["box"][0][2] >= 0.0 - 1e-3  # nothing of the block (link z -10..0 mm)
    np.testing.assert_allclose(np.abs(face["normal"]), [1, 0, 0], atol=1e-6)
    ops, mids = fk_openings(g)  # check measures the same surfaces
    np.testing.assert_allclose(ops, g.table_opening, atol=1e-6)
    assert main(["gripper", "check", str(g.source), "-q"]) == 0


def test_a_rotating_jaw_with_a_hub_beside_the_housing_is_measured_at_the_faces(tmp_path):
    g = _described(tmp_path, SERVO_HINGE)
    faces = g.pad_faces
    # the fixed face is the plate's (link frame x = -5 mm, z 0-70 mm), not the housing below it
    assert faces["fixed_jaw"]["box"][0][0] == pytest.approx(-0.005, abs=1e-3)
    assert faces["fixed_jaw"]["box"][0][2] >= -1e-3
    # the moving face is the jaw's inner face toward its tip (link frame x = +5 mm, z up to 70 mm),
    # not its hub (y 13-23 mm, z -8..8 mm)
    mv = faces["moving_jaw"]["box"]
    assert mv[1][0] == pytest.approx(0.005, abs=1e-3) and mv[1][1] <= 0.0105 and mv[0][2] > 0.02
    # the closing axis is the fixed plate's normal (root x), so grasps put it flat on its contact
    assert abs(g.tcp[0, 0]) == pytest.approx(1.0, abs=1e-6)
    assert main(["gripper", "check", str(g.source), "-q"]) == 0


def test_pad_faces_in_a_description_are_checked(tmp_path):
    g = _described(tmp_path, SERVO_SLIDE)
    text = g.source.read_text()
    assert "pad_faces:" in text
    bad = text.replace("normal: [-1.0, 0.0, 0.0]", "normal: [-2.0, 0.0, 0.0]").replace(
        "normal: [1.0, 0.0, 0.0]", "normal: [2.0, 0.0, 0.0]")
    assert bad != text
    with pytest.raises(GripperError, match="unit vector"):
        gripper_from_copy(bad, g.source)
    with pytest.raises(GripperError, match="pad_faces"):
        gripper_from_copy(text.replace("pad_faces:", "pad_faces: 3\nx_unused:"), g.source)


def _grid(x0, x1, y0, y1, z0, z1, n=9):
    """Points on the surface of the box [x0, x1] x [y0, y1] x [z0, z1]."""
    xs, ys, zs = (np.linspace(a, b, n) for a, b in ((x0, x1), (y0, y1), (z0, z1)))
    g = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), -1).reshape(-1, 3)
    lo, hi = np.array([x0, y0, z0]), np.array([x1, y1, z1])
    return g[np.any(np.isclose(g, lo) | np.isclose(g, hi), axis=1)]


def test_the_palm_box_rises_between_the_fingers_to_cover_a_v_below_the_pads():
    """Fingers with their pads (z -10..10 mm) between a longer tip (to 30 mm) and finger body (to
    -40 mm), and a block between the fingers at z -25..-15 mm (a rotating jaw's V toward its hinge):
    the docs' box model (palm below -finger_length / 2 = -30 mm) cannot cover the block; the palm
    box rises between the fingers (finger_extension < 0) to cover it, staying below the pads."""
    import torch

    from graspkit.collision import GripperCollisionCfg, gripper_boxes
    from sim_eval.grippers.init import _box_model

    def hand(o):
        left = np.concatenate([_grid(-o / 2 - 0.01, -o / 2, -0.01, 0.01, -0.01, 0.01),          # the pad
                               _grid(-o / 2 - 0.01, -o / 2 - 0.003, -0.01, 0.01, 0.01, 0.03),   # tip, recessed
                               _grid(-o / 2 - 0.01, -o / 2 - 0.003, -0.01, 0.01, -0.04, -0.01)])  # body
        return {"l": left, "r": left * [-1, 1, 1], "v": _grid(-0.008, 0.008, -0.008, 0.008, -0.025, -0.015),
                "palm": _grid(-0.05, 0.05, -0.02, 0.02, -0.06, -0.045)}

    openings = np.array([0.06, 0.04])
    worlds = [hand(o) for o in openings]
    ptcp, R = np.zeros((2, 3)), np.eye(3)
    v = worlds[1]["v"]

    def palm_covers(box):
        cfg = GripperCollisionCfg(**box).replace(open_check_margin=0.0)
        c, half = gripper_boxes(torch.tensor([0.04], dtype=torch.float64), cfg)
        inside = np.all(np.abs(v - c[0, 2].numpy()) <= half[2].numpy() + 1e-9, axis=1)
        return bool(inside.all()), cfg

    old = _box_model(worlds[0], worlds, ptcp, R, "l", "r", openings, [])  # no pad patch given: docs' boundary
    assert old["finger_extension"] >= 0 and not palm_covers(old)[0]
    report = []
    box = _box_model(worlds[0], worlds, ptcp, R, "l", "r", openings, report, pad_low=-0.01)
    covered, cfg = palm_covers(box)
    assert box["finger_extension"] < 0 and covered
    palm_top = -cfg.finger_length / 2 - cfg.finger_extension
    assert -0.015 <= palm_top <= -0.011 + 1e-9  # above the block, 1 mm below the pads
    assert any("palm box rises" in line for line in report)
