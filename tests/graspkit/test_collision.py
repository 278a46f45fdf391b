"""GripperCollisionChecker (box model vs convex hulls, ground filter) and ConvexCollisionChecker
on the project box (5 x 8 x 12 cm, x in ±0.025, y in ±0.04, z in [0, 0.12])."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh

from graspkit import (
    ConvexCollisionChecker,
    ConvexCollisionCheckerCfg,
    GripperCollisionCfg,
    GripperCollisionChecker,
    InputError,
)
from graspkit.collision import gripper_boxes

DOWN = (0.0, 0.0, -1.0)


def grasp_pose(centre, x=(1.0, 0.0, 0.0), z=DOWN) -> torch.Tensor:
    """Grasp frame with closing axis x and approach z (y = z × x)."""
    x, z = torch.tensor(x), torch.tensor(z)
    T = torch.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, torch.linalg.cross(z, x), z
    T[:3, 3] = torch.tensor(centre)
    return T


def rot_z(angle: float, t=(0.0, 0.0, 0.0)) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    T = torch.eye(4)
    T[:2, :2] = torch.tensor([[c, -s], [s, c]])
    T[:3, 3] = torch.tensor(t)
    return T


@pytest.fixture
def box_checker(box_mesh):
    return GripperCollisionChecker(*box_mesh)


# the named poses of the issue, with their open lengths
ABOVE = (grasp_pose((0.0, 0.0, 0.1)), 0.05)  # straddles the 5 cm side from the top: free
LOWERED = (grasp_pose((0.0, 0.0, 0.06)), 0.05)  # palm hits the top face
THROUGH = (grasp_pose((0.0, 0.0, 0.1)), 0.02)  # fingers (only) inside the box
AT_CENTRE = (grasp_pose((0.0, 0.0, 0.06)), 0.02)  # closed to 2 cm at the box centre
BESIDE = (grasp_pose((0.0, 0.2, 0.1)), 0.05)  # 20 cm away in y
BELOW_FLOOR = (grasp_pose((0.0, 0.2, -0.1)), 0.05)  # beside the box, under z = 0


def _query(checker, cases, obj_pose=None, **kw):
    poses = torch.stack([c[0] for c in cases])
    widths = torch.tensor([c[1] for c in cases])
    return checker.query(torch.eye(4) if obj_pose is None else obj_pose, poses, widths, **kw)


def test_named_poses(box_checker):
    hit, dist = _query(box_checker, [ABOVE, LOWERED, THROUGH, BESIDE, BELOW_FLOOR, AT_CENTRE])
    assert hit.dtype == torch.bool and hit.shape == (6,) and dist.shape == (6,)
    assert hit.tolist() == [False, True, True, False, True, True]


def test_min_distance_signs_and_values(box_checker):
    _, dist = _query(box_checker, [ABOVE, LOWERED, THROUGH, BESIDE, BELOW_FLOOR], is_filter_ground_collision=False)
    d = dist.tolist()
    # ABOVE: finger inner faces at x = ±(0.06/2) vs the box sides at ±0.025, palm 2 cm above the
    # top; free poses get a lower bound of the clearance
    assert 0.0 < d[0] <= 0.005 + 1e-5
    # LOWERED: palm bottom at z = 0.10, top face at 0.12 -> 2 cm penetration
    assert d[1] == pytest.approx(-0.02, abs=1e-3)
    # THROUGH: fingers x in [0.015, 0.025] inside the box side -> 1 cm overlap; palm clear
    assert d[2] == pytest.approx(-0.01, abs=1e-3)
    # BESIDE and BELOW_FLOOR (without the ground): clear of the box
    assert d[3] > 0.0 and d[4] > 0.0


def test_threshold(box_checker):
    hit, dist = _query(box_checker, [ABOVE], collision_threshold=0.01)
    assert bool(hit[0]) and float(dist[0]) > 0  # 5 mm clearance < 1 cm threshold
    hit, _ = _query(box_checker, [ABOVE], collision_threshold=0.004)
    assert not bool(hit[0])


def test_ground_filter(box_checker):
    hit_on, dist_on = _query(box_checker, [BELOW_FLOOR, ABOVE], is_filter_ground_collision=True)
    hit_off, dist_off = _query(box_checker, [BELOW_FLOOR, ABOVE], is_filter_ground_collision=False)
    assert hit_on.tolist() == [True, False]
    assert hit_off.tolist() == [False, False]
    # lowest finger corner at z = -0.1 - 0.04 below the floor z = 0
    assert float(dist_on[0]) == pytest.approx(-0.14, abs=1e-4)
    assert float(dist_on[1]) == pytest.approx(float(dist_off[1]))


def test_ground_is_the_lowest_point_of_the_posed_object(box_checker):
    # a pose whose fingertips reach z = 0.02 is free over the floor at z = 0 ...
    side = (grasp_pose((0.0, 0.2, 0.06)), 0.05)
    hit, _ = _query(box_checker, [side])
    assert not bool(hit[0])
    # ... and collides when the object (so the floor) is lifted by 5 cm
    lifted = rot_z(0.0, (0.0, 0.0, 0.05))
    hit, dist = _query(box_checker, [side], obj_pose=lifted)
    assert bool(hit[0]) and float(dist[0]) == pytest.approx(-0.03, abs=1e-4)


def test_horizontal_approach_through_and_beside(box_checker):
    # approach along +y towards the box, closing along x at mid height
    through = (grasp_pose((0.0, 0.0, 0.06), z=(0.0, 1.0, 0.0)), 0.02)
    straddle = (grasp_pose((0.0, -0.02, 0.06), z=(0.0, 1.0, 0.0)), 0.05)  # palm at y = -0.1
    beside = (grasp_pose((0.2, 0.0, 0.06), z=(0.0, 1.0, 0.0)), 0.05)
    hit, _ = _query(box_checker, [through, straddle, beside])
    assert hit.tolist() == [True, False, False]


@pytest.mark.parametrize("angle,t", [(0.0, (0.3, -0.2, 0.0)), (math.pi / 2, (0.1, 0.0, 0.0)), (0.7, (-0.05, 0.4, 0.0))])
def test_object_pose_is_respected(box_checker, angle, t):
    cases = [ABOVE, LOWERED, THROUGH, BESIDE, BELOW_FLOOR]
    hit0, dist0 = _query(box_checker, cases)
    T = rot_z(angle, t)
    moved = [(T @ p, w) for p, w in cases]
    hit1, dist1 = _query(box_checker, moved, obj_pose=T)
    assert torch.equal(hit0, hit1)
    assert torch.allclose(dist0, dist1, atol=1e-5)
    # moving only the object changes the answer
    hit2, _ = _query(box_checker, cases, obj_pose=rot_z(0.0, (0.0, 0.2, 0.0)))
    assert hit2.tolist() != hit0.tolist()


def test_numpy_inputs(box_checker):
    poses = np.stack([ABOVE[0].numpy(), THROUGH[0].numpy()]).astype(np.float64)
    hit, dist = box_checker.query(np.eye(4), poses, np.array([0.05, 0.02]))
    assert isinstance(hit, torch.Tensor) and hit.tolist() == [False, True]
    assert isinstance(dist, torch.Tensor)


def test_empty_batch(box_checker):
    hit, dist = box_checker.query(torch.eye(4), torch.zeros((0, 4, 4)), torch.zeros(0))
    assert hit.shape == (0,) and dist.shape == (0,)


@pytest.mark.parametrize(
    "obj_pose,poses,widths",
    [
        (torch.eye(4), ABOVE[0], torch.tensor([0.05])),  # unbatched poses
        (torch.eye(4), ABOVE[0][None], torch.tensor([0.05, 0.05])),  # widths of the wrong length
        (torch.eye(4), ABOVE[0][None], torch.tensor([[0.05]])),
        (torch.eye(3), ABOVE[0][None], torch.tensor([0.05])),  # object pose not 4x4
        (torch.eye(4) * 2, ABOVE[0][None], torch.tensor([0.05])),  # not rigid
        (torch.eye(4), (ABOVE[0] * torch.tensor([1.0, 1, -1, 1]))[None], torch.tensor([0.05])),  # reflection
        (torch.eye(4), ABOVE[0][None], torch.tensor([-0.01])),  # negative opening
        (torch.eye(4), ABOVE[0][None], torch.tensor([float("nan")])),
        (torch.eye(4), torch.zeros((1, 3, 4)), torch.tensor([0.05])),
    ],
)
def test_bad_inputs_raise_input_error(box_checker, obj_pose, poses, widths):
    with pytest.raises(InputError):
        box_checker.query(obj_pose, poses, widths)


def test_box_model_geometry():
    cfg = GripperCollisionCfg()
    c, half = gripper_boxes(torch.tensor([0.04]), cfg)
    w = 0.04 + cfg.open_check_margin
    assert torch.allclose(c[0, 0], torch.tensor([-(w / 2 + cfg.x_thickness / 2), 0.0, 0.0]))
    assert torch.allclose(c[0, 1], torch.tensor([w / 2 + cfg.x_thickness / 2, 0.0, 0.0]))
    assert torch.allclose(c[0, 2], torch.tensor([0.0, 0.0, -(cfg.finger_length + cfg.root_z_width) / 2]))
    assert torch.allclose(half[0] * 2, torch.tensor([cfg.x_thickness, cfg.y_thickness, cfg.finger_length]))
    assert torch.allclose(half[2] * 2, torch.tensor([cfg.max_open_length + 2 * cfg.x_thickness, cfg.y_thickness, cfg.root_z_width]))


def test_custom_gripper_cfg_changes_result(box_mesh):
    # beside the box, centre 7 cm above the floor: 8 cm fingers end 3 cm above it, 16 cm ones below
    pose = (grasp_pose((0.0, 0.2, 0.07)), 0.05)
    short = GripperCollisionChecker(*box_mesh)
    long_ = GripperCollisionChecker(*box_mesh, cfg=GripperCollisionCfg(finger_length=0.16))
    assert not bool(_query(short, [pose], is_filter_ground_collision=True)[0][0])
    assert bool(_query(long_, [pose], is_filter_ground_collision=True)[0][0])
    assert not bool(_query(long_, [pose], is_filter_ground_collision=False)[0][0])


def test_checker_exposes_hulls(box_checker):
    hulls = box_checker.hulls
    assert isinstance(hulls, list) and len(hulls) == 1  # the box is convex: one hull
    hv, hf = hulls[0]
    assert hv.shape[1] == 3 and hf.shape[1] == 3
    assert trimesh.Trimesh(hv, hf).volume == pytest.approx(0.05 * 0.08 * 0.12, rel=1e-4)


# --- ConvexCollisionChecker ------------------------------------------------------------------

@pytest.fixture
def convex_box(box_mesh):
    return ConvexCollisionChecker(*box_mesh, max_decomposition_hulls=4)


def test_query_batch_points_signed_distance(convex_box):
    pts = torch.tensor(
        [
            [[0.0, 0.0, 0.06], [0.02, 0.0, 0.06], [0.0, 0.0, 0.11]],  # inside
            [[0.1, 0.0, 0.06], [0.0, 0.0, 0.2], [0.0, -0.06, 0.06]],  # outside
        ]
    )
    hit, sd = convex_box.query_batch_points(pts)
    assert hit.shape == (2, 3) and sd.shape == (2, 3)
    assert hit.tolist() == [[True, True, True], [False, False, False]]
    assert torch.allclose(sd[0], torch.tensor([-0.025, -0.005, -0.01]), atol=1e-6)
    assert torch.allclose(sd[1], torch.tensor([0.075, 0.08, 0.02]), atol=1e-6)
    hit, _ = convex_box.query_batch_points(pts, collision_threshold=0.03)
    assert hit[1].tolist() == [False, False, True]
    # numpy works; a wrong shape is an InputError
    hit_np, _ = convex_box.query_batch_points(pts.numpy().astype(np.float64))
    assert hit_np.tolist() == [[True, True, True], [False, False, False]]
    with pytest.raises(InputError):
        convex_box.query_batch_points(pts[0])


def test_query_small_box_inside_and_far(convex_box):
    small = trimesh.creation.box([0.01, 0.01, 0.01])
    poses = torch.stack([rot_z(0.0, (0.0, 0.0, 0.06)), rot_z(0.3, (0.5, 0.0, 0.06)), rot_z(0.0, (0.0, 0.0, 0.122))])
    hit, pen = convex_box.query(small.vertices, small.faces, poses)
    assert hit.tolist() == [True, False, True]
    # the small box's face centres are 0.025 deep (from the box's x sides)
    assert float(pen[0]) == pytest.approx(0.025, abs=1e-3)
    assert float(pen[1]) == 0.0
    # on top of the box, its lower 3 mm below the top face
    assert float(pen[2]) == pytest.approx(0.003, abs=1e-4)
    cfg = ConvexCollisionCheckerCfg(collision_threshold=0.5, n_query_mesh_samples=64)
    hit, _ = convex_box.query(small.vertices, small.faces, poses, cfg=cfg)
    assert hit.tolist() == [True, True, True]


def test_convex_hulls_attribute(convex_box):
    hulls = convex_box.hulls
    assert isinstance(hulls, list) and len(hulls) >= 1
    for hv, hf in hulls:
        assert isinstance(hv, np.ndarray) and isinstance(hf, np.ndarray)
        assert hv.ndim == 2 and hv.shape[1] == 3 and hf.ndim == 2 and hf.shape[1] == 3
        assert hf.min() >= 0 and hf.max() < len(hv)


def test_given_hulls_skip_decomposition(box_mesh):
    v, f = box_mesh
    hull = trimesh.creation.box([0.05, 0.08, 0.12])
    hull.apply_translation([0, 0, 0.06])
    chk = ConvexCollisionChecker(v, f, hulls=[(hull.vertices, hull.faces)])
    assert len(chk.hulls) == 1 and chk.from_cache is False
    _, sd = chk.query_batch_points(torch.tensor([[[0.0, 0.0, 0.06]]]))
    assert float(sd[0, 0]) == pytest.approx(-0.025, abs=1e-6)
    with pytest.raises(InputError):
        ConvexCollisionChecker(v, f, hulls=[])


def test_non_convex_mesh_hulls_cover_it(project_mesh):
    """CoACD on a small non-convex mesh (the L-bracket): points inside the mesh are inside a hull."""
    v, f = project_mesh("l_bracket")
    chk = ConvexCollisionChecker(v, f, max_decomposition_hulls=8)
    assert 2 <= len(chk.hulls) <= 8
    tm = trimesh.Trimesh(v.numpy().astype(np.float64), f.numpy())
    pts = trimesh.sample.volume_mesh(tm, 2000)
    _, sd = chk.query_batch_points(torch.as_tensor(pts, dtype=torch.float32)[None])
    assert float((sd < 1e-4).float().mean()) > 0.98
    # the hulls do not fill the inside corner of the L: grid points 3 mm or more outside the
    # mesh (within its bounds) are outside every hull
    lo, hi = tm.bounds
    axes = [np.linspace(lo[k], hi[k], 15) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    outside = -trimesh.proximity.signed_distance(tm, grid) > 0.003  # trimesh: positive inside
    assert outside.sum() > 100
    _, sd = chk.query_batch_points(torch.as_tensor(grid[outside], dtype=torch.float32)[None])
    assert float((sd > 0).float().mean()) > 0.95


def test_tcp_shift_moves_the_palm_back_and_the_fingers_reach_it():
    """A linkage's pads move along the approach as they close (tcp_shift): the palm box sits
    dz(open_length) further back, the finger boxes keep their tips and reach down to it.
    Measured against a slab behind the palm: its clearance shrinks by exactly dz."""
    import torch

    from graspkit.collision import GripperCollisionCfg, GripperCollisionChecker, gripper_boxes

    shift = ((0.0, 0.012), (0.04, 0.006), (0.08, 0.0))
    cfg = GripperCollisionCfg(max_open_length=0.08, finger_length=0.04, root_z_width=0.05, finger_extension=0.01,
                              tcp_shift=shift)
    w = torch.tensor([0.0, 0.02, 0.08], dtype=torch.float64)
    dz = np.array([0.012, 0.009, 0.0])  # linear between the table's rows
    c, half = gripper_boxes(w, cfg)
    c, half = c.numpy(), half.numpy()
    np.testing.assert_allclose(c[:, 2, 2], -(0.04 + 0.05) / 2 - 0.01 - dz, atol=1e-12)  # palm
    np.testing.assert_allclose(c[:, 0, 2] + half[0, 2], 0.02, atol=1e-12)  # fingertips at finger_length / 2
    finger_bottom = c[:, 0, 2] - half[0, 2]
    palm_top = c[:, 2, 2] + half[2, 2]
    assert np.all(finger_bottom <= palm_top + 1e-12) and finger_bottom[0] == pytest.approx(palm_top[0])
    # a slab 30 cm wide, 1 cm thick, 0.2 m behind the grasp frame (grasp z = world -z)
    sv = np.array([[x, y, z] for x in (-0.15, 0.15) for y in (-0.15, 0.15) for z in (0.2, 0.21)])
    import trimesh

    hull = trimesh.convex.convex_hull(sv)
    checker = GripperCollisionChecker(hull.vertices, hull.faces, cfg=cfg, hulls=[(hull.vertices, hull.faces)])
    G = np.tile(np.eye(4), (3, 1, 1))
    G[:, :3, :3] = np.diag([1.0, -1.0, -1.0])  # approach along world -z: behind the palm is world +z
    _, d = checker.query(np.eye(4), G, w.numpy(), is_filter_ground_collision=False)
    palm_back = 0.02 + 0.01 + 0.05 + dz  # palm's far face behind the grasp frame
    np.testing.assert_allclose(d.double().numpy(), 0.2 - palm_back, atol=1e-6)
    with pytest.raises(Exception, match="tcp_shift"):
        GripperCollisionCfg(tcp_shift=((0.05, 0.0), (0.01, 0.0)))


def test_finger_boxes_open_no_wider_than_the_gripper():
    """open_length + margin beyond max_open_length: the fingers stop at max_open_length (the
    simulator clips the same way), so a wide grasp is checked where the fingers really are."""
    import torch

    from graspkit.collision import GripperCollisionCfg, gripper_boxes

    cfg = GripperCollisionCfg(max_open_length=0.08, x_thickness=0.02, open_check_margin=0.01)
    c, _ = gripper_boxes(torch.tensor([0.05, 0.075, 0.08], dtype=torch.float64), cfg)
    np.testing.assert_allclose(c[:, 1, 0].numpy(), [0.06 / 2 + 0.01, 0.08 / 2 + 0.01, 0.08 / 2 + 0.01], atol=1e-12)
