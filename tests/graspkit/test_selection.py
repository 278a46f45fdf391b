"""graspkit.selection: camera projection, rectangle test, faces in a rectangle, largest component."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from graspkit.errors import InputError
from graspkit.selection import Camera, faces_in_rect, look_at_wxyz, points_in_rect, project_points, quat_to_matrix


def front_camera(target=(0.0, 0.0, 0.0), dist=1.0, fov=math.radians(60), aspect=1.5):
    """At ``dist`` on -y from ``target``, looking along +y, z up: image right is +x, image down is -z."""
    t = np.asarray(target, float)
    return Camera.looking_at(t + [0.0, -dist, 0.0], t, (0, 0, 1), fov=fov, aspect=aspect)


def test_quat_to_matrix_matches_viser():
    import viser.transforms as tf
    rng = np.random.default_rng(0)
    for q in rng.normal(size=(20, 4)):
        q /= np.linalg.norm(q)
        np.testing.assert_allclose(quat_to_matrix(q), tf.SO3(q).as_matrix(), atol=1e-12)


def test_look_at_is_opencv():
    cam = front_camera()
    R = quat_to_matrix(cam.wxyz)
    np.testing.assert_allclose(R[:, 0], [1, 0, 0], atol=1e-12)  # x: image right
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)  # y: image down
    np.testing.assert_allclose(R[:, 2], [0, 1, 0], atol=1e-12)  # z: look direction
    assert np.linalg.det(R) == pytest.approx(1.0)
    with pytest.raises(InputError):
        look_at_wxyz((0, 0, 1), (0, 0, 0), (0, 0, 1))  # up parallel to the view
    with pytest.raises(InputError):
        look_at_wxyz((0, 0, 0), (0, 0, 0))


def test_projection_pinhole_values():
    fov, aspect = math.radians(60), 1.5
    cam = front_camera(fov=fov, aspect=aspect)
    t = math.tan(fov / 2)
    pts = torch.tensor(
        [
            [0.0, 0.0, 0.0],  # centre
            [0.0, 1.0, 2 * t],  # top edge at depth 2: +z is image up
            [2 * t * aspect, 1.0, 0.0],  # right edge at depth 2
            [0.1, -0.5, -0.05],  # depth 0.5
        ]
    )
    uv, depth = project_points(pts, cam)
    assert uv.dtype == torch.float32 and depth.shape == (4,)
    np.testing.assert_allclose(depth.numpy(), [1.0, 2.0, 2.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(uv[0].numpy(), [0.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(uv[1].numpy(), [0.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(uv[2].numpy(), [1.0, 0.5], atol=1e-6)
    np.testing.assert_allclose(
        uv[3].numpy(), [0.5 + 0.1 / (0.5 * 2 * t * aspect), 0.5 + 0.05 / (0.5 * 2 * t)], atol=1e-6
    )


def test_projection_of_a_rotated_camera_is_invariant():
    """Moving the scene and the camera by one rigid motion keeps the image coordinates."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.2, 0.2, size=(50, 3))
    cam = front_camera(dist=1.0)
    uv0, d0 = project_points(pts, cam)
    R = Rotation.from_rotvec([0.3, -0.7, 1.1]).as_matrix()
    shift = np.array([0.5, -2.0, 0.3])
    Rc = R @ quat_to_matrix(cam.wxyz)
    x, y, z, w = Rotation.from_matrix(Rc).as_quat()
    cam2 = Camera(tuple(R @ np.asarray(cam.position) + shift), (w, x, y, z), cam.fov, cam.aspect)
    uv1, d1 = project_points(pts @ R.T + shift, cam2)
    np.testing.assert_allclose(uv1.numpy(), uv0.numpy(), atol=1e-5)
    np.testing.assert_allclose(d1.numpy(), d0.numpy(), atol=1e-5)


def test_points_in_rect_corners_any_order_and_behind_camera():
    cam = front_camera()
    pts = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [-0.2, 0.0, 0.0], [0.0, -2.0, 0.0], [0.2, -2.0, 0.0]])
    # The last two are behind the camera (y = -2 < -1); the 5th would project left of centre.
    m1 = points_in_rect(pts, cam, (0.45, 0.4), (1.0, 0.6))
    m2 = points_in_rect(pts, cam, (1.0, 0.6), (0.45, 0.4))
    assert m1.dtype == torch.bool
    assert m1.tolist() == m2.tolist() == [True, True, False, False, False]
    assert points_in_rect(pts, cam, (0, 0), (1, 1)).tolist() == [True, True, True, False, False]
    with pytest.raises(InputError):
        points_in_rect(pts, cam, (0, 0, 0), (1, 1))
    with pytest.raises(InputError):
        points_in_rect(pts[:, :2], cam, (0, 0), (1, 1))


def test_faces_in_rect_box(box_mesh):
    v, f = box_mesh  # 5 x 8 x 12 cm box, centred in x/y, z from 0 to 0.12
    cam = front_camera(target=(0.0, 0.0, 0.06), dist=0.4)
    everything = faces_in_rect(v, f, cam, (0, 0), (1, 1))
    assert everything.dtype == torch.int64 and everything.tolist() == list(range(f.shape[0]))
    assert faces_in_rect(v, f, cam, (0.0, 0.0), (0.1, 0.1)).numel() == 0
    # Right half of the image: only the faces of the +x side have all vertices there.
    right = faces_in_rect(v, f, cam, (0.5, 0.0), (1.0, 1.0))
    assert right.numel() == 2
    assert bool((v[f[right]][..., 0] > 0).all())
    # Upper half: the top face (z = 0.12, every vertex above the target).
    top = faces_in_rect(v, f, cam, (0.0, 0.0), (1.0, 0.5))
    assert top.numel() == 2 and bool((v[f[top]][..., 2] > 0.119).all())


def test_faces_in_rect_numpy_and_tensor_agree(mug_mesh):
    v, f = mug_mesh
    cam = front_camera(target=(0.02, 0.0, 0.05), dist=0.3, aspect=1.6)
    a = faces_in_rect(v, f, cam, (0.55, 0.05), (0.98, 0.95))
    b = faces_in_rect(v.numpy(), f.numpy(), cam, (0.55, 0.05), (0.98, 0.95))
    assert torch.equal(a, b) and 0 < a.numel() < f.shape[0]
    uv, depth = project_points(v[f[a]].reshape(-1, 3), cam)
    assert bool((uv[:, 0] >= 0.55).all() and (uv[:, 0] <= 0.98).all() and (depth > 0).all())


def test_largest_component():
    # Two separate triangle fans: 3 faces around vertex 0 and 1 face (vertices 5..7).
    v = np.array(
        [[0, 0, 0], [0.1, 0, 0], [0, 0, 0.1], [-0.1, 0, 0], [0, 0, -0.1], [0.3, 0, 0.3], [0.4, 0, 0.3], [0.3, 0, 0.4]],
        dtype=np.float32,
    )
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [5, 6, 7]])
    cam = front_camera(target=(0.15, 0.0, 0.15), dist=1.0)
    assert faces_in_rect(v, f, cam, (0, 0), (1, 1)).tolist() == [0, 1, 2, 3]
    assert faces_in_rect(v, f, cam, (0, 0), (1, 1), largest_component=True).tolist() == [0, 1, 2]
    assert faces_in_rect(v, f, cam, (0, 0), (0.01, 0.01), largest_component=True).numel() == 0
    with pytest.raises(InputError):
        faces_in_rect(v, np.array([[0, 1, 9]]), cam, (0, 0), (1, 1))


def test_camera_validation_and_from_viser_like():
    with pytest.raises(InputError):
        Camera((0, 0, 0), (1, 0, 0, 0), fov=0.0, aspect=1.0)
    with pytest.raises(InputError):
        Camera((0, 0, 0), (1, 0, 0, 0), fov=1.0, aspect=-1.0)
    with pytest.raises(InputError):
        Camera((0, 0, float("nan")), (1, 0, 0, 0), fov=1.0, aspect=1.0)
    with pytest.raises(InputError):
        Camera((0, 0, 0), (0, 0, 0, 0), fov=1.0, aspect=1.0)
    with pytest.raises(TypeError):
        project_points(np.zeros((1, 3)), "not a camera")

    class FakeHandle:  # what viser's client.camera offers
        position = np.array([0.0, -1.0, 0.0])
        wxyz = np.array([2.0, 0.0, 0.0, 0.0])  # normalised by Camera
        fov = 1.0
        aspect = 1.25

    cam = Camera.from_viser(FakeHandle())
    assert cam.wxyz == (1.0, 0.0, 0.0, 0.0) and cam.aspect == 1.25 and cam.to_dict()["fov"] == 1.0
