"""Hardening (issue 9): big convex meshes stay bounded in memory, hulls are reduced to a capped
vertex count that still covers them, long decompositions say so, results do not depend on how
far from the world origin the object is, and the "no pairs" / "no generate()" cases say why."""
from __future__ import annotations

import json
import logging
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch
import trimesh

from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg

DOWN = [0.0, 0.0, -1.0]


def _cfg(n_sample=3000, seed=0, **kw):
    return GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=n_sample, seed=seed), **kw)


def _face_planes(tm: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normals and offsets of a convex mesh's faces, by trimesh (independent of graspkit)."""
    n = np.asarray(tm.face_normals)
    return n, np.einsum("ij,ij->i", n, np.asarray(tm.triangles)[:, 0])


# --- item 2: big convex meshes -------------------------------------------------------------------

def test_simplified_hull_of_a_big_sphere_is_a_capped_cover():
    """An 81,920-face sphere (r = 4 cm): at most 256 vertices, contains every original vertex,
    its vertices at most 2 mm outside the sphere (1.55 mm measured), volume within +3.5 %."""
    from graspkit.convex import simplify_hull

    r = 0.04
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=r)
    hull = sphere.convex_hull
    v, f = simplify_hull(np.asarray(hull.vertices), np.asarray(hull.faces), max_vertices=256)
    assert 8 <= len(v) <= 256
    out = trimesh.Trimesh(v, f)
    assert out.is_watertight and out.is_convex
    n, d = _face_planes(out)
    assert float((np.asarray(sphere.vertices) @ n.T - d).max()) <= 1e-12  # conservative: a cover
    gap = float(np.linalg.norm(v, axis=1).max() - r)
    ratio = out.volume / (4 / 3 * math.pi * r**3)
    print(f"simplified 81,920-face sphere: {len(v)} vertices, max gap {gap * 1e3:.2f} mm, volume x{ratio:.4f}")
    assert 0 <= gap < 0.002
    assert 1.0 < ratio < 1.035
    # a small hull is returned as it is
    box = trimesh.creation.box([0.05, 0.08, 0.12])
    bv, bf = simplify_hull(np.asarray(box.vertices), np.asarray(box.faces), max_vertices=256)
    assert np.array_equal(bv, box.vertices) and np.array_equal(bf, box.faces)


def test_box_with_many_coplanar_faces_is_reduced_exactly():
    """A box subdivided into 49,152 triangles (convex hull: 24,578 vertices on 6 planes) becomes
    its 8 corners: the greedy cut stops when no vertex is outside."""
    from graspkit.convex import simplify_hull

    box = trimesh.creation.box([0.05, 0.08, 0.12])
    for _ in range(6):
        box = box.subdivide()
    v, f = simplify_hull(np.asarray(box.vertices), np.asarray(box.faces), max_vertices=64)
    assert len(v) == 8
    assert trimesh.Trimesh(v, f).volume == pytest.approx(0.05 * 0.08 * 0.12, rel=1e-9)


def test_given_big_hull_is_reduced_and_still_collides_near_its_surface():
    from graspkit import ConvexCollisionChecker

    r = 0.04
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)  # 10,242 vertices
    v = torch.as_tensor(sphere.vertices, dtype=torch.float32)
    f = torch.as_tensor(sphere.faces)
    chk = ConvexCollisionChecker(v, f, hulls=[(sphere.vertices, sphere.faces)], max_hull_vertices=128)
    assert len(chk.hulls) == 1 and len(chk.hulls[0][0]) <= 128
    dirs = np.random.default_rng(1).normal(size=(500, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    inside = torch.as_tensor(dirs * (r - 1e-4), dtype=torch.float32)[None]  # 0.1 mm under the surface
    hit, _ = chk.query_batch_points(inside)
    assert bool(hit.all())  # the reduced hull covers the sphere: nothing inside is missed
    far = torch.as_tensor(dirs * (r + 0.004), dtype=torch.float32)[None]  # 4 mm outside
    hit, _ = chk.query_batch_points(far)
    assert not bool(hit.any())


_CHILD = textwrap.dedent(
    """
    import json, os, resource, sys, time
    os.environ["GRASPKIT_CACHE_DIR"] = sys.argv[1]
    import numpy as np, torch, trimesh
    from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg
    sphere = trimesh.creation.icosphere(subdivisions=7, radius=0.04)
    v = np.asarray(sphere.vertices, np.float32); f = np.asarray(sphere.faces, np.int64)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    gen = GraspGenerator(v, f, GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=2000, seed=0)))
    gen.generate()
    ok, pose, width = gen.get_grasp_poses(torch.eye(4), [0.0, 0.0, -1.0])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"faces": len(f), "base_kb": base, "peak_kb": peak, "wall_s": time.perf_counter() - t0,
                      "ok": bool(ok), "width": width, "hull_vertices": [len(h[0]) for h in gen.hulls]}))
    """
)


def test_300k_face_sphere_generates_in_bounded_memory(tmp_path):
    """The issue's 327,680-face icosphere (r = 4 cm) through generate() + get_grasp_poses, in a
    child process: peak RSS at most 1 GB above the imports (it asked for 400 GiB before)."""
    res = subprocess.run([sys.executable, "-c", _CHILD, str(tmp_path / "cache")], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    extra_mb = (out["peak_kb"] - out["base_kb"]) / 1024
    print(f"300k sphere: {out['faces']} faces, peak RSS +{extra_mb:.0f} MB over imports, {out['wall_s']:.1f} s")
    assert out["faces"] == 327680
    assert extra_mb <= 1024
    assert out["hull_vertices"] and max(out["hull_vertices"]) <= 256
    assert out["ok"] and 0.075 < out["width"] < 0.0801  # a grasp across the 8 cm sphere


# --- item 2: long decompositions ---------------------------------------------------------------

def test_long_decomposition_is_announced_with_the_way_to_speed_it_up(project_mesh, caplog, monkeypatch):
    import graspkit.convex as convex

    v, f = project_mesh("l_bracket")
    monkeypatch.setattr(convex, "LARGE_MESH_FACES", 10)  # the L-bracket (26 faces) counts as big
    with caplog.at_level(logging.INFO, logger="graspkit"):
        convex.decompose(v.double().numpy(), f.numpy(), 4, use_cache=False)
    msgs = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert any("decomposing" in m and "CoACD" in m and "may take a while" in m and "pre-simplify" in m
               and "decomposition_max_faces" in m for m in msgs), msgs


def test_presimplified_decomposition_covers_the_mesh(project_mesh, caplog):
    """decomposition_max_faces: CoACD gets about that many faces, and the hulls still hold the body."""
    from graspkit import ConvexCollisionChecker

    v, f = project_mesh("l_bracket")
    tm = trimesh.Trimesh(v.double().numpy(), f.numpy())
    for _ in range(4):
        tm = tm.subdivide()  # 6,656 faces, same shape
    with caplog.at_level(logging.INFO, logger="graspkit"):
        chk = ConvexCollisionChecker(tm.vertices, tm.faces, max_decomposition_hulls=8, max_coacd_faces=500, use_cache=False)
    assert any(f"pre-simplified {len(tm.faces)} faces" in r.getMessage() for r in caplog.records)
    coacd_in = [r.getMessage() for r in caplog.records if r.getMessage().startswith("decomposing ")]
    assert coacd_in and int(coacd_in[0].split()[1]) <= 500
    pts = trimesh.sample.volume_mesh(tm, 2000)
    _, sd = chk.query_batch_points(torch.as_tensor(pts, dtype=torch.float32)[None])
    assert float((sd < 1e-4).float().mean()) > 0.98


# --- item 10: far from the origin --------------------------------------------------------------

def _rot_z(angle, t=(0.0, 0.0, 0.0)):
    c, s = math.cos(angle), math.sin(angle)
    T = torch.eye(4, dtype=torch.float64)
    T[:2, :2] = torch.tensor([[c, -s], [s, c]], dtype=torch.float64)
    T[:3, 3] = torch.tensor(t, dtype=torch.float64)
    return T


def _assert_same_grasps_shifted(near, far, shift):
    """``far`` (poses (K, 4, 4), widths, costs) equals ``near`` translated by ``shift``: centres
    within 0.1 mm (float32 spacing at 1 km is 61 µm), rotations within 1e-6."""
    (ok_n, P_n, W_n, C_n), (ok_f, P_f, W_f, C_f) = near, far
    assert ok_n and ok_f and P_n.shape[0] >= 5
    assert P_f.shape == P_n.shape
    expect_t = P_n[:, :3, 3].double() + torch.tensor(shift, dtype=torch.float64)
    assert float((P_f[:, :3, 3].double() - expect_t).abs().max()) < 1e-4
    assert float((P_f[:, :3, :3] - P_n[:, :3, :3]).abs().max()) < 1e-6
    assert torch.equal(W_f, W_n) and torch.equal(C_f, C_n)


def test_object_pose_1km_away_gives_the_same_grasps_shifted(mug_mesh):
    gen = GraspGenerator(*mug_mesh, cfg=_cfg())
    gen.generate()
    T = _rot_z(0.7, (0.01, 0.02, 0.0))
    shift = (1000.0, -700.0, 2.5)
    T_far = T.clone()
    T_far[:3, 3] += torch.tensor(shift, dtype=torch.float64)
    near = gen.get_valid_grasp_poses(T, DOWN)
    far = gen.get_valid_grasp_poses(T_far, DOWN)
    _assert_same_grasps_shifted(near, far, shift)
    # a float32 pose 1 km away (as most callers pass it) is as good as its digits
    near32 = gen.get_valid_grasp_poses(T.float(), DOWN)
    far32 = gen.get_valid_grasp_poses(T_far.float(), DOWN)
    _assert_same_grasps_shifted(near32, far32, shift)


def _snapped_plate():
    """A 4 mm x 6 cm x 8 cm plate whose vertices are multiples of 2^-14 m, so that it is exactly
    representable in float32 both at the origin and 1000 m along x."""
    plate = trimesh.creation.box([0.004, 0.06, 0.08])
    v = np.asarray(plate.vertices) + [0.0, 0.0, 0.04]  # resting on z = 0
    v = np.round(v * 2**14) / 2**14
    return v, np.asarray(plate.faces, np.int64)


def test_mesh_1km_from_its_origin_gives_the_same_pairs_hulls_and_grasps():
    v, f = _snapped_plate()
    shift = np.array([1000.0, 0.0, 0.0])
    assert np.array_equal((v + shift).astype(np.float32).astype(np.float64) - shift, v)  # exact in float32
    near = GraspGenerator(torch.as_tensor(v, dtype=torch.float32), torch.as_tensor(f), cfg=_cfg())
    far = GraspGenerator(torch.as_tensor(v + shift, dtype=torch.float32), torch.as_tensor(f), cfg=_cfg())
    p_near, p_far = near.generate(), far.generate()
    assert p_near.shape[0] > 100 and p_far.shape == p_near.shape
    assert float((p_far.double() - (p_near.double() + torch.as_tensor(shift))).abs().max()) <= 2**-14
    for (hv_n, hf_n), (hv_f, hf_f) in zip(near.hulls, far.hulls, strict=True):
        assert np.array_equal(hf_f, hf_n) and np.allclose(hv_f - shift, hv_n, rtol=0, atol=1e-9)
    eye = torch.eye(4, dtype=torch.float64)
    _assert_same_grasps_shifted(near.get_valid_grasp_poses(eye, DOWN), far.get_valid_grasp_poses(eye, DOWN), tuple(shift))
    # the 4 mm grasps across the plate are there, closing along x
    ok, pose, width = far.get_grasp_poses(eye, DOWN)
    assert ok and abs(width - 0.004) < 1e-4 and abs(float(pose[0, 3]) - 1000.0) < 1e-3


def test_hull_queries_1km_away_are_exact(box_mesh):
    """Signed distances to hulls 1 km from the origin: to 1 µm, like at the origin."""
    from graspkit import ConvexCollisionChecker

    v, f = box_mesh
    v = torch.round(v.double() * 2**14) / 2**14
    shift = torch.tensor([1000.0, 0.0, 0.0], dtype=torch.float64)
    chk = ConvexCollisionChecker((v + shift).float(), f, max_decomposition_hulls=4)
    pts = torch.tensor([[[0.0249, 0.0, 0.06], [0.0, 0.0, 0.1195], [0.0252, 0.0, 0.06]]], dtype=torch.float64)
    x_max = float(v[:, 0].max())
    z_max = float(v[:, 2].max())
    expect = [0.0249 - x_max, 0.1195 - z_max, 0.0252 - x_max]
    _, sd = chk.query_batch_points(pts + shift)  # float64 points
    assert np.allclose(sd[0].numpy(), expect, atol=1e-6)
    _, sd32 = chk.query_batch_points((pts + shift).float())  # float32 points: their own 61 µm spacing
    assert np.allclose(sd32[0].numpy(), expect, atol=7e-5)


# --- item 10: say why there are no pairs; typed error before generate() --------------------------

def test_single_triangle_warns_that_it_has_no_opposing_surface(caplog):
    v = torch.tensor([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]])
    f = torch.tensor([[0, 1, 2]])
    gen = GraspGenerator(v, f, cfg=_cfg(n_sample=500), use_cache=False)
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        pairs = gen.generate()
    assert pairs.shape == (0, 2, 3)
    msgs = [r.getMessage() for r in caplog.records if "antipodal" in r.getMessage()]
    assert msgs and all("wider than max_length" not in m for m in msgs), msgs
    assert any("no opposing surface" in m and "encloses no volume" in m for m in msgs), msgs
    s = gen.last_stats
    assert s.n_rays == 500 and s.n_outer > 0 and s.n_exit == 0 and s.n_pairs == 0


def test_too_wide_object_warns_with_the_counts(box_mesh, caplog):
    """The 5 x 8 x 12 cm box with max_length 3 cm: every crossing is too wide, and it says so."""
    cfg = GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=1000, seed=0, max_length=0.03))
    gen = GraspGenerator(*box_mesh, cfg=cfg, use_cache=False)
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        assert gen.generate().shape[0] == 0
    s = gen.last_stats
    # rays that start near an edge leave through the adjacent face: short, or outside the cone
    assert s.n_exit > 900 and s.n_too_wide > 0.85 * s.n_exit and s.n_pairs == 0
    msgs = [r.getMessage() for r in caplog.records]
    assert any(f"{s.n_too_wide} are wider than max_length=0.03 m" in m and "wider than the gripper" in m for m in msgs), msgs


def test_grasp_poses_before_generate_raise_a_typed_runtime_error(box_mesh):
    from graspkit.errors import GraspkitError, StateError

    assert issubclass(StateError, RuntimeError) and issubclass(StateError, GraspkitError)
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    for call in (
        lambda: gen.get_grasp_poses(torch.eye(4), DOWN),
        lambda: gen.get_valid_grasp_poses(torch.eye(4), DOWN),
        lambda: gen.candidate_poses(torch.eye(4), DOWN),
        lambda: gen.get_dual_arm_valid_grasp_poses(torch.eye(4), DOWN, [0, 1, 0]),
    ):
        with pytest.raises(StateError, match=r"generate\(\)"):
            call()


def test_bad_coacd_settings_are_refused_before_coacd_runs():
    """CoACD hangs on threshold=-1: the setting is refused with a typed error instead."""
    from graspkit.convex import decompose
    from graspkit.errors import InputError

    box = trimesh.creation.box([0.05, 0.05, 0.05])
    for params, msg in [({"threshold": -1}, "threshold"), ({"threshold": 0.0}, "threshold"),
                        ({"preprocess_mode": "sometimes"}, "preprocess_mode"), ({"no_such": 1}, "unknown")]:
        with pytest.raises(InputError, match=msg):
            decompose(box.vertices, box.faces, 4, params=params, use_cache=False)
