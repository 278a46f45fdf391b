"""GraspGenerator end to end on real meshes: success, failure without a crash, regions,
connected components, the on-disk cache, ranking, NMS, object parts, dual-arm, visualisation."""
from __future__ import annotations

import logging
import math

import sys
from pathlib import Path

import fcl  # the dev extra installs python-fcl: the independent collision reference
import numpy as np
import pytest
import torch
import trimesh

from graspkit import (
    AntipodalSamplerCfg,
    GraspGenerator,
    GraspGeneratorCfg,
    GripperCollisionCfg,
    InputError,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from benchmarks.exact_reference import design_boxes  # noqa: E402

DOWN = [0.0, 0.0, -1.0]
N = 3000


def _cfg(n_sample=N, seed=0, **kw):
    return GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=n_sample, seed=seed), **kw)


def _translation(x=0.0, y=0.0, z=0.0):
    T = torch.eye(4)
    T[:3, 3] = torch.tensor([x, y, z])
    return T


def _rot_z(angle, t=(0.0, 0.0, 0.0)):
    c, s = math.cos(angle), math.sin(angle)
    T = torch.eye(4)
    T[:2, :2] = torch.tensor([[c, -s], [s, c]])
    T[:3, 3] = torch.tensor(t)
    return T


def _rot_angle(Ra, Rb, symmetric=True):
    """Rotation angle between two grasp rotations; a grasp equals itself turned 180° about z."""
    flips = [np.eye(3)] + ([np.diag([-1.0, -1.0, 1.0])] if symmetric else [])
    best = math.pi
    for F in flips:
        c = (np.trace(Ra.T @ (Rb @ F)) - 1) / 2
        best = min(best, math.acos(max(-1.0, min(1.0, c))))
    return best


def _assert_valid_grasps(gen, obj_pose, approach, poses, widths, costs):
    assert poses.ndim == 3 and poses.shape[1:] == (4, 4)
    assert widths.shape == costs.shape == (poses.shape[0],)
    R = poses[:, :3, :3].double()
    assert torch.allclose(R.transpose(1, 2) @ R, torch.eye(3, dtype=torch.float64).expand_as(R), atol=1e-4)
    assert torch.allclose(torch.linalg.det(R), torch.ones(R.shape[0], dtype=torch.float64), atol=1e-4)
    a = torch.tensor(approach, dtype=torch.float32)
    a = a / a.norm()
    assert bool((poses[:, :3, 2] @ a >= math.cos(gen.cfg.max_deviation_angle) - 1e-5).all())
    assert bool((widths > 0).all()) and bool((widths < gen.gripper_collision_cfg.max_open_length).all())
    assert bool((costs[1:] >= costs[:-1] - 1e-7).all())  # best first
    assert_free_of_the_mesh(gen.vertices, gen.triangles, obj_pose, poses, widths, gen.gripper_collision_cfg,
                            ground=gen.cfg.is_filter_ground_collision)


def assert_free_of_the_mesh(vertices, triangles, obj_pose, poses, widths, cfg, ground=True, tol=1e-4):
    """An independent check that no returned grasp's gripper boxes touch the object: python-fcl
    intersects each box (docs/design.md's box model written out in benchmarks/exact_reference.py,
    each side pulled in by ``tol`` m for float rounding) with the object's actual triangles (not
    the convex hulls the generator uses); for a closed mesh no box centre lies inside it; with
    ``ground`` no box corner is below the posed object's lowest point."""
    T = torch.as_tensor(obj_pose, dtype=torch.float64).numpy()
    v = vertices.double().cpu().numpy() @ T[:3, :3].T + T[:3, 3]
    f = triangles.cpu().numpy()
    bvh = fcl.BVHModel()
    bvh.beginModel(len(v), len(f))
    bvh.addSubModel(v, f)
    bvh.endModel()
    obj = fcl.CollisionObject(bvh, fcl.Transform())
    mesh = trimesh.Trimesh(v, f, process=False)
    closed = mesh.is_watertight
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    for i, (P, w) in enumerate(zip(poses.double().cpu().numpy(), widths.double().cpu().numpy())):
        R, t = P[:3, :3], P[:3, 3]
        for k, (centre, size) in enumerate(design_boxes(float(w), cfg)):
            box = fcl.CollisionObject(fcl.Box(*np.maximum(size - 2 * tol, 1e-9)), fcl.Transform(R, R @ centre + t))
            assert not fcl.collide(box, obj, fcl.CollisionRequest(), fcl.CollisionResult()), (i, k)
            if closed:
                assert not mesh.contains((R @ centre + t)[None])[0], (i, k)
            if ground:
                corners = (centre + signs * size / 2) @ R.T + t
                assert corners[:, 2].min() >= v[:, 2].min() - 1e-6, (i, k)


def test_the_independent_check_catches_a_millimetre(box_mesh):
    """The check above is not vacuous: from straight above, open 5 cm, the default palm's
    underside is 4 cm above the grasp centre (the fingertips 4 cm below it) and the box top
    is at z = 0.12."""
    v, f = box_mesh
    cfg = GripperCollisionCfg()

    def at(z, y=0.0):
        T = torch.eye(4, dtype=torch.float64)
        T[:3, :3] = torch.tensor([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # x along x, z down
        T[:3, 3] = torch.tensor([0.0, y, z])
        return T[None]

    w = torch.tensor([0.05])
    assert_free_of_the_mesh(v, f, torch.eye(4), at(0.0805), w, cfg)  # 0.5 mm clear
    with pytest.raises(AssertionError):
        assert_free_of_the_mesh(v, f, torch.eye(4), at(0.079), w, cfg)  # palm 1 mm into the top
    # 20 cm beside the box, fingertips (4 cm below the centre) 1 mm under the floor
    assert_free_of_the_mesh(v, f, torch.eye(4), at(0.039, y=0.2), w, cfg, ground=False)
    with pytest.raises(AssertionError):
        assert_free_of_the_mesh(v, f, torch.eye(4), at(0.039, y=0.2), w, cfg)
    assert_free_of_the_mesh(v, f, torch.eye(4), at(0.0405, y=0.2), w, cfg)


@pytest.fixture
def box_gen(box_mesh):
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    gen.generate()
    return gen


# --- success and failure ----------------------------------------------------------------------

def test_box_top_grasp(box_gen):
    ok, pose, width = box_gen.get_grasp_poses(torch.eye(4), DOWN)
    assert ok is True
    assert isinstance(pose, torch.Tensor) and pose.shape == (4, 4)
    assert isinstance(width, float) and width > 0
    # straddles the 5 cm side from above: opening ≈ 5 cm, x along the box's x, palm above the top
    assert width == pytest.approx(0.05, abs=0.003)
    assert abs(float(pose[0, 0])) > math.cos(math.pi / 12)
    assert float(pose[2, 2]) < -math.cos(math.pi / 12)
    assert 0.08 - 1e-3 <= float(pose[2, 3]) <= 0.12 + 1e-3
    _assert_valid_grasps(box_gen, torch.eye(4), DOWN, pose[None], torch.tensor([width]), torch.zeros(1))


def test_pybullet_mug_grasp(pb_mug_mesh):
    gen = GraspGenerator(*pb_mug_mesh, cfg=_cfg())
    pairs = gen.generate()
    assert pairs.shape[0] > 500
    ok, pose, width = gen.get_grasp_poses(torch.eye(4), DOWN)
    assert ok is True and width > 0
    ok, poses, widths, costs = gen.get_valid_grasp_poses(torch.eye(4), DOWN)
    assert ok and poses.shape[0] >= 3
    assert torch.allclose(poses[0], pose)
    _assert_valid_grasps(gen, torch.eye(4), DOWN, poses, widths, costs)
    assert 1 <= len(gen.hulls) <= GripperCollisionCfg().max_decomposition_hulls


def test_object_wider_than_the_gripper(tmp_path):
    big = trimesh.creation.box([0.2, 0.2, 0.2])
    big.apply_translation([0.0, 0.0, 0.1])
    gen = GraspGenerator(big.vertices, big.faces, cfg=_cfg())
    pairs = gen.generate()
    assert pairs.shape == (0, 2, 3)
    ok, pose, width = gen.get_grasp_poses(np.eye(4), DOWN)
    assert ok is False
    assert torch.equal(pose, torch.eye(4)) and width == 0.0
    ok, poses, widths, costs = gen.get_valid_grasp_poses(np.eye(4), DOWN)
    assert ok is False and poses.shape == (0, 4, 4) and widths.shape == (0,) and costs.shape == (0,)
    sides = gen.get_dual_arm_valid_grasp_poses(np.eye(4), DOWN, [0, 1, 0])
    assert sides["left"][0] is False and sides["right"][0] is False


def test_no_grasp_when_every_pose_collides(box_mesh):
    # 30 cm fingers from above: the palm must stay above the top (centre >= -0.03) and the
    # fingertips above the floor (centre >= 0.15), but every contact is below z = 0.12
    long_fingers = GripperCollisionCfg(finger_length=0.3)
    gen = GraspGenerator(*box_mesh, cfg=_cfg(), gripper_collision_cfg=long_fingers)
    gen.generate()
    ok, pose, width = gen.get_grasp_poses(torch.eye(4), DOWN)
    assert ok is False and torch.equal(pose, torch.eye(4)) and width == 0.0
    # without the ground filter the same grasps are free
    gen = GraspGenerator(*box_mesh, cfg=_cfg(is_filter_ground_collision=False), gripper_collision_cfg=long_fingers)
    gen.generate()
    ok, pose, width = gen.get_grasp_poses(torch.eye(4), DOWN)
    assert ok is True and float(pose[2, 3] - 0.15) < 0


def test_requires_generate_first(box_mesh):
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    assert gen.antipodal_pairs is None
    with pytest.raises(RuntimeError, match="generate"):
        gen.get_grasp_poses(torch.eye(4), DOWN)
    with pytest.raises(RuntimeError):
        gen.get_valid_grasp_poses(torch.eye(4), DOWN)
    with pytest.raises(RuntimeError):
        gen.get_dual_arm_valid_grasp_poses(torch.eye(4), DOWN, [0, 1, 0])


def test_bad_inputs(box_gen):
    with pytest.raises(InputError):
        box_gen.get_grasp_poses(torch.eye(4) * 2, DOWN)  # not rigid
    with pytest.raises(InputError):
        box_gen.get_grasp_poses(torch.eye(3), DOWN)
    with pytest.raises(InputError):
        box_gen.get_grasp_poses(torch.eye(4), [0, 0, 0])
    with pytest.raises(InputError):
        box_gen.get_grasp_poses(torch.eye(4), [0, 0, -1, 0])
    with pytest.raises(ValueError):
        box_gen.get_valid_grasp_poses(torch.eye(4), DOWN, object_part="middle")
    with pytest.raises(ValueError):
        box_gen.get_dual_arm_valid_grasp_poses(torch.eye(4), DOWN, [0, 1, 0], middle_empty_ratio=1.0)
    with pytest.raises(InputError):
        box_gen.get_dual_arm_valid_grasp_poses(torch.eye(4), DOWN, [0, 0, 0])


def test_numpy_mesh_and_pose(box_mesh):
    v, f = box_mesh
    gen = GraspGenerator(v.numpy().astype(np.float64), f.numpy(), cfg=_cfg())
    gen.generate()
    ok, pose, width = gen.get_grasp_poses(np.eye(4), np.array(DOWN))
    assert ok and isinstance(pose, torch.Tensor) and pose.dtype == torch.float32


# --- object pose ---------------------------------------------------------------------------------

def test_translated_object_gives_translated_grasps(box_gen):
    ok0, P0, W0, C0 = box_gen.get_valid_grasp_poses(torch.eye(4), DOWN)
    T = _translation(0.3, -0.2, 0.5)
    ok1, P1, W1, C1 = box_gen.get_valid_grasp_poses(T, DOWN)
    assert ok0 and ok1 and P0.shape == P1.shape
    assert torch.allclose(C0, C1, atol=1e-4)
    assert torch.allclose(T @ P0, P1, atol=1e-4)
    _assert_valid_grasps(box_gen, T, DOWN, P1, W1, C1)


def test_rotated_object(box_gen):
    T = _rot_z(math.pi / 2, (0.1, 0.0, 0.0))
    ok, pose, width = box_gen.get_grasp_poses(T, DOWN)
    assert ok and width == pytest.approx(0.05, abs=0.003)
    # the box's narrow side is now along world y: the closing axis follows it
    assert abs(float(pose[1, 0])) > math.cos(math.pi / 12)
    assert float(pose[0, 3]) == pytest.approx(0.1, abs=0.03)


# --- ranking and NMS ----------------------------------------------------------------------------

def test_valid_grasps_sorted_capped_and_suppressed(box_mesh):
    cfg = _cfg(n_sample=5000, n_top_grasps=5, nms_distance=0.005, nms_angle=math.pi / 18)
    gen = GraspGenerator(*box_mesh, cfg=cfg)
    gen.generate()
    ok, poses, widths, costs = gen.get_valid_grasp_poses(torch.eye(4), DOWN)
    assert ok and poses.shape[0] == 5
    _assert_valid_grasps(gen, torch.eye(4), DOWN, poses, widths, costs)
    # no two returned grasps are duplicates
    _assert_no_duplicates(poses, cfg.nms_distance, cfg.nms_angle)
    # without the cap more grasps remain, still non-duplicates; the 5 are the best of them
    many = GraspGenerator(*box_mesh, cfg=cfg.copy(n_top_grasps=500))
    many.generate()
    ok, P, W, C = many.get_valid_grasp_poses(torch.eye(4), DOWN)
    assert P.shape[0] > 5
    _assert_no_duplicates(P, cfg.nms_distance, cfg.nms_angle)
    assert torch.allclose(P[:5], poses) and torch.allclose(C[:5], costs)
    # the candidates before NMS contain near-duplicates that were removed, and only those:
    # every dropped candidate has a better returned grasp within the NMS distance and angle
    cand = many.candidate_poses(torch.eye(4), DOWN)
    assert cand["poses"].shape[0] > 3 * P.shape[0]
    assert P.shape[0] < 500 and float(cand["costs"][0]) == pytest.approx(float(C[0]))
    kept = P.double().numpy()
    for pose, cost in zip(cand["poses"][:2000].double().numpy(), cand["costs"][:2000].tolist()):
        near = np.linalg.norm(kept[:, :3, 3] - pose[:3, 3], axis=1) < cfg.nms_distance
        dup = [k for k in np.nonzero(near)[0] if _rot_angle(kept[k, :3, :3], pose[:3, :3]) < cfg.nms_angle]
        assert dup, "a candidate that duplicates no returned grasp was dropped"
        assert float(C[min(dup)]) <= cost + 1e-6


def _assert_no_duplicates(poses, distance, angle):
    P = poses.double().numpy()
    for i in range(len(P)):
        for j in range(i + 1, len(P)):
            close = np.linalg.norm(P[i, :3, 3] - P[j, :3, 3]) < distance
            similar = _rot_angle(P[i, :3, :3], P[j, :3, :3]) < angle
            assert not (close and similar), (i, j)


def test_object_part_ranks_top_and_bottom(box_gen):
    side = [0.0, 1.0, 0.0]  # horizontal approach: grasps at every height of the box
    z = {}
    for part in ("center", "top", "bottom"):
        ok, poses, widths, costs = box_gen.get_valid_grasp_poses(torch.eye(4), side, object_part=part)
        assert ok
        _assert_valid_grasps(box_gen, torch.eye(4), side, poses, widths, costs)
        z[part] = poses[:5, 2, 3].numpy()
    # the best grasp is near the top / bottom / middle of the 12 cm tall box, and on average
    # the first grasps are ranked that way (the cost also weighs the x/y offset and the angle)
    assert z["top"][0] > 0.09
    assert z["bottom"][0] < 0.04
    assert abs(z["center"][0] - 0.06) < 0.02
    assert z["top"].mean() > z["center"].mean() + 0.01 > z["bottom"].mean() + 0.02
    # the same set of candidates is ranked differently, not filtered
    n = {p: box_gen.candidate_poses(torch.eye(4), side, p)["poses"].shape[0] for p in ("center", "top", "bottom")}
    assert n["center"] == n["top"] == n["bottom"]


def test_dual_arm_sides(box_mesh):
    gen = GraspGenerator(*box_mesh, cfg=_cfg(n_sample=5000, nms_distance=0.002))
    gen.generate()
    ratio = 0.4
    res = gen.get_dual_arm_valid_grasp_poses(torch.eye(4), DOWN, [0.0, 1.0, 0.0], middle_empty_ratio=ratio)
    assert set(res) == {"left", "right"}
    band = ratio * 0.08 / 2  # the box spans y in ±0.04
    (okl, Pl, Wl, Cl), (okr, Pr, Wr, Cr) = res["left"], res["right"]
    assert okl and okr and Pl.shape[0] >= 2 and Pr.shape[0] >= 2
    assert bool((Pl[:, 1, 3] < -band + 1e-6).all())
    assert bool((Pr[:, 1, 3] > band - 1e-6).all())
    _assert_valid_grasps(gen, torch.eye(4), DOWN, Pl, Wl, Cl)
    _assert_valid_grasps(gen, torch.eye(4), DOWN, Pr, Wr, Cr)
    # left/right follow the given direction: reversing it swaps the sides
    rev = gen.get_dual_arm_valid_grasp_poses(torch.eye(4), DOWN, [0.0, -1.0, 0.0], middle_empty_ratio=ratio)
    assert torch.allclose(rev["left"][1], Pr) and torch.allclose(rev["right"][1], Pl)
    # a wider empty band leaves fewer grasps per side
    wide = gen.get_dual_arm_valid_grasp_poses(torch.eye(4), DOWN, [0.0, 1.0, 0.0], middle_empty_ratio=0.8)
    assert bool((wide["left"][1][:, 1, 3] < -0.032 + 1e-6).all())
    assert bool((wide["right"][1][:, 1, 3] > 0.032 - 1e-6).all())


# --- regions and connected components --------------------------------------------------------------

@pytest.fixture
def fine_box(box_mesh):
    v, f = box_mesh
    v2, f2 = trimesh.remesh.subdivide_to_size(v.numpy().astype(np.float64), f.numpy(), max_edge=0.01)
    return torch.as_tensor(v2, dtype=torch.float32), torch.as_tensor(f2, dtype=torch.int64)


def test_region_by_vertices(fine_box):
    v, f = fine_box
    top_half = torch.nonzero(v[:, 2] >= 0.06 - 1e-7).reshape(-1)
    gen = GraspGenerator(v, f, cfg=_cfg())
    pairs = gen.generate(vertex_indices=top_half)
    assert pairs.shape[0] > 0.5 * N
    assert float(pairs[:, 1, 2].min()) >= 0.06 - 1e-5
    whole = gen.generate()
    assert float(whole[:, 1, 2].min()) < 0.03
    ok, pose, _ = gen.get_grasp_poses(torch.eye(4), DOWN)
    assert ok


def test_region_by_faces_and_errors(fine_box):
    v, f = fine_box
    gen = GraspGenerator(v, f, cfg=_cfg())
    low = np.nonzero((v.numpy()[f.numpy()][:, :, 2] <= 0.03 + 1e-7).all(axis=1))[0]
    pairs = gen.generate(face_indices=low)
    assert pairs.shape[0] > 0 and float(pairs[:, 1, 2].max()) <= 0.03 + 1e-5
    with pytest.raises(ValueError, match="not both"):
        gen.generate(vertex_indices=[0, 1, 2], face_indices=[0])
    with pytest.raises(InputError):
        gen.generate(face_indices=[f.shape[0]])
    with pytest.raises(InputError):
        gen.generate(vertex_indices=[-1])
    with pytest.raises(InputError):
        gen.generate(vertex_indices=[0])  # no whole face selected


def _sphere_with_two_caps():
    s = trimesh.creation.icosphere(subdivisions=3, radius=0.04)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    fz = v[f][:, :, 2]
    big = np.nonzero((fz > 0.02).all(axis=1))[0]
    small = np.nonzero((fz < -0.034).all(axis=1))[0]
    return v, f, big, small


def test_largest_connected_component(tmp_path):
    v, f, big, small = _sphere_with_two_caps()
    assert len(big) > 2 * len(small) > 0
    region = np.concatenate([big, small])
    both = GraspGenerator(v, f, cfg=_cfg()).generate(face_indices=region)
    zb = both[:, 1, 2].numpy()
    assert (zb > 0.02 - 1e-5).any() and (zb < -0.034 + 1e-5).any()
    gen = GraspGenerator(v, f, cfg=_cfg(use_largest_connected_component=True))
    only = gen.generate(face_indices=region)
    assert only.shape[0] > 0.5 * N
    assert float(only[:, 1, 2].min()) > 0.02 - 1e-5
    # the same through vertex_indices
    vi = np.unique(f[region])
    only_v = gen.generate(vertex_indices=vi)
    assert float(only_v[:, 1, 2].min()) > 0.02 - 1e-5


# --- cache ------------------------------------------------------------------------------------------

def test_cache_hit_and_keys(box_mesh, fresh_cache):
    first = GraspGenerator(*box_mesh, cfg=_cfg())
    a = first.generate()
    assert first.last_from_cache is False
    files = sorted((fresh_cache / "pairs").glob("*.npz"))
    assert len(files) == 1
    second = GraspGenerator(*box_mesh, cfg=_cfg())
    b = second.generate()
    assert second.last_from_cache is True
    assert torch.equal(a, b)
    # parameters that change the result change the key
    for cfg in (_cfg(n_sample=N + 1), _cfg(seed=1), _cfg(n_sample=N).copy(
            antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=N, max_angle=0.2))):
        g = GraspGenerator(*box_mesh, cfg=cfg)
        g.generate()
        assert g.last_from_cache is False
    assert len(list((fresh_cache / "pairs").glob("*.npz"))) == 4
    # so does the mesh
    v, f = box_mesh
    g = GraspGenerator(v * 0.9, f, cfg=_cfg())
    g.generate()
    assert g.last_from_cache is False
    # and the region
    g = GraspGenerator(*box_mesh, cfg=_cfg())
    g.generate(face_indices=[0, 1, 2, 3])
    assert g.last_from_cache is False
    g.generate(face_indices=[3, 2, 1, 0])
    assert g.last_from_cache is True
    assert not list(fresh_cache.rglob("*.tmp"))  # atomic writes leave no temp files


def test_corrupt_cache_file_is_recomputed(box_mesh, fresh_cache, caplog):
    a = GraspGenerator(*box_mesh, cfg=_cfg()).generate()
    (path,) = (fresh_cache / "pairs").glob("*.npz")
    path.write_bytes(b"this is not an npz file" * 10)
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        b = gen.generate()
    assert gen.last_from_cache is False
    assert torch.equal(a, b)
    assert any("recomputing" in r.getMessage() for r in caplog.records)
    gen.generate()
    assert gen.last_from_cache is True  # rewritten
    # a readable file with the wrong contents is recomputed too
    np.savez(path, pairs=np.zeros((4, 3), np.float32))
    c = gen.generate()
    assert gen.last_from_cache is False and torch.equal(a, c)
    # a pickled object array is refused (allow_pickle=False), not executed
    np.savez(path, pairs=np.array([object()], dtype=object), allow_pickle=True)
    d = gen.generate()
    assert gen.last_from_cache is False and torch.equal(a, d)


def test_use_cache_false_writes_nothing(box_mesh, fresh_cache):
    gen = GraspGenerator(*box_mesh, cfg=_cfg(), use_cache=False)
    gen.generate()
    gen.get_grasp_poses(torch.eye(4), DOWN)
    assert gen.last_from_cache is False
    assert not fresh_cache.exists() or not list(fresh_cache.rglob("*.npz"))


def test_hull_cache(box_mesh, fresh_cache):
    g1 = GraspGenerator(*box_mesh, cfg=_cfg())
    h1 = g1.hulls
    assert g1.collision_checker.convex.from_cache is False
    assert list((fresh_cache / "hulls").glob("*.npz"))
    g2 = GraspGenerator(*box_mesh, cfg=_cfg())
    h2 = g2.hulls
    assert g2.collision_checker.convex.from_cache is True
    assert len(h1) == len(h2) and all(np.array_equal(a[0], b[0]) for a, b in zip(h1, h2))


# --- visualisation ----------------------------------------------------------------------------------

def test_visualize_flags_without_recording(box_gen, caplog):
    with caplog.at_level(logging.INFO, logger="graspkit"):
        ok, pose, width = box_gen.get_grasp_poses(torch.eye(4), DOWN, visualize_collision=True, visualize_pose=True)
    assert ok
    msgs = [r.getMessage() for r in caplog.records]
    assert any("visualize_collision" in m and "no active Rerun recording" in m for m in msgs)
    assert any("visualize_pose" in m and "no active Rerun recording" in m for m in msgs)
    ok2, pose2, width2 = box_gen.get_grasp_poses(torch.eye(4), DOWN)
    assert torch.equal(pose, pose2) and width == width2


def test_visualize_flags_with_recording(box_gen, tmp_path):
    import rerun as rr
    from graspkit import visualize

    rec = rr.RecordingStream("graspkit-test")
    path = tmp_path / "grasps.rrd"
    rec.save(str(path))
    with rec:
        assert visualize.active_recording() is not None
        ok, _, _ = box_gen.get_grasp_poses(torch.eye(4), DOWN, visualize_collision=True, visualize_pose=True)
    rec.flush()
    rec.disconnect()
    assert ok
    assert path.is_file() and path.stat().st_size > 1000
