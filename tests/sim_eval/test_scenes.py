"""``graspkit scene``: settled scenes, grasps labelled among neighbours, cameras, Contact-GraspNet files.

References built outside the code under test: the written meshes placed with scene.json's poses
(trimesh) and checked with FCL (penetration) and open3d ray casts (depth, segmentation); the
Contact-GraspNet file read the way its published loader and renderer do (re-implemented here:
``np.load(allow_pickle=False)``, the mesh loaded with trimesh, scaled, its vertex mean subtracted,
then posed by ``obj_transforms``).
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pybullet_data
import pytest
import trimesh
from trimesh.collision import CollisionManager

from graspkit.gripper import load_gripper
from graspkit_cli.main import main as cli_main
from sim_eval import GraspEvaluator
from sim_eval.physics.config import GraspTrialCfg
from sim_eval.scene.files import read_scene_grasps
from sim_eval.scene.place import PlacedObject, SceneError, covering_hulls, place_objects, settle, stable_poses
from sim_eval.scene.run import SceneCfg, build_scenes, draw_objects

from benchmarks.scene_reference import camera_checks, cgn_checks, cgn_scene_meshes, load_scene_contacts, penetration, placed_meshes

ROOT = Path(__file__).resolve().parents[2]
PD = Path(pybullet_data.getDataPath())
BOX = ROOT / "data" / "objects" / "box.obj"  # 5 x 8 x 12 cm
BOTTLE = ROOT / "data" / "objects" / "bottle.obj"  # 7 cm across: the Franka takes it standing or lying
INPUTS = [BOX, PD / "duck_vhacd.urdf", PD / "random_urdfs" / "000" / "000.urdf"]  # two the project did not make


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenes")
    cfg = SceneCfg(objects_per_scene=3, cameras=1, grasps_per_object=16, n_directions=12, n_sample=2000, seed=3,
                   point_clouds=True)
    index = build_scenes([str(p) for p in INPUTS], out, scenes=2, cfg=cfg, workers=2, rerun=True, progress=False)
    return out, index, cfg


def test_every_scene_is_made_with_its_files(scenes):
    out, index, cfg = scenes
    assert [s["status"] for s in index["scenes"]] == ["ok", "ok"]
    assert index["totals"]["made"] == 2 and json.loads((out / "scenes.json").read_text())["totals"] == index["totals"]
    for k in range(2):
        d = out / f"scene_{k}"
        assert {p.name for p in d.iterdir()} == {"scene.json", "grasps.h5", "camera_0.npz", "scene.rrd"}
        rec = json.loads((d / "scene.json").read_text())
        assert len(rec["objects"]) == 3 and rec["table_height"] == pytest.approx(0.3)
        assert all((out / o["file"]).is_file() for o in rec["objects"])
    assert not (out / "objects").exists()  # the scheduler's scratch folders are gone
    md = (out / "scenes_summary.md").read_text()
    assert "2 of 2 scenes made" in md and md.count("\n| ") == 3  # header + one row per scene
    import matplotlib.image

    assert matplotlib.image.imread(out / "scenes_summary.png").shape[1] > 1000  # three panels


def test_settled_objects_rest_on_the_table_without_sinking(scenes):
    out, _, cfg = scenes
    for k in range(2):
        rec = json.loads((out / f"scene_{k}" / "scene.json").read_text())
        meshes = placed_meshes(out, rec)
        pen = penetration(meshes, rec["table_height"])
        assert pen["table"] <= 0.002 and pen["pair"] <= 0.002 and pen["float"] <= 0.002, pen  # resting, not sunk
        for m in meshes:
            centre = m.bounds.mean(axis=0)
            assert abs(centre[0]) < rec["table_size"][0] / 2 and abs(centre[1]) < rec["table_size"][1] / 2


def test_grasps_have_positives_negatives_and_contacts_on_their_object(scenes):
    out, _, cfg = scenes
    grip = load_gripper("franka_hand")
    for k in range(2):
        rec = json.loads((out / f"scene_{k}" / "scene.json").read_text())
        g = read_scene_grasps(out / f"scene_{k}" / "grasps.h5")
        n = len(g["transforms"])
        assert n == rec["grasps"] == sum(o["grasps"] for o in rec["objects"])
        assert set(np.unique(g["object_index"])) <= {0, 1, 2}
        held = g["object_in_gripper"].astype(bool)
        assert held.any() and (~held).any(), "positives and negatives"
        assert np.isfinite(g["neighbour_motion"]).all() and (g["neighbour_motion"] >= 0).all()
        # transforms are the Franka's file frame of each grasp frame (declared frame, same world)
        ref = grip.file_transforms(g["grasp_frames"], g["open_length"])
        assert np.abs(ref - g["transforms"]).max() < 1e-9
        meshes = placed_meshes(out, rec)
        found = np.isfinite(g["contact_points"]).all(axis=(1, 2))
        assert found[held].mean() >= 0.9 and found.sum() >= rec["contact_graspnet_grasps"] == (held & found).sum()
        for i, m in enumerate(meshes):
            sel = held & found & (g["object_index"] == i)
            if not sel.any():
                continue
            pts = g["contact_points"][sel].reshape(-1, 3)
            _, dist, _ = trimesh.proximity.closest_point(m, pts)
            assert np.median(dist) < 1e-4 and dist.max() < 1e-3, (i, dist.max())


def test_contact_graspnet_reads_our_scenes(scenes):
    out, _, _ = scenes
    loaded = load_scene_contacts(out)
    assert len(loaded) == 2
    for k, c in enumerate(loaded):
        assert c["obj_paths"].dtype.kind == "U" and c["obj_transforms"].shape == (3, 4, 4)
        rec = json.loads((out / f"scene_{k}" / "scene.json").read_text())
        g = read_scene_grasps(out / f"scene_{k}" / "grasps.h5")
        assert len(c["grasp_transforms"]) == rec["contact_graspnet_grasps"] >= 1
        assert rec["contact_graspnet_grasps"] >= 0.9 * int(g["object_in_gripper"].sum())
        # its renderer's meshes are ours, placed (our table top is at 0.3 too)
        for m, ours in zip(cgn_scene_meshes(out, c), placed_meshes(out, rec)):
            assert np.abs(np.sort(m.vertices, axis=0) - np.sort(ours.vertices, axis=0)).max() < 1e-6
        chk = cgn_checks(out, c)
        assert chk["contact_distance_max"] < 1e-3 and chk["baseline_angle_max_deg"] < 0.5 and chk["base_error_max"] < 1e-6
        assert all(abs(z) < 0.002 for z in chk["lowest_above_table"])  # resting on its table top at z = 0.3
        R = c["grasp_transforms"][:, :3, :3]
        assert np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max() < 1e-9 and (np.linalg.det(R) > 0).all()


def test_depth_lands_on_the_meshes_and_segmentation_names_them(scenes):
    out, _, _ = scenes
    for k in range(2):
        rec = json.loads((out / f"scene_{k}" / "scene.json").read_text())
        cam = np.load(out / f"scene_{k}" / "camera_0.npz", allow_pickle=False)
        assert cam["rgb"].shape == cam["depth"].shape + (3,) and cam["rgb"].dtype == np.uint8
        chk = camera_checks(out, rec, 0)
        assert chk["object_pixels"] > 500
        # the partial point cloud: one world point per pixel with a depth, with that pixel's object
        v, u = np.nonzero(cam["depth"] > 0)
        assert cam["points"].shape == (len(v), 3) and np.array_equal(cam["points_object"], cam["segmentation"][v, u])
        z_cam = (cam["points"].astype(np.float64) - cam["camera_pose"][:3, 3]) @ cam["camera_pose"][:3, :3]
        assert np.abs(z_cam[:, 2] - cam["depth"][v, u]).max() < 1e-5  # along the optical axis
        for i, m in enumerate(placed_meshes(out, rec)):
            pts = cam["points"][cam["points_object"] == i]
            if len(pts):
                _, dist, _ = trimesh.proximity.closest_point(m, pts[:: max(1, len(pts) // 300)])
                assert np.median(dist) < 1e-3
        assert chk["depth_median"] <= 0.001 and chk["depth_p95"] <= 0.003 and chk["table_median"] <= 0.001, chk
        assert chk["segmentation"] >= 0.95 and chk["objects_seen"] == chk["objects_visible"], chk


def test_resume_skips_made_scenes_and_redoes_a_damaged_one(scenes, caplog):
    out, index, cfg = scenes
    caplog.set_level(logging.WARNING, logger="sim_eval.scene.run")  # whatever level an earlier CLI test left on the root
    (out / "scene_contacts" / "scene_7.npz").write_bytes(b"an earlier run's")
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "scenes.json"}
    (out / "scene_contacts" / "scene_1.npz").write_bytes(b"broken")
    again = build_scenes([str(p) for p in INPUTS], out, scenes=2, cfg=cfg, workers=1, resume=True, rerun=True, progress=False)
    assert again["totals"]["made"] == 2
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "scenes.json"}
    changed = {p.relative_to(out).as_posix() for p in before if after.get(p) != before[p]}
    assert not any(c.startswith("scene_0/") for c in changed) and "scene_contacts/scene_0.npz" not in changed
    assert "scene_1/scene.json" in changed and "scene_contacts/scene_1.npz" in changed
    assert "1 scene file(s) of an earlier run past these 2 scenes (scene_7.npz)" in caplog.text
    (out / "scene_contacts" / "scene_7.npz").unlink()
    assert len(load_scene_contacts(out)) == 2
    g0 = read_scene_grasps(out / "scene_1" / "grasps.h5")
    assert g0["record"]["key"] == json.loads((out / "scene_1" / "scene.json").read_text())["key"]


def test_scene_rrd_holds_the_scene(scenes):
    from rerun.chunk import RrdReader

    out, _, _ = scenes
    store = RrdReader(out / "scene_0" / "scene.rrd").stream().collect()
    names = {str(e) for e in store.schema().entity_paths()} if hasattr(store.schema(), "entity_paths") else None
    table = store.reader(None, contents="/world/**").to_arrow_table()
    cols = " ".join(table.column_names)
    for part in ("/world/table", "/world/objects/0", "/world/cameras/0/depth", "/world/cameras/0/segmentation",
                 "/world/grasps/"):
        assert part in cols, (part, names)


def test_neighbours_are_obstacles_and_their_motion_is_measured():
    """A neighbour box resting on top of the target rides up with it when the target is lifted;
    one far away does not move; one where the hand comes down makes the approach collide."""
    v, f = trimesh.load(BOX, force="mesh").vertices, trimesh.load(BOX, force="mesh").faces
    small = trimesh.creation.box(extents=[0.03, 0.03, 0.02])
    hull = [(np.asarray(small.vertices), np.asarray(small.faces))]
    grip = load_gripper("franka_hand")
    cfg = GraspTrialCfg.dataset(support="floor")
    G = np.eye(4)
    G[:3, 0], G[:3, 1], G[:3, 2] = [1, 0, 0], [0, -1, 0], [0, 0, -1]
    G[:3, 3] = [0, 0, 0.09]  # across the box's 5 cm x faces, from above, 3 cm below its top
    Tz = np.eye(4)

    def at(x, y, z):
        T = Tz.copy()
        T[:3, 3] = [x, y, z]
        return T

    on_top = GraspEvaluator(v, f, grip, trial_cfg=cfg, neighbours=[(hull, at(0, 0.0, 0.13))])
    r = on_top.evaluate(G[None], [0.05])[0]
    assert r.outcome == "collision_at_start"  # the hand comes down through it
    side = G.copy()
    side[:3, 0], side[:3, 1], side[:3, 2] = [1, 0, 0], [0, 0, 1], [0, -1, 0]  # from the side, along -y
    side[:3, 3] = [0, 0.025, 0.06]  # the pads 1.5 cm inside the +y face
    riding = GraspEvaluator(v, f, grip, trial_cfg=cfg, neighbours=[(hull, at(0, 0.0, 0.13))])
    far = GraspEvaluator(v, f, grip, trial_cfg=cfg, neighbours=[(hull, at(0.3, 0.2, 0.01))])
    r_ride, r_far = riding.evaluate(side[None], [0.05])[0], far.evaluate(side[None], [0.05])[0]
    assert r_ride.success and r_far.success
    assert r_ride.neighbour_motion > 0.05  # carried up by the lift (0.1 m), or knocked off on the way
    assert r_far.neighbour_motion < 1e-4
    alone = GraspEvaluator(v, f, grip, trial_cfg=cfg).evaluate(side[None], [0.05])[0]
    assert "neighbour_motion" not in alone.to_dict()
    # a neighbour nothing touches sleeps through the trial (MuJoCo's sleeping): the target's trial is the one without it
    assert abs(r_far.lift_height - alone.lift_height) < 1e-6 and abs(r_far.drift_position - alone.drift_position) < 1e-6


def test_covering_hulls_hold_every_mesh_vertex():
    from graspkit.convex import ConvexCollisionChecker, hull_planes

    m = trimesh.load(ROOT / "data" / "objects" / "bottle.obj", force="mesh")
    V, F = np.asarray(m.vertices, np.float64), np.asarray(m.faces)
    hulls = ConvexCollisionChecker(V, F, 8).hulls
    grown = covering_hulls(V, [(np.asarray(a, np.float64), np.asarray(b)) for a, b in hulls])

    def worst_outside(hs):
        out = np.full(len(V), np.inf)
        for hv, hf in hs:
            n, d = hull_planes(np.asarray(hv, np.float64), np.asarray(hf))
            out = np.minimum(out, (V @ n.T - d).max(axis=1))
        return out.max()

    assert worst_outside([(np.asarray(a, np.float64), np.asarray(b)) for a, b in hulls]) > 5e-4  # CoACD cuts corners
    assert worst_outside(grown) < 1e-6
    assert all(len(hv) <= 64 for hv, _ in grown)


def test_placement_refuses_what_does_not_fit():
    m = trimesh.load(BOX, force="mesh")
    V, F = np.asarray(m.vertices, np.float64), np.asarray(m.faces)
    rng = np.random.default_rng(0)
    with pytest.raises(SceneError, match="does not fit on the 0.1 x 0.1 m table"):
        place_objects([(V, F)], ["box"], (0.1, 0.1), rng)
    with pytest.raises(SceneError, match="no room .* for object 'box'.*fewer --objects-per-scene"):
        place_objects([(V, F)] * 12, ["box"] * 12, (0.3, 0.3), rng, tries=50)
    P = place_objects([(V, F)] * 4, ["box"] * 4, (0.6, 0.5), np.random.default_rng(1))
    cm = CollisionManager()
    for i, T in enumerate(P):
        cm.add_object(str(i), m, transform=T)
    assert cm.min_distance_internal() >= 0.01 - 1e-6  # the clearance
    T, p = stable_poses(V, F)
    assert p.sum() == pytest.approx(1.0) and len(T) >= 3


def test_a_scene_that_does_not_settle_in_time_is_an_error():
    m = trimesh.load(BOX, force="mesh")
    V, F = np.asarray(m.vertices, np.float64), np.asarray(m.faces)
    T = np.eye(4)
    T[:3, :3] = trimesh.transformations.rotation_matrix(0.6, [1, 0, 0])[:3, :3]  # tipped over: it falls
    T[2, 3] = 0.08
    ob = PlacedObject(0, "box", V, F, [(V, F)], T)
    with pytest.raises(SceneError, match="did not settle within 0.05 s: object 'box'"):
        settle([ob], (0.6, 0.5), GraspTrialCfg(), max_time=0.05)


def test_a_failed_scene_is_recorded_and_the_others_written(tmp_path):
    big = tmp_path / "big.obj"
    trimesh.load(BOX, force="mesh").apply_scale(8.0).export(big)  # 0.4 x 0.64 x 0.96 m
    # a seed that puts each input alone in some scene (the draw is the run's own, seeded per scene)
    seed = next(s for s in range(50) if len({int(draw_objects(2, 1, np.random.default_rng([s, k]))[0]) for k in range(4)}) == 2)
    picks = [int(draw_objects(2, 1, np.random.default_rng([seed, k]))[0]) for k in range(4)]
    rc = cli_main(["scene", str(BOTTLE), str(big), "--scenes", "4", "--objects-per-scene", "1", "--cameras", "0",
                   "--grasps-per-object", "4", "--seed", str(seed), "--out", str(tmp_path / "out"), "-q"])
    assert rc == 1
    index = json.loads((tmp_path / "out" / "scenes.json").read_text())
    for k, i in enumerate(picks):
        s = index["scenes"][k]
        if i == 1:
            assert s["status"] == "error" and "does not fit on the 0.8 x 0.6 m table" in s["error"]["message"]
            assert not (tmp_path / "out" / "scene_contacts" / f"scene_{k}.npz").exists()
        else:
            assert s["status"] == "ok" and (tmp_path / "out" / "scene_contacts" / f"scene_{k}.npz").is_file()


def test_cli_refuses_bad_arguments(tmp_path):
    assert cli_main(["scene", str(BOX), "--scenes", "0", "--out", str(tmp_path / "o")]) == 2
    assert cli_main(["scene", str(tmp_path / "missing.obj"), "--out", str(tmp_path / "o")]) == 2
    assert cli_main(["scene", str(BOX), "--table-size", "0.5", "-1", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
