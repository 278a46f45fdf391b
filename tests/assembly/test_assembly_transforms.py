"""Matrix <-> URDF xyz/rpy, checked by composing matrices and by the written joint origins."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy
from scipy.spatial.transform import Rotation

from assembly import URDFAssemblyManager, matrix_from_xyz_rpy, xyz_rpy_from_matrix
from assembly_testlib import MOUNT, PARALLEL_JAW, rot


def test_rpy_convention_is_fixed_axis_xyz():
    r, p, y = 0.3, -0.7, 1.9
    expected = rot("z", y) @ rot("y", p) @ rot("x", r)
    np.testing.assert_allclose(matrix_from_xyz_rpy([0, 0, 0], [r, p, y]), expected, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_round_trip_random_and_singular(seed):
    rng = np.random.default_rng(seed)
    mats = []
    for R in Rotation.random(50, random_state=seed).as_matrix():
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, rng.normal(size=3)
        mats.append(T)
    for pitch in (np.pi / 2, -np.pi / 2):  # gimbal lock
        mats.append(matrix_from_xyz_rpy(rng.normal(size=3), [0.4, pitch, -1.1]))
    for T in mats:
        xyz, rpy = xyz_rpy_from_matrix(T)
        np.testing.assert_allclose(matrix_from_xyz_rpy(xyz, rpy), T, atol=1e-9)


def test_attach_joint_origin_reproduces_the_matrix(tmp_path):
    R = Rotation.from_rotvec([0.3, -1.2, 2.0]).as_matrix()
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0.1, -0.2, 0.3]
    mgr = URDFAssemblyManager()
    assert mgr.add_component("arm", MOUNT)
    assert mgr.add_component("hand", PARALLEL_JAW, T)
    mgr.merge_urdfs(tmp_path / "r.urdf")
    robot = yourdfpy.URDF.load(str(tmp_path / "r.urdf"), load_meshes=False)
    np.testing.assert_allclose(robot.joint_map["HAND_ATTACH_JOINT"].origin, T, atol=1e-12)
    # and it composes: flange (identity at q = 0) -> palm
    np.testing.assert_allclose(robot.get_transform("palm", "flange"), T, atol=1e-12)
