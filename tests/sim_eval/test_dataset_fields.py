"""Dataset fields a user can trust (issue J, item 4): every stored value is what was simulated.

* motions the trial never measured are NaN (h5) / null (JSON), not 0;
* the object's mass, centre of mass and inertia are MuJoCo's (the compiled model), the density
  is the one MuJoCo's mass came from, the mesh's own values stand beside them;
* repeats of a short candidate list are spread over every (pose, direction) group;
* a triangle soup (STL) is welded, so a closed STL is closed.

Real MuJoCo, real meshes (the project's box, trimesh boxes), no mocks; references are analytic
(a box's mass, centre and inertia) or read from the compiled model in the test."""
from __future__ import annotations

import collections
import json
import logging
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from graspkit import load_mesh
from graspkit.mesh import validate_mesh, weld_vertices
from sim_eval import GraspEvaluator, GraspTrialCfg
from sim_eval.dataset import read_object_h5
from sim_eval.dataset.build import MOTION_KEYS, measured_motions, object_physics, repeat_rows

from test_trial import grasp  # grasp frame at a centre, closing along x, approaching along -z

ROOT = Path(__file__).resolve().parents[2]
BOX_OBJ = ROOT / "data" / "objects" / "box.obj"
BOX_SIZE = np.array([0.05, 0.08, 0.12])  # data/objects/box.obj: x, y, z extents, resting on z = 0
RHO = 400.0  # GraspTrialCfg.object_density
GRASPS = 150  # more than the box has candidates with 100 rays and 8 directions: repeats


def _box_reference(size, density=RHO):
    """Analytic mass, volume and principal inertia (about the centre) of a solid box."""
    a, b, c = size
    vol = a * b * c
    m = density * vol
    return m, vol, m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, graspkit_cache_root):
    """One `graspkit dataset` run over data/objects/box.obj and the same box as a binary STL,
    short of candidates (100 rays, 8 directions, 150 grasps): misses, collisions, repeats."""
    from graspkit_cli.main import main

    root = tmp_path_factory.mktemp("fields")
    objs = root / "objs"
    objs.mkdir()
    (objs / "box.obj").write_bytes(BOX_OBJ.read_bytes())
    trimesh.load(str(BOX_OBJ), process=False).export(objs / "box_stl.stl")
    out = root / "ds"
    with pytest.MonkeyPatch.context() as mp:  # module scope: set the session cache here
        mp.setenv("GRASPKIT_CACHE_DIR", str(graspkit_cache_root))
        rc = main(["dataset", str(objs), "--gripper", "parallel_jaw", "--grasps-per-object", str(GRASPS),
                   "--directions", "8", "--n-sample", "100", "--no-collision-set", "--out", str(out), "-q"])
    assert rc == 0
    return out


# --- (a) motions that were not measured -----------------------------------------------------

def test_motions_a_trial_did_not_measure_are_nan(tmp_path):
    """A grasp off to the side misses (closed, never shaken), one inside the box starts in
    collision (never closed), a slick 1 kg box leaves the hand in the lift (the fast trial
    stops there, before the shake): NaN where the trial did not get to measure.  A firm grasp
    keeps every value the trial measured, bit for bit; without a shake in the protocol the
    shaking motions of even a success are NaN."""
    box = load_mesh(BOX_OBJ)
    cfg = GraspTrialCfg.dataset()
    ev = GraspEvaluator(*box, trial_cfg=cfg)
    firm, side, inside = ev.evaluate(np.stack([grasp([0, 0, 0.1]), grasp([0, 0.15, 0.1]), grasp([0, 0, 0.06])]),
                                     [0.05, 0.05, 0.02])
    assert (firm.outcome, side.outcome, inside.outcome) == ("success", "missed", "collision_at_start")
    m = measured_motions(firm, cfg.shake)
    assert m == {k: getattr(firm, k) for k in MOTION_KEYS} and all(math.isfinite(v) for v in m.values())
    assert m["motion_shaking_linear"] > 0 and m["motion_closing_linear"] > 0
    m = measured_motions(side, cfg.shake)
    assert math.isnan(m["motion_shaking_linear"]) and math.isnan(m["motion_shaking_angular"])
    assert m["motion_closing_linear"] == side.motion_closing_linear < 0.001  # closed on nothing
    assert all(math.isnan(v) for v in measured_motions(inside, cfg.shake).values())  # never closed
    slick = GraspTrialCfg.dataset(friction=0.02, object_mass=1.0)
    dropped = GraspEvaluator(*box, trial_cfg=slick).evaluate(grasp([0, 0, 0.1])[None], [0.05])[0]
    assert dropped.outcome == "dropped"
    m = measured_motions(dropped, slick.shake)
    assert math.isnan(m["motion_shaking_linear"]) and math.isfinite(m["motion_closing_linear"])
    calm = GraspEvaluator(*box, trial_cfg=GraspTrialCfg()).evaluate(grasp([0, 0, 0.1])[None], [0.05])[0]
    assert calm.success and math.isnan(measured_motions(calm, False)["motion_shaking_linear"])


def test_dataset_files_hold_nan_and_null_where_nothing_was_measured(dataset):
    d = read_object_h5(dataset / "box.h5")
    outcome = d["graspkit/outcome"]
    q = "grasps/qualities/flex/object_motion_during_"
    closing, shaking = d[q + "closing_linear"], d[q + "shaking_linear"]
    held = outcome == "success"
    never = np.isin(outcome, ["missed", "collision_at_start", "unstable"])  # never shaken
    assert held.any() and "collision_at_start" in outcome and "missed" in outcome
    assert np.all(np.isfinite(shaking[held]) & (shaking[held] > 0))
    assert np.all(np.isnan(shaking[never])) and np.all(np.isnan(d[q + "shaking_angular"][never]))
    start = outcome == "collision_at_start"
    assert np.all(np.isnan(closing[start])) and np.all(np.isnan(d[q + "closing_angular"][start]))
    assert np.all(np.isfinite(closing[~start]))
    g = json.loads((dataset / "box.json").read_text())["grasps"]  # JSON has no NaN: null
    for key in ("closing_linear", "closing_angular", "shaking_linear", "shaking_angular"):
        stored = d[q + key]
        assert [None if not np.isfinite(x) else float(x) for x in stored] == g["object_motion_during_" + key]
    assert g["robustness"] == [None] * len(outcome)  # no robustness runs: null, not NaN


# --- (b) mass properties as MuJoCo used them ------------------------------------------------

def _model_body(ev):
    """(mass, com, full inertia tensor) of the object body, read from the compiled model."""
    m, b = ev.model, ev.index.object_body
    w, x, y, z = m.body_iquat[b]
    R = Rotation.from_quat([x, y, z, w]).as_matrix()
    # the body frame sits at the mesh's middle (GraspEvaluator.body_in_mesh): its COM in the mesh frame
    return float(m.body_mass[b]), np.array(m.body_ipos[b]) + ev.body_in_mesh, R @ np.diag(m.body_inertia[b]) @ R.T


def test_dataset_object_physics_are_the_compiled_models(dataset):
    """The box's hulls are the box itself: h5 mass, centre and inertia equal the compiled
    model's body (read here) and the analytic box to 1e-6 relative (the mesh's float32 corners);
    density x volume = mass; the closed mesh's own values at the same density agree."""
    d = read_object_h5(dataset / "box.h5")
    ev = GraspEvaluator(*load_mesh(BOX_OBJ), gripper="parallel_jaw", trial_cfg=GraspTrialCfg.dataset())
    mass, com, inertia = _model_body(ev)
    assert d["object/mass"] == pytest.approx(mass, rel=1e-12)
    np.testing.assert_allclose(d["object/com"], com, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["object/inertia"], inertia, rtol=0, atol=1e-12 * np.abs(inertia).max())
    m_ref, vol_ref, principal = _box_reference(BOX_SIZE)
    assert d["object/mass"] == pytest.approx(m_ref, rel=1e-6)
    np.testing.assert_allclose(d["object/com"], [0.0, 0.0, BOX_SIZE[2] / 2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(d["object/inertia"], np.diag(principal), rtol=0, atol=1e-6 * principal.max())
    assert d["object/density"] == RHO
    assert d["object/volume"] == pytest.approx(vol_ref, rel=1e-6)
    assert d["object/density"] * d["object/volume"] == pytest.approx(d["object/mass"], rel=1e-12)
    assert d["object/mesh_volume"] == pytest.approx(vol_ref, rel=1e-6)
    np.testing.assert_allclose(d["object/mesh_com"], [0.0, 0.0, BOX_SIZE[2] / 2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(d["object/mesh_inertia"], np.diag(principal), rtol=0, atol=1e-6 * principal.max())
    phys = d["record"]["physics"]
    assert phys["mass"] == d["object/mass"] and phys["mass_from"] == "density"


def _turned_box(size, R, shift):
    b = trimesh.creation.box(extents=size)
    return np.asarray(b.vertices) @ R.T + shift, np.asarray(b.faces)


def test_physics_of_a_turned_box_with_larger_hulls_open_or_with_a_set_mass():
    """A box turned in its mesh frame: the full inertia tensor R diag(I) R^T, not the principal
    moments (analytic, 1e-6); with hulls larger than the mesh, the hulls' mass properties at the
    configured density and the mesh's own beside them; an open copy of its surface (one face gone) simulated with the box
    as its hull has the same mass properties and NaN/None mesh values; with the trial's mass
    set, the density is that mass over the hulls' volume."""
    R0 = Rotation.from_euler("zx", [30, 20], degrees=True).as_matrix()
    shift = np.array([0.01, -0.02, 0.2])
    V, F = _turned_box(BOX_SIZE, R0, shift)
    m_ref, vol_ref, principal = _box_reference(BOX_SIZE)
    I_ref = R0 @ np.diag(principal) @ R0.T
    assert np.abs(I_ref - np.diag(np.diag(I_ref))).max() > 0.1 * principal.max()  # really off-diagonal
    ev = GraspEvaluator(V, F, gripper="parallel_jaw", trial_cfg=GraspTrialCfg.dataset())
    p = object_physics(V, F, ev)
    mass, com, inertia = _model_body(ev)
    assert p["mass"] == mass and p["mass"] == pytest.approx(m_ref, rel=1e-6)
    np.testing.assert_allclose(p["com"], com, rtol=0, atol=1e-15)
    np.testing.assert_allclose(p["com"], shift, rtol=0, atol=1e-6)
    np.testing.assert_allclose(p["inertia"], inertia, rtol=0, atol=1e-15)
    np.testing.assert_allclose(p["inertia"], I_ref, rtol=0, atol=1e-6 * principal.max())
    np.testing.assert_allclose(p["mesh_inertia"], I_ref, rtol=0, atol=1e-6 * principal.max())
    np.testing.assert_allclose(p["mesh_com"], shift, rtol=0, atol=1e-6)

    # hulls larger than the mesh (the box 1 cm longer on one side): MuJoCo's mass, centre and
    # inertia are the hulls', the density the configured one; the mesh's own values beside them
    big, off = BOX_SIZE + [0.01, 0.0, 0.0], R0 @ [0.005, 0.0, 0.0]
    Vh, Fh = _turned_box(big, R0, shift + off)
    ev_big = GraspEvaluator(V, F, gripper="parallel_jaw", trial_cfg=GraspTrialCfg.dataset(), hulls=[(Vh, Fh)])
    r = object_physics(V, F, ev_big)
    m_big, vol_big, principal_big = _box_reference(big)
    assert r["density"] == RHO and r["volume"] == pytest.approx(vol_big, rel=1e-6)
    assert r["mass"] == _model_body(ev_big)[0] and r["mass"] == pytest.approx(m_big, rel=1e-6)
    np.testing.assert_allclose(r["com"], shift + off, rtol=0, atol=1e-6)
    np.testing.assert_allclose(r["inertia"], R0 @ np.diag(principal_big) @ R0.T, rtol=0, atol=1e-6 * principal_big.max())
    assert r["mesh_volume"] == pytest.approx(vol_ref, rel=1e-6)
    np.testing.assert_allclose(r["mesh_com"], shift, rtol=0, atol=1e-6)
    np.testing.assert_allclose(r["mesh_inertia"], I_ref, rtol=0, atol=1e-6 * principal.max())

    open_faces = F[1:]  # one triangle gone: a surface with a hole, no volume of its own
    hull = [(np.asarray(V, np.float64), np.asarray(F, np.int64))]
    ev_open = GraspEvaluator(V, open_faces, gripper="parallel_jaw", trial_cfg=GraspTrialCfg.dataset(object_mass=0.5),
                             hulls=hull)
    q = object_physics(V, open_faces, ev_open)
    assert q["mesh_volume"] is None and q["mesh_com"] is None and q["mesh_inertia"] is None
    assert q["mass"] == pytest.approx(0.5, rel=1e-12) and q["mass_from"] == "mass"
    assert q["volume"] == pytest.approx(vol_ref, rel=1e-6)
    assert q["density"] == pytest.approx(0.5 / vol_ref, rel=1e-6)
    assert q["density"] * q["volume"] == pytest.approx(q["mass"], rel=1e-12)
    np.testing.assert_allclose(q["inertia"], I_ref * 0.5 / m_ref, rtol=0, atol=1e-6 * principal.max() * 0.5 / m_ref)
    np.testing.assert_allclose(q["com"], shift, rtol=0, atol=1e-6)


# --- (c) repeats spread over the groups -----------------------------------------------------

def test_repeats_of_a_short_candidate_list_cover_every_direction_equally(dataset):
    """The box with 100 rays has fewer candidates than the 150 asked: the repeats are shared
    between all directions that have candidates, equally (within 1), and inside a direction
    every candidate is used about as often as the others (within 1)."""
    d = read_object_h5(dataset / "box.h5")
    rec = d["record"]
    n_first = rec["distinct_candidates"]
    dirs = d["graspkit/direction_index"]
    assert rec["grasps"] == GRASPS and n_first < GRASPS
    first, again = collections.Counter(dirs[:n_first].tolist()), collections.Counter(dirs[n_first:].tolist())
    assert len(first) >= 2 and GRASPS - n_first >= len(first)  # several groups, each owed a repeat
    assert set(again) == set(first)
    assert max(again.values()) - min(again.values()) <= 1
    # the candidate behind each grasp: the first uses are all distinct; repeats cycle inside a direction
    frames = d["graspkit/grasp_frames"]
    depth, lateral = d["graspkit/depth_offset"], d["graspkit/lateral_offset"]
    base = frames.copy()  # undo the move back along z and the slide along y
    base[:, :3, 3] += depth[:, None] * frames[:, :3, 2] - lateral[:, None] * frames[:, :3, 1]
    key = [tuple(np.round(b[:3, :].ravel(), 7)) for b in base]
    ids = {k: i for i, k in enumerate(key[:n_first])}
    assert len(ids) == n_first
    uses = collections.Counter(ids[k] for k in key)  # every repeat is one of the first uses
    for direction in first:
        counts = [uses[i] for i in range(n_first) if dirs[i] == direction]
        assert max(counts) - min(counts) <= 1, direction


def test_repeat_rows_round_robin_over_groups():
    pick = np.arange(10)
    groups = np.array([0] * 7 + [1] * 2 + [2])
    rows = repeat_rows(pick, 31, groups, seed=5)
    per_group = np.bincount(groups[rows], minlength=3)
    assert per_group.max() - per_group.min() <= 1 and per_group.sum() == 31
    for g in range(3):
        used = np.bincount(rows[groups[rows] == g], minlength=10)[groups == g]
        assert used.max() - used.min() <= 1
    np.testing.assert_array_equal(rows, repeat_rows(pick, 31, groups, seed=5))  # seeded
    assert sorted(repeat_rows(pick, 10, None, seed=1).tolist()) == pick.tolist()  # one group: each once
    assert len(repeat_rows(pick, 0, groups)) == 0


# --- (d) STL: a triangle soup welded ---------------------------------------------------------

def test_a_closed_stl_loads_closed(tmp_path, caplog):
    obj = trimesh.load(str(BOX_OBJ), process=False)
    stl = tmp_path / "box.stl"
    obj.export(stl)
    raw = trimesh.load(str(stl), process=False)
    assert len(raw.vertices) == 36 and not raw.is_watertight  # what trimesh reads: a soup
    with caplog.at_level(logging.WARNING, logger="graspkit.mesh"):
        v, f = load_mesh(stl)
        validate_mesh(np.asarray(raw.vertices), np.asarray(raw.faces), name="soup")  # arrays from elsewhere too
    assert "not watertight" not in caplog.text
    vo, fo = load_mesh(BOX_OBJ)
    assert v.shape == vo.shape == (8, 3) and f.shape == fo.shape
    m = trimesh.Trimesh(v.double().numpy(), f.numpy(), process=False)
    mo = trimesh.Trimesh(vo.double().numpy(), fo.numpy(), process=False)
    assert m.is_watertight and m.is_winding_consistent
    assert abs(m.volume - mo.volume) <= 1e-12 and m.volume == pytest.approx(np.prod(BOX_SIZE), rel=1e-6)
    # no repeated vertex: nothing changes; distinct vertices 1e-15 apart stay distinct
    V, F = np.asarray(obj.vertices), np.asarray(obj.faces)
    W, G = weld_vertices(V, F)
    np.testing.assert_array_equal(W, V)
    np.testing.assert_array_equal(G, F)
    near = np.array([[0.0, 0.0, 0.0], [1e-15, 0.0, 0.0], [-0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    W, G = weld_vertices(near, np.array([[0, 1, 3], [2, 3, 1]]))
    assert len(W) == 3 and G.tolist() == [[0, 1, 2], [0, 2, 1]]


def test_a_dataset_of_the_stl_has_the_objs_volume(dataset):
    obj, stl = read_object_h5(dataset / "box.h5"), read_object_h5(dataset / "box_stl.h5")
    assert np.isfinite(stl["object/mesh_volume"])
    assert stl["object/mesh_volume"] == pytest.approx(obj["object/mesh_volume"], rel=1e-12)
    assert stl["object/volume"] == pytest.approx(obj["object/volume"], rel=1e-12)
    assert stl["object/mass"] == pytest.approx(obj["object/mass"], rel=1e-12)
    np.testing.assert_allclose(stl["object/mesh_inertia"], obj["object/mesh_inertia"], rtol=1e-12, atol=0)
    assert stl["record"]["pieces"] == obj["record"]["pieces"] == 1
