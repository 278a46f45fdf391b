"""AntipodalSampler on real meshes: widths, antipodality, the perturbation cone, seeds,
outer-surface contacts on unions of convex pieces, face restriction."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh

from graspkit import AntipodalSampler, AntipodalSamplerCfg, InputError
from graspkit.mesh import sample_surface
from graspkit.sampling import perturb_in_cone

N = 4000
MAX_ANGLE = math.pi / 12


def _sample(mesh, **kw):
    v, f = mesh
    face_indices = kw.pop("face_indices", None)
    cfg = AntipodalSamplerCfg(**{"n_sample": N, **kw})
    return AntipodalSampler(cfg).sample(v, f, face_indices=face_indices)


def _trimesh(mesh, process=False):
    v, f = mesh
    return trimesh.Trimesh(v.numpy().astype(np.float64), f.numpy(), process=process)


def _normals_at(tm: trimesh.Trimesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward face normals of the nearest faces and the distance to the surface."""
    closest, dist, tri = trimesh.proximity.closest_point(tm, points)
    return tm.face_normals[tri], dist


def _angles(pairs: torch.Tensor, tm: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Angle between the ray direction (surface point -> hit point) and the inward normal
    at the sampled point, and between it and the outward normal at the hit point."""
    q, p = pairs[:, 0].double().numpy(), pairs[:, 1].double().numpy()
    d = (q - p) / np.linalg.norm(q - p, axis=1, keepdims=True)
    n_p, _ = _normals_at(tm, p)
    n_q, _ = _normals_at(tm, q)
    a_p = np.arccos(np.clip(np.einsum("ij,ij->i", d, -n_p), -1, 1))
    a_q = np.arccos(np.clip(np.einsum("ij,ij->i", d, n_q), -1, 1))
    return a_p, a_q


def _widths(pairs):
    return (pairs[:, 0] - pairs[:, 1]).norm(dim=1).numpy()


# --- output contract ------------------------------------------------------------------------

def test_output_shape_dtype_and_points_on_surface(box_mesh):
    pairs = _sample(box_mesh)
    assert pairs.dtype == torch.float32 and pairs.ndim == 3 and pairs.shape[1:] == (2, 3)
    assert pairs.shape[0] > 0.5 * N  # most rays on a box give a pair
    tm = _trimesh(box_mesh)
    for k in (0, 1):
        _, dist = _normals_at(tm, pairs[:, k].double().numpy())
        assert dist.max() < 1e-5


def test_numpy_input_gives_same_pairs(box_mesh):
    v, f = box_mesh
    a = _sample((v, f))
    b = AntipodalSampler(AntipodalSamplerCfg(n_sample=N)).sample(v.numpy(), f.numpy())
    assert isinstance(b, torch.Tensor)
    assert torch.equal(a, b)


# --- widths and antipodality -----------------------------------------------------------------

def test_box_widths_and_antipodal_axes(box_mesh):
    pairs = _sample(box_mesh)
    w = _widths(pairs)
    near = lambda x: (w >= x - 1e-5) & (w <= x / math.cos(MAX_ANGLE) + 1e-5)  # noqa: E731
    across_x, across_y = near(0.05), near(0.08)
    # every pair spans the 5 cm or the 8 cm side; the 12 cm height is wider than max_length
    assert np.all(across_x | across_y)
    assert across_x.sum() > 0.2 * len(w) and across_y.sum() > 0.2 * len(w)
    assert w.max() < 0.1
    # axis of an x-pair is mostly along x, of a y-pair along y; no pair spans z
    axis = (pairs[:, 0] - pairs[:, 1]).numpy() / w[:, None]
    assert np.all(np.abs(axis[across_x, 0]) >= math.cos(MAX_ANGLE) - 1e-5)
    assert np.all(np.abs(axis[across_y & ~across_x, 1]) >= math.cos(MAX_ANGLE) - 1e-5)
    assert np.all(np.abs(axis[:, 2]) <= math.sin(MAX_ANGLE) + 1e-5)
    a_p, a_q = _angles(pairs, _trimesh(box_mesh))
    assert a_p.max() <= MAX_ANGLE + 1e-4 and a_q.max() <= MAX_ANGLE + 1e-4


def test_cylinder_widths(cylinder_mesh):
    pairs = _sample(cylinder_mesh)
    w = _widths(pairs)
    # a diameter (chords of a tilted ray: 0.06 cos(15 deg) .. 0.06 / cos(15 deg)); never the 0.10 height
    assert w.min() > 0.06 * math.cos(MAX_ANGLE) - 2e-3
    assert w.max() < 0.06 / math.cos(MAX_ANGLE) + 1e-4
    assert np.median(w) == pytest.approx(0.06, abs=2e-3)
    axis = (pairs[:, 0] - pairs[:, 1]).numpy() / w[:, None]
    assert np.all(np.abs(axis[:, 2]) <= math.sin(MAX_ANGLE) + 1e-4)  # radial, not along the height
    # the antipodal point is on the far side: the pair passes close to the axis
    mid = pairs.mean(dim=1).numpy()
    assert np.percentile(np.linalg.norm(mid[:, :2], axis=1), 90) < 0.015


def test_cylinder_height_appears_when_allowed(cylinder_mesh):
    w = _widths(_sample(cylinder_mesh, max_length=0.15))
    assert np.any(w > 0.099)


def test_length_limits_are_respected(box_mesh):
    pairs = _sample(box_mesh, min_length=0.06, max_length=0.09)
    w = _widths(pairs)
    assert len(w) > 0 and w.min() > 0.06 and w.max() < 0.09
    assert _sample(box_mesh, max_length=0.04).shape[0] == 0


# --- perturbation cone ----------------------------------------------------------------------------

def test_perturbation_spreads_directions_uniformly_in_the_cone(box_mesh):
    pairs = _sample(box_mesh)
    a_p, _ = _angles(pairs, _trimesh(box_mesh))
    assert a_p.max() <= MAX_ANGLE + 1e-4
    assert a_p.max() > 0.95 * MAX_ANGLE
    assert np.mean(a_p < 1e-3) < 0.01  # not along the normal
    assert a_p.std() > 0.15 * MAX_ANGLE
    # uniform in solid angle: P(angle < a/2) = (1 - cos(a/2)) / (1 - cos a) ≈ 0.25
    frac = np.mean(a_p < MAX_ANGLE / 2)
    expect = (1 - math.cos(MAX_ANGLE / 2)) / (1 - math.cos(MAX_ANGLE))
    assert frac == pytest.approx(expect, abs=0.05)


def test_tiny_cone_shrinks_the_spread(box_mesh):
    tiny = 1e-3
    pairs = _sample(box_mesh, max_angle=tiny)
    a_p, _ = _angles(pairs, _trimesh(box_mesh))
    assert a_p.max() < 2 * tiny
    w = _widths(pairs)
    assert np.all((np.abs(w - 0.05) < 1e-4) | (np.abs(w - 0.08) < 1e-4))


def test_perturb_in_cone_function():
    rng = np.random.default_rng(1)
    axis = rng.normal(size=(5000, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    d = perturb_in_cone(axis, 0.3, rng)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-9)
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", d, axis), -1, 1))
    assert ang.max() <= 0.3 + 1e-9 and ang.max() > 0.29
    # azimuth spread: the perturbation is not always towards the same side
    d2 = perturb_in_cone(np.tile([[0, 0, 1.0]], (2000, 1)), 0.3, rng)
    assert abs(d2[:, 0].mean()) < 0.01 and abs(d2[:, 1].mean()) < 0.01


def test_sample_surface_is_area_weighted():
    # two triangles of areas 0.5 and 3
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [5, 0, 0], [2, 2, 0]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    pts, fid = sample_surface(v, f, 20000, np.random.default_rng(0))
    assert np.mean(fid == 1) == pytest.approx(6 / 7, abs=0.02)
    assert np.all(pts[fid == 0, 0] + pts[fid == 0, 1] <= 1 + 1e-9)


# --- determinism -----------------------------------------------------------------------------------

def test_same_seed_same_pairs_other_seed_other_pairs(box_mesh):
    a = _sample(box_mesh, seed=3)
    b = _sample(box_mesh, seed=3)
    c = _sample(box_mesh, seed=4)
    assert torch.equal(a, b)
    assert not (a.shape == c.shape and torch.equal(a, c))


# --- unions of overlapping convex pieces (pybullet VHACD meshes) ---------------------------------

def _pieces(mesh):
    """Face planes (n, d) of every convex piece: n.x <= d inside."""
    tm = _trimesh(mesh, process=True)
    out = []
    for comp in tm.split(only_watertight=False):
        hull = comp.convex_hull
        assert abs(hull.volume - comp.volume) < 1e-3 * hull.volume  # each piece is convex
        n = hull.face_normals
        d = np.einsum("ij,ij->i", n, hull.triangles[:, 0])
        out.append((n, d))
    return out


def _signed(points, pieces):
    """(P, K) signed distance of points to each piece (max over its planes)."""
    return np.stack([(points @ n.T - d).max(axis=1) for n, d in pieces], axis=1)


@pytest.mark.parametrize("name", ["duck", "teddy", "blob000"])
def test_contacts_on_outer_surface_and_segment_inside(pybullet_mesh, name):
    mesh = pybullet_mesh(name)
    pieces = _pieces(mesh)
    assert len(pieces) >= 3
    # the test means something: part of the mesh surface lies inside other pieces
    tm = _trimesh(mesh)
    surf, fid = trimesh.sample.sample_surface(tm, 4000, seed=0)
    inward = surf - 1e-5 * tm.face_normals[fid]
    outward = surf + 1e-5 * tm.face_normals[fid]
    buried = (_signed(outward, pieces) < -1e-6).any(axis=1)
    assert buried.mean() > 0.02, f"{name}: expected faces inside the body"
    assert (_signed(inward, pieces) < 0).any(axis=1).mean() > 0.99

    pairs = _sample(mesh, n_sample=4000).double().numpy()
    assert len(pairs) > 100
    q, p = pairs[:, 0], pairs[:, 1]
    axis = (p - q) / np.linalg.norm(p - q, axis=1, keepdims=True)
    eps = 2e-5
    for contact, away in ((p, axis), (q, -axis)):
        pushed = contact + eps * away  # just outside, away from the other contact
        inside_any = (_signed(pushed, pieces) < -1e-7).any(axis=1)
        assert inside_any.sum() == 0, f"{name}: {inside_any.sum()} contacts on faces inside the body"
        pulled = contact - eps * away  # just inside the body
        assert (_signed(pulled, pieces) < 1e-7).any(axis=1).all()
    for s in np.linspace(0.05, 0.95, 10):
        pts = q + s * (p - q)
        assert (_signed(pts, pieces) < 1e-6).any(axis=1).all(), f"{name}: a segment leaves the body"


def test_segments_inside_watertight_mug(mug_mesh):
    pairs = _sample(mug_mesh).double().numpy()
    assert len(pairs) > 500
    tm = _trimesh(mug_mesh)
    assert tm.is_watertight
    q, p = pairs[:, 0], pairs[:, 1]
    for s in (0.25, 0.5, 0.75):
        inside = tm.contains(q + s * (p - q))
        assert inside.mean() > 0.995
    # both narrow (wall, handle) and wide (across the cup) pairs exist
    w = np.linalg.norm(p - q, axis=1)
    assert np.any(w < 0.015) and np.any(w > 0.07)


def test_non_watertight_pybullet_mug_gives_pairs(pb_mug_mesh):
    pairs = _sample(pb_mug_mesh)
    assert pairs.shape[0] > 0.2 * N
    assert _widths(pairs).max() < 0.1


# --- restriction to faces -------------------------------------------------------------------------

@pytest.fixture
def fine_box(box_mesh):
    v, f = box_mesh
    v2, f2 = trimesh.remesh.subdivide_to_size(v.numpy().astype(np.float64), f.numpy(), max_edge=0.01)
    return torch.as_tensor(v2, dtype=torch.float32), torch.as_tensor(f2, dtype=torch.int64)


def test_face_indices_restrict_sampled_points(fine_box):
    v, f = fine_box
    top = np.nonzero((v.numpy()[f.numpy()][:, :, 2] >= 0.06 - 1e-7).all(axis=1))[0]
    assert 0 < len(top) < f.shape[0]
    pairs = _sample(fine_box, face_indices=torch.as_tensor(top))
    assert pairs.shape[0] > 0.5 * N
    assert float(pairs[:, 1, 2].min()) >= 0.06 - 1e-5
    # the far contacts are on the whole mesh, still antipodal across x or y
    w = _widths(pairs)
    assert np.all(((w > 0.0499) & (w < 0.052)) | ((w > 0.0799) & (w < 0.083)))
    everywhere = _sample(fine_box)
    assert float(everywhere[:, 1, 2].min()) < 0.03


@pytest.mark.parametrize("bad", [np.array([], np.int64), np.array([0, 10_000]), np.array([-1])])
def test_bad_face_indices(box_mesh, bad):
    with pytest.raises(InputError):
        _sample(box_mesh, face_indices=bad)
