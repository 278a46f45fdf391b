"""Prefixes, case policy and name uniqueness."""

from __future__ import annotations

import logging

import pytest

from assembly import URDFAssemblyManager
from assembly_testlib import MOUNT, PARALLEL_JAW, load_checked


def test_default_prefixes_and_case():
    mgr = URDFAssemblyManager()
    order = mgr.component_order_and_prefix
    assert [c for c, _ in order] == URDFAssemblyManager.SUPPORTED_COMPONENTS
    prefixes = dict(order)
    assert prefixes["left_arm"] == "left_" and prefixes["right_hand"] == "right_"
    assert prefixes["arm"] is None and prefixes["chassis"] is None
    assert mgr.name_case == {"joint": "upper", "link": "lower"}


def test_component_prefix_is_a_patch():
    mgr = URDFAssemblyManager()
    mgr.component_prefix = {"arm": "mount_"}
    mgr.component_prefix = [("hand", "g_"), ("left_arm", "")]
    prefixes = dict(mgr.component_prefix)
    assert prefixes["arm"] == "mount_" and prefixes["hand"] == "g_"
    assert prefixes["left_arm"] is None  # empty string = no prefix
    assert prefixes["right_arm"] == "right_"  # untouched


@pytest.mark.parametrize(
    "value, reason",
    [
        ({"gripper": "g_"}, "unknown component"),
        ({"arm": "has space"}, "malformed"),
        ({"arm": 3}, "must be a string"),
        ([("arm",)], "pairs"),
        ("arm", "dict"),
        (5, "dict"),
    ],
)
def test_bad_prefix_raises_and_changes_nothing(value, reason):
    mgr = URDFAssemblyManager()
    before = mgr.component_prefix
    with pytest.raises(ValueError, match=reason):
        mgr.component_prefix = value
    assert mgr.component_prefix == before
    with pytest.raises(ValueError):  # a bad entry after a good one changes nothing either
        mgr.component_prefix = [("hand", "ok_"), ("nope", "x_")]
    assert mgr.component_prefix == before


@pytest.mark.parametrize(
    "value, reason",
    [
        ({"joint": "upper"}, "exactly the keys"),
        ({"joint": "upper", "link": "lower", "material": "upper"}, "exactly the keys"),
        ({"joint": "title", "link": "lower"}, "not a case mode"),
        ({"joint": None, "link": "lower"}, "not a case mode"),
        ("upper", "must be a dict"),
    ],
)
def test_bad_name_case(value, reason):
    mgr = URDFAssemblyManager()
    with pytest.raises(ValueError, match=reason):
        mgr.name_case = value
    assert mgr.name_case == {"joint": "upper", "link": "lower"}


def test_case_modes_and_legacy_none_apply_to_output(layout):
    _, out = layout
    mgr = URDFAssemblyManager()
    mgr.name_case = {"joint": "none", "link": "upper"}
    assert mgr.name_case == {"joint": "original", "link": "upper"}
    mgr.component_prefix = {"hand": "g_"}
    assert mgr.add_component("arm", MOUNT)
    assert mgr.add_component("hand", PARALLEL_JAW)
    root = mgr.merge_urdfs(out / "robot.urdf")
    links = {el.get("name") for el in root.findall("link")}
    joints = {el.get("name") for el in root.findall("joint")}
    assert {"BASE_LINK", "MOUNT_BASE", "FLANGE", "G_PALM", "G_LEFT_FINGER"} <= links
    assert {"mount_x_joint", "g_left_finger_joint", "hand_attach_joint"} <= joints
    mimic = root.find("joint[@name='g_right_finger_joint']/mimic")
    assert mimic.get("joint") == "g_left_finger_joint"
    robot = load_checked(out / "robot.urdf")
    assert robot.base_link == "BASE_LINK"


def test_colliding_names_across_components_are_made_unique(layout, caplog):
    _, out = layout
    mgr = URDFAssemblyManager()
    # the same gripper twice without prefixes: every link and joint name collides
    mgr.component_prefix = {"left_hand": None, "right_hand": None}
    assert mgr.add_component("left_hand", PARALLEL_JAW)
    assert mgr.add_component("right_hand", PARALLEL_JAW)
    with caplog.at_level(logging.WARNING, logger="assembly"):
        root = mgr.merge_urdfs(out / "robot.urdf")
    links = [el.get("name") for el in root.findall("link")]
    assert len(links) == len(set(links)) == 1 + 2 * 4
    assert "right_hand_palm" in links
    mimic = root.find("joint[@name='RIGHT_HAND_RIGHT_FINGER_JOINT']/mimic")
    assert mimic.get("joint") == "RIGHT_HAND_LEFT_FINGER_JOINT"
    assert any("collides" in r.getMessage() for r in caplog.records)
    load_checked(out / "robot.urdf")


def test_component_link_named_base_link_does_not_clash_with_the_root(tmp_path):
    urdf = tmp_path / "b.urdf"
    urdf.write_text("<robot name='b'><link name='base_link'/><link name='tip'/>"
                    "<joint name='j' type='fixed'><parent link='base_link'/><child link='tip'/></joint></robot>")
    mgr = URDFAssemblyManager()
    assert mgr.add_component("torso", urdf)
    root = mgr.merge_urdfs(tmp_path / "out" / "r.urdf")
    links = [el.get("name") for el in root.findall("link")]
    assert links == ["base_link", "torso_base_link", "tip"]
    attach = root.find("joint[@name='TORSO_ATTACH_JOINT']")
    assert attach.find("child").get("link") == "torso_base_link"
