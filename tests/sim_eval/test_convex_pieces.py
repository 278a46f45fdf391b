"""Convex pieces (issue K: the low-cost arms' fixed jaw is one mesh with the wrist behind it).
MuJoCo collides a mesh through its convex hull; for an L-shaped jaw-and-body mesh the hull fills
the gap in front of the jaw with a solid wedge.  The L is written here from its dimensions (a
10 mm jaw plate standing 60 mm on a 100 mm body block, one watertight mesh), so where the wedge
lies and what the pieces must cover is known independently of the code."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from graspkit.gripper import load_gripper
from graspkit_cli.main import main
from sim_eval.grippers.init import box_model_coverage
from sim_eval.grippers.pieces import WEDGE, hull_wedge

# the L in x-z (m): body block x -0.06..0.04, z -0.02..0; jaw plate x 0.03..0.04 up to z 0.06;
# its face toward the moving jaw is x = 0.03, normal -x
_L = [(-0.06, -0.02), (0.04, -0.02), (0.04, 0.06), (0.03, 0.06), (0.03, 0.0), (-0.06, 0.0)]
_CAPS = [(0, 1, 4), (0, 4, 5), (1, 2, 4), (2, 3, 4)]  # the L's four triangles (each inside it)
FACE = {"box": np.array([[0.0295, -0.0105, -0.0005], [0.0305, 0.0105, 0.0605]]), "normal": np.array([-1.0, 0.0, 0.0])}


def l_mesh(half_width: float = 0.01) -> trimesh.Trimesh:
    n = len(_L)
    v = [(x, y, z) for y in (-half_width, half_width) for x, z in _L]
    f = [c for c in _CAPS] + [(a + n, c + n, b + n) for a, b, c in _CAPS]
    for i in range(n):
        j = (i + 1) % n
        f += [(i, j, j + n), (i, j + n, i + n)]
    m = trimesh.Trimesh(np.array(v), np.array(f), process=True)
    trimesh.repair.fix_normals(m)
    assert m.is_watertight and m.volume == pytest.approx(0.1 * 0.02 * 0.02 + 0.01 * 0.06 * 0.02, rel=1e-9)
    return m


URDF = """<robot name="l_jaw">
  <link name="palm_jaw"><inertial><mass value="0.4"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="l_jaw.obj"/></geometry></collision></link>
  <link name="moving_jaw"><inertial><mass value="0.05"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.0325"/><geometry><box size="0.01 0.02 0.055"/></geometry></collision></link>
  <joint name="slide" type="prismatic"><parent link="palm_jaw"/><child link="moving_jaw"/><origin xyz="-0.045 0 0"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.068" effort="40" velocity="0.05"/></joint>
</robot>"""


def test_hull_wedge_measures_how_far_the_hull_stands_off_the_mesh_in_front_of_the_face():
    m = l_mesh()
    w = hull_wedge(m.vertices, m.faces, FACE)
    # the hull's edge from the plate's top (0.03, 0.06) to the block's far end (-0.06, 0) passes
    # the L's inner corner (0.03, 0) at 0.09 * 0.06 / |(0.09, 0.06)| = 49.9 mm; in front of the
    # face (x < 0.027) the farthest hull point off the mesh lies on that edge at x = 0.027
    assert w > 0.03 and w < 0.0505  # tens of mm: a wedge (a convex jaw has none)
    box = trimesh.creation.box([0.01, 0.02, 0.06])
    box.apply_translation([0.035, 0, 0.03])
    assert hull_wedge(box.vertices, box.faces, FACE) == 0.0
    assert WEDGE < w


def test_init_cuts_a_jaw_and_body_mesh_into_convex_pieces_and_the_simulation_collides_them(tmp_path):
    l_mesh().export(str(tmp_path / "l_jaw.obj"))
    urdf = tmp_path / "l_jaw.urdf"
    urdf.write_text(URDF)
    out = tmp_path / "g"
    assert main(["gripper", "init", str(urdf), "--out", str(out), "-q"]) == 0
    text = (out / "gripper.yaml").read_text()
    assert "convex pieces" in text
    g = load_gripper(out / "gripper.yaml")
    assert g.convex_pieces == {"palm_jaw": [0]}
    assert g.opening_range[1] == pytest.approx(0.07, abs=1e-3)  # face to face: 0.03 - (-0.04)
    # the hull's wedge stands between the jaws: the box model cannot cover it; the pieces it can
    assert box_model_coverage(dataclasses.replace(g, convex_pieces=None))["worst_outside"] > 0.01
    cov = box_model_coverage(g)
    assert cov["fraction"] >= 0.99 and cov["worst_outside"] < 1e-3
    # what MuJoCo compiles: several mesh geoms on the jaw's body, none of them in the wedge,
    # together covering the L within 1.5 mm
    import mujoco

    from sim_eval.physics.scene import robot_urdf

    robot = robot_urdf(g, tmp_path / "robots")
    model = mujoco.MjSpec.from_file(str(robot)).compile()
    body = model.body("palm_jaw").id
    geoms = [k for k in range(model.ngeom) if model.geom_bodyid[k] == body and model.geom_type[k] == mujoco.mjtGeom.mjGEOM_MESH]
    assert len(geoms) >= 2
    pieces = [trimesh.load(p) for p in sorted((tmp_path / "robots").glob("l_jaw-pieces-*/*.stl"))]  # the cut copy's
    assert len(pieces) == len(geoms)
    hulls = [p.convex_hull for p in pieces]
    wedge = np.array([[0.0, 0.0, 0.03], [-0.02, 0.0, 0.02], [0.02, 0.005, 0.045]])  # inside the L's hull, outside the L
    assert trimesh.convex.convex_hull(l_mesh().vertices).contains(wedge).all()
    for h in hulls:
        assert not h.contains(wedge).any()
    surface = trimesh.sample.sample_surface(l_mesh(), 600, seed=0)[0]
    depth = np.max([trimesh.proximity.signed_distance(h, surface) for h in hulls], axis=0)  # > 0 inside a piece
    assert depth.min() > -1.5e-3
    # and the gripper works: the self-test holds the box
    assert main(["gripper", "check", str(out / "gripper.yaml"), "-q"]) == 0


def test_the_arm_trial_collides_the_same_pieces(tmp_path):
    """The hand merged under airo-models' UR5e by the project's assembly, described on the merged
    robot: the arm's MuJoCo model cuts the jaw's mesh into the same pieces as the floating one."""
    import os

    import airo_models
    import mujoco

    from assembly import URDFAssemblyManager
    from sim_eval import GraspEvaluator

    (tmp_path / "hand").mkdir()
    l_mesh().export(str(tmp_path / "hand" / "l_jaw.obj"))
    (tmp_path / "hand" / "l_jaw.urdf").write_text(URDF)
    mgr = URDFAssemblyManager(robot_name="ur5e_l_jaw")
    assert mgr.add_component("arm", os.path.join(os.path.dirname(airo_models.__file__), "arms", "ur5e", "ur5e.urdf"),
                             attach_link="tool0")
    assert mgr.add_component("hand", tmp_path / "hand" / "l_jaw.urdf")
    robot = tmp_path / "robot" / "ur5e_l_jaw.urdf"
    mgr.merge_urdfs(str(robot))
    assert main(["gripper", "init", str(robot), "--root-link", "palm_jaw", "--out", str(tmp_path / "g"), "-q"]) == 0
    g = load_gripper(tmp_path / "g" / "gripper.yaml")
    assert g.convex_pieces == {"palm_jaw": [0]}
    box = trimesh.creation.box([0.04, 0.04, 0.06])
    box.apply_translation([0, 0, 0.03])
    pose = np.eye(4)
    pose[:3, 3] = [0.5, 0.0, 0.0]

    def jaw_geoms(model):
        body = model.body("palm_jaw").id
        return sum(model.geom_bodyid[k] == body and model.geom_type[k] == mujoco.mjtGeom.mjGEOM_MESH
                   for k in range(model.ngeom))

    arm = GraspEvaluator(box.vertices, box.faces, object_pose=pose, gripper=g, robot=robot, robot_base=(0, 0, 0, 0))
    floating = GraspEvaluator(box.vertices, box.faces, object_pose=pose, gripper=g)
    assert jaw_geoms(arm.model) == jaw_geoms(floating._runner.model) >= 2
