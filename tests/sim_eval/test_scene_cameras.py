"""sim_eval.scene.cameras: camera poses, intrinsics and MuJoCo depth / segmentation renders.

The renders are checked against a reference built independently of the module: the same
meshes (real pybullet_data objects, the mug concave) and table box in an open3d
RaycastingScene, rays through each pixel centre from the camera's own pose.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

import open3d as o3d
import pybullet_data
import trimesh

from graspkit.errors import ConfigError, InputError
from sim_eval.scene.cameras import CameraCfg, camera_poses, intrinsics, render_views

TABLE_TOP_Z = 0.3
TABLE_SIZE = (0.8, 0.6)
TABLE_THICKNESS = 0.05

#: (path in pybullet_data, modelled y-up, largest extent after scaling (m), table-top xy of its box centre)
OBJECTS = [
    ("objects/mug.obj", False, 0.10, (0.02, -0.02)),  # concave: open cup and a handle
    ("duck.obj", True, 0.08, (-0.14, 0.08)),
    ("teddy2_VHACD_CHs.obj", True, 0.12, (0.12, 0.13)),
]


def _load(path: str, y_up: bool, size: float, xy) -> tuple[np.ndarray, np.ndarray]:
    mesh = trimesh.load(os.path.join(pybullet_data.getDataPath(), path), force="mesh", process=False)
    V = np.asarray(mesh.vertices, dtype=np.float64)
    if y_up:  # stand it upright: +90 deg about x takes its y axis to z
        V = V @ np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]).T
    F = np.asarray(mesh.faces, dtype=np.int64)
    V = V * (size / np.ptp(V, axis=0).max())
    lo, hi = V.min(axis=0), V.max(axis=0)
    V = V + [xy[0] - (lo[0] + hi[0]) / 2, xy[1] - (lo[1] + hi[1]) / 2, TABLE_TOP_Z - lo[2]]
    return V, F


def _table_mesh() -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=(*TABLE_SIZE, TABLE_THICKNESS))
    box.apply_translation([0.0, 0.0, TABLE_TOP_Z - TABLE_THICKNESS / 2])
    return box


def _raycasting_scene(objects):
    """open3d scene of the objects and the table; returns it and geometry id -> object index."""
    scene = o3d.t.geometry.RaycastingScene()
    id_to_index = {}
    for i, (V, F) in enumerate(objects):
        gid = scene.add_triangles(o3d.core.Tensor(V.astype(np.float32)), o3d.core.Tensor(F.astype(np.uint32)))
        id_to_index[gid] = i
    table = _table_mesh()
    scene.add_triangles(o3d.core.Tensor(np.asarray(table.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(table.faces, np.uint32)))
    return scene, id_to_index


def _pixel_rays(K: np.ndarray, T: np.ndarray, H: int, W: int) -> tuple[np.ndarray, np.ndarray]:
    """World directions (H*W, 3) with camera z = 1 through each pixel centre (u column, v row),
    and the camera-frame K^-1 [u, v, 1] (H*W, 3)."""
    v, u = np.mgrid[0:H, 0:W]
    pix = np.stack([u.ravel(), v.ravel(), np.ones(H * W)], axis=1).astype(np.float64)
    cam = pix @ np.linalg.inv(K).T
    return cam @ T[:3, :3].T, cam


@pytest.fixture(scope="module")
def scene():
    objects = [_load(*obj) for obj in OBJECTS]
    # the objects' footprints must not overlap
    boxes = [(V.min(axis=0)[:2], V.max(axis=0)[:2]) for V, _ in objects]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert np.any(boxes[i][1] < boxes[j][0]) or np.any(boxes[j][1] < boxes[i][0]), (i, j)
    cfg = CameraCfg()
    poses = camera_poses(2, cfg, np.random.default_rng(0), table_top_z=TABLE_TOP_Z)
    views = render_views(objects, TABLE_SIZE, TABLE_TOP_Z, poses, cfg, table_thickness=TABLE_THICKNESS)
    ref, id_to_index = _raycasting_scene(objects)
    return {"objects": objects, "cfg": cfg, "poses": poses, "views": views, "ref": ref, "id_to_index": id_to_index}


def _reference_hits(scene, view):
    """Per pixel: reference object index (-1 table / miss), reference depth (0 on a miss), hit point."""
    cfg = scene["cfg"]
    T = view["camera_pose"]
    dirs, _ = _pixel_rays(view["K"], T, cfg.height, cfg.width)
    rays = np.concatenate([np.broadcast_to(T[:3, 3], dirs.shape), dirs], axis=1).astype(np.float32)
    hit = scene["ref"].cast_rays(o3d.core.Tensor(rays))
    t = hit["t_hit"].numpy().astype(np.float64)  # in units of the ray direction: camera z
    gids = hit["geometry_ids"].numpy()
    index = np.array([scene["id_to_index"].get(int(g), -1) for g in gids.ravel()], dtype=np.int32)
    missed = ~np.isfinite(t)
    depth = np.where(missed, 0.0, t)
    points = T[:3, 3] + dirs * np.where(missed, 0.0, t)[:, None]
    shape = (cfg.height, cfg.width)
    return index.reshape(shape), depth.reshape(shape), points.reshape(*shape, 3)


def test_view_contents(scene):
    cfg = scene["cfg"]
    assert len(scene["views"]) == 2
    for view, T in zip(scene["views"], scene["poses"]):
        assert view["depth"].dtype == np.float32 and view["depth"].shape == (cfg.height, cfg.width)
        assert view["segmentation"].dtype == np.int32 and view["segmentation"].shape == (cfg.height, cfg.width)
        assert view["rgb"].dtype == np.uint8 and view["rgb"].shape == (cfg.height, cfg.width, 3)
        assert view["K"].dtype == np.float64 and view["camera_pose"].dtype == np.float64
        np.testing.assert_array_equal(view["camera_pose"], T)
        assert set(np.unique(view["segmentation"])) <= {-1, 0, 1, 2}
        assert (view["depth"] >= 0).all() and (view["depth"] > 0).any() and (view["depth"] == 0).any()
        # objects are drawn in distinct colours
        seg = view["segmentation"]
        colours = [np.median(view["rgb"][seg == i], axis=0) for i in np.unique(seg) if i >= 0]
        for a in range(len(colours)):
            for b in range(a + 1, len(colours)):
                assert np.abs(colours[a] - colours[b]).max() > 30


def test_depth_lands_on_surfaces(scene):
    cfg = scene["cfg"]
    for view in scene["views"]:
        depth, seg, T = view["depth"].astype(np.float64).ravel(), view["segmentation"].ravel(), view["camera_pose"]
        _, cam = _pixel_rays(view["K"], T, cfg.height, cfg.width)
        valid = depth > 0
        p_cam = cam[valid] * depth[valid, None]
        p_world = p_cam @ T[:3, :3].T + T[:3, 3]
        dist = scene["ref"].compute_distance(o3d.core.Tensor(p_world.astype(np.float32))).numpy()
        on_object = seg[valid] >= 0
        for name, d in (("objects", dist[on_object]), ("table", dist[~on_object])):
            assert len(d) > 1000, name
            med, p95 = np.median(d), np.percentile(d, 95)
            assert med <= 1e-3 and p95 <= 3e-3, f"{name}: median {med * 1e3:.3f} mm, p95 {p95 * 1e3:.3f} mm"


def test_depth_matches_reference_and_concave_mesh_renders_concave(scene):
    """Rendered depth equals the reference ray cast; where the reference ray hits the mug
    inside its convex hull (the cup's inside, behind the handle), the render does too."""
    mug_V, mug_F = scene["objects"][0]
    hull = trimesh.Trimesh(mug_V, mug_F, process=False).convex_hull
    hull_scene = o3d.t.geometry.RaycastingScene()
    hull_scene.add_triangles(o3d.core.Tensor(np.asarray(hull.vertices, np.float32)),
                             o3d.core.Tensor(np.asarray(hull.faces, np.uint32)))
    n_inside = 0
    for view in scene["views"]:
        index, ref_depth, ref_points = _reference_hits(scene, view)
        depth = view["depth"].astype(np.float64)
        both = (depth > 0) & (ref_depth > 0)
        err = np.abs(depth - ref_depth)[both]
        assert np.median(err) <= 1e-3, np.median(err)
        # reference hits on the mug well inside its hull
        on_mug = index == 0
        d_hull = np.zeros(index.shape)
        d_hull[on_mug] = hull_scene.compute_distance(o3d.core.Tensor(ref_points[on_mug].astype(np.float32))).numpy()
        inside = on_mug & (d_hull > 0.005)
        n_inside += int(inside.sum())
        if inside.sum():
            err_in = np.abs(depth - ref_depth)[inside]
            assert np.percentile(err_in, 90) <= 3e-3, np.percentile(err_in, 90)
            assert (view["segmentation"][inside] == 0).mean() >= 0.9
    assert n_inside >= 100, "the cameras should see into the mug"


def test_segmentation_matches_ray_cast(scene):
    agree, total = 0, 0
    for view in scene["views"]:
        index, _, _ = _reference_hits(scene, view)
        seg = view["segmentation"]
        agree += int((seg == index).sum())
        total += seg.size
        visible_ref = set(np.unique(index[index >= 0]).tolist())
        visible = set(np.unique(seg[seg >= 0]).tolist())
        assert visible_ref, "the reference should see at least one object"
        assert visible_ref <= visible, (visible_ref, visible)
    assert agree / total >= 0.95, agree / total


def test_intrinsics_formula():
    cfg = CameraCfg(width=320, height=200, fovy_deg=60.0)
    K = intrinsics(cfg)
    f = 100.0 / math.tan(math.radians(30.0))
    np.testing.assert_allclose(K, [[f, 0, 159.5], [0, f, 99.5], [0, 0, 1]])
    assert K.dtype == np.float64


def test_camera_poses_rigid_and_looking_at_table():
    cfg = CameraCfg()
    K = intrinsics(cfg)
    poses = camera_poses(200, cfg, np.random.default_rng(3), table_top_z=TABLE_TOP_Z)
    assert poses.shape == (200, 4, 4) and poses.dtype == np.float64
    R, t = poses[:, :3, :3], poses[:, :3, 3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_array_equal(poses[:, 3], np.broadcast_to([0, 0, 0, 1], (200, 4)))
    z = R[:, :, 2]
    # the optical axis meets the table plane within the jitter square, at the drawn distance and elevation
    s = (TABLE_TOP_Z - t[:, 2]) / z[:, 2]
    assert (s > 0).all()
    look = t + s[:, None] * z
    assert np.abs(look[:, :2]).max() <= cfg.look_jitter + 1e-9
    assert (s >= cfg.distance[0] - 1e-9).all() and (s <= cfg.distance[1] + 1e-9).all()
    elevation = np.degrees(np.arcsin(-z[:, 2]))
    assert (elevation >= cfg.elevation_deg[0] - 1e-9).all() and (elevation <= cfg.elevation_deg[1] + 1e-9).all()
    # azimuths spread around the table
    az = np.arctan2(t[:, 1] - look[:, 1], t[:, 0] - look[:, 0])
    assert np.histogram(az, bins=4, range=(-np.pi, np.pi))[0].min() > 20
    for T in poses:
        inv = np.linalg.inv(T)
        centre = inv @ [0.0, 0.0, TABLE_TOP_Z, 1.0]
        above = inv @ [0.0, 0.0, TABLE_TOP_Z + 0.1, 1.0]
        assert centre[2] > 0
        u, v, w = K @ centre[:3]
        assert 0 <= u / w <= cfg.width - 1 and 0 <= v / w <= cfg.height - 1
        # world up is up on screen: a point above the centre is on a smaller row
        assert (K @ above[:3])[1] / above[2] < v / w
        # image x is horizontal
        assert abs(T[2, 0]) < 1e-12
    # the same generator state gives the same poses
    np.testing.assert_array_equal(poses, camera_poses(200, cfg, np.random.default_rng(3), table_top_z=TABLE_TOP_Z))


def test_straight_down_camera_is_well_defined():
    poses = camera_poses(5, CameraCfg(elevation_deg=(90.0, 90.0)), np.random.default_rng(1))
    assert np.isfinite(poses).all()
    np.testing.assert_allclose(poses[:, :3, 2], np.broadcast_to([0, 0, -1], (5, 3)), atol=1e-12)


@pytest.mark.parametrize("kw", [
    {"fovy_deg": 0}, {"fovy_deg": 180.0}, {"fovy_deg": -10.0},
    {"width": 0}, {"width": -5}, {"height": 0}, {"width": 64.5},
    {"distance": (1.0, 0.5)}, {"distance": (0.0, 0.5)}, {"distance": 0.5},
    {"elevation_deg": (0.0, 40.0)}, {"elevation_deg": (30.0, 95.0)}, {"elevation_deg": (60.0, 30.0)},
    {"look_jitter": -0.01},
])
def test_bad_config(kw):
    with pytest.raises(ConfigError):
        CameraCfg(**kw)


def test_bad_render_input():
    cfg = CameraCfg(width=32, height=24)
    V = np.array([[0, 0, 0.3], [0.05, 0, 0.3], [0, 0.05, 0.3]], float)
    F = np.array([[0, 1, 2]])
    with pytest.raises(InputError, match=r"\(C, 4, 4\)") as exc:
        render_views([(V, F)], TABLE_SIZE, TABLE_TOP_Z, np.eye(4), cfg)
    assert isinstance(exc.value, ValueError)
    with pytest.raises(InputError, match=r"\(C, 4, 4\)"):
        render_views([(V, F)], TABLE_SIZE, TABLE_TOP_Z, np.zeros((2, 3, 4)), cfg)
    with pytest.raises(InputError, match="rigid"):
        render_views([(V, F)], TABLE_SIZE, TABLE_TOP_Z, 2 * np.eye(4)[None], cfg)
    with pytest.raises(InputError, match="faces"):
        render_views([(V, F + 5)], TABLE_SIZE, TABLE_TOP_Z, np.eye(4)[None], cfg)
    with pytest.raises(InputError, match="table_size"):
        render_views([(V, F)], (0.0, 0.5), TABLE_TOP_Z, np.eye(4)[None], cfg)


def test_single_triangle_scene_renders():
    """An open, flat mesh (zero volume) compiles and renders; a camera straight above sees it."""
    cfg = CameraCfg(width=64, height=48, fovy_deg=40.0)
    V = np.array([[-0.05, -0.05, 0.301], [0.05, -0.05, 0.301], [0.0, 0.06, 0.301]])
    F = np.array([[0, 1, 2]])
    pose = camera_poses(1, cfg.copy(elevation_deg=(90.0, 90.0), distance=(0.5, 0.5), look_jitter=0.0),
                        np.random.default_rng(0), table_top_z=TABLE_TOP_Z)
    (view,) = render_views([(V, F)], TABLE_SIZE, TABLE_TOP_Z, pose, cfg)
    seg, depth = view["segmentation"], view["depth"]
    assert seg[24, 32] == 0
    assert abs(depth[24, 32] - 0.499) < 1e-4
    assert (seg == -1).any() and (seg == 0).any()
    assert render_views([(V, F)], TABLE_SIZE, TABLE_TOP_Z, np.zeros((0, 4, 4)), cfg) == []
