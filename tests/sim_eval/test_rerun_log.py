"""The per-object Rerun recording, read back from the .rrd with Rerun's own dataframe API
(``rerun.chunk.RrdReader(...).stream().collect().reader(index, contents=...)``, DataFusion).

The references are the trial's own recorded arrays (MuJoCo's state) and facts independent of
the logger: the gripper's rated finger force, the box's faces, the jaw opening.
"""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader
from scipy.spatial.transform import Rotation

from graspkit.errors import InputError
from graspkit.gripper import load_gripper
from graspkit_cli.main import main as cli_main
from sim_eval import GraspEvaluator
from sim_eval.batch.pipeline import ObjectJob, run_object
from sim_eval.records.rerun_log import log_object_run

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"  # 5 x 8 x 12 cm, centred in x/y, on z = 0


def read(path: Path):
    return RrdReader(path).stream().collect()


def rows(store, index: str | None, entity: str, component: str, **kw) -> tuple[np.ndarray, list]:
    """``(index values (ns or sequence), component values per row)`` of one entity."""
    t = store.reader(index, contents=entity, **kw).to_arrow_table()
    idx = np.zeros(t.num_rows, np.int64) if index is None else t.column(index).cast(pa.int64()).to_numpy()
    return idx, t.column(f"{entity}:{component}").to_pylist()


def grasp(centre, x=(1, 0, 0), z=(0, 0, -1)):
    x, z = np.asarray(x, float), np.asarray(z, float)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, centre
    return T


@pytest.fixture(scope="module")
def box_run():
    """The box with the parallel jaw (its visual meshes are its collision boxes): the top 3 grasps
    of the pipeline, then a grasp across the box's x faces (success), one beside the box (missed)
    and one inside it (collision_at_start)."""
    record, arrays, extras = run_object(ObjectJob(str(BOX), gripper="parallel_jaw", top_k=3, n_sample=4000, record=True))
    ev = GraspEvaluator(extras["vertices"], extras["triangles"], gripper="parallel_jaw", hulls=extras["hulls"])
    extra = [(grasp([0, 0, 0.1]), 0.05), (grasp([0, 0.15, 0.1]), 0.05), (grasp([0, 0, 0.06]), 0.02)]
    for P, w in extra:
        r = ev.evaluate(P[None], [w], record=True)[0]
        record["trials"].append({"rank": len(record["trials"]), "cost": 1.0, "open_length": w, "pose": P.tolist(),
                                 **r.to_dict()})
        extras["results"].append(r)
    assert [t["outcome"] for t in record["trials"]][3:] == ["success", "missed", "collision_at_start"]
    assert record["trials"][0]["outcome"] == "success"
    return record, extras


@pytest.fixture(scope="module")
def box_rrd(box_run, tmp_path_factory):
    record, extras = box_run
    path = log_object_run(tmp_path_factory.mktemp("rrd") / "box.rrd", record, extras)
    return path, read(path)


def trial_times(store, k: int) -> tuple[int, int]:
    """First and last sim_time (ns) of trial k, from the recording's own trial index."""
    t = store.reader("sim_time", contents="/world/sim/object").to_arrow_table()
    st = t.column("sim_time").cast(pa.int64()).to_numpy()
    sel = st[t.column("trial").to_numpy(zero_copy_only=False) == k]
    return int(sel.min()), int(sel.max())


def test_file_verifies_and_nothing_moving_is_static(box_rrd, rerun_bin):
    path, store = box_rrd
    verify = subprocess.run([str(rerun_bin), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr
    assert RrdReader(path).blueprints(), "no default blueprint in the file"
    static: dict[str, set] = {}
    temporal: dict[str, set] = {}
    for line in store.summary().splitlines():
        entity, rest = line.split(" rows=")
        cols = set(eval(rest.split("cols=")[1]))  # noqa: S307 - the summary's own list literal
        timelines = set(eval(rest.split("timelines=")[1].split(" cols=")[0]))  # noqa: S307
        assert timelines <= {"sim_time", "trial"}, (entity, timelines)  # no wall-clock timeline without motion
        (static if "static=True" in rest else temporal).setdefault(entity, set()).update(c for c in cols if ":" in c)
    # static data shadows temporal data of the same component: never both on one entity
    for entity in static.keys() & temporal.keys():
        assert not static[entity] & temporal[entity], f"{entity}: {static[entity] & temporal[entity]} static and temporal"
    for entity in ("/world/sim/object", "/world/sim/flange", "/world/sim/flange/box_model", "/world/sim/contacts",
                   "/world/sim/hand/left_finger", "/world/sim/hand/right_finger", "/world/sim/hand/palm"):
        assert entity in temporal and entity not in static, entity
    for entity in ("/world/object/mesh", "/world/sim/object/mesh", "/world/sim/hand/left_finger/part_0",
                   "/world/grasps/by_outcome/000", "/world/grasps/by_outcome/004", "/world/grasps/by_rank/002"):
        assert entity in static and entity not in temporal, entity


def test_finger_boxes_close_with_the_simulated_fingers(box_run, box_rrd):
    record, extras = box_run
    _, store = box_rrd
    cfg = extras["gripper"].collision_cfg()
    t0, t1 = trial_times(store, 0)
    st, centres = rows(store, "sim_time", "/world/sim/flange/box_model", "Boxes3D:centers")
    sel = (st >= t0) & (st <= t1)
    C = np.array([c for c, s in zip(centres, sel) if s])  # (n, 3 boxes, 3), grasp frame
    traj = extras["results"][0].trajectory
    assert len(C) == len(traj["t"])
    gap = C[:, 1, 0] - C[:, 0, 0] - cfg.x_thickness  # inner faces of the two finger boxes
    np.testing.assert_allclose(gap, traj["opening"], atol=1e-6)
    tr = record["trials"][0]
    assert gap[0] == pytest.approx(tr["open_length"] + cfg.open_check_margin, abs=1e-6)  # opened with the margin
    # closed onto the object: the hulls the pads touch lie within a few mm of the mesh the
    # open length was measured on, the pads sink a fraction of a millimetre
    assert abs(gap[-1] - tr["open_length"]) < 0.005
    assert gap[0] - gap[-1] > 0.005 and len(np.unique(np.round(gap, 6))) > 10  # it moves, frame by frame


def test_the_object_rises_in_a_successful_trial_and_not_in_a_missed_one(box_run, box_rrd):
    record, extras = box_run
    _, store = box_rrd
    st, tr = rows(store, "sim_time", "/world/sim/object", "Transform3D:translation")
    z = np.array([v[0][2] for v in tr])
    for k, expect_lift in ((0, True), (4, False)):
        t0, t1 = trial_times(store, k)
        zk = z[(st >= t0) & (st <= t1)]
        assert zk[0] == pytest.approx(extras["object_pose"][2, 3], abs=1e-6)  # at rest when the trial starts
        if expect_lift:
            assert zk[-1] - zk[0] == pytest.approx(record["trials"][k]["lift_height"], abs=1e-3)
            assert zk[-1] - zk[0] > 0.08
        else:
            assert abs(zk[-1] - zk[0]) < 1e-3
    _, mesh = rows(store, None, "/world/sim/object/mesh", "Mesh3D:vertex_positions")
    np.testing.assert_allclose(np.array(mesh[0]), extras["vertices"], atol=1e-6)  # in the object frame


def test_each_trial_is_one_selection_on_the_trial_timeline(box_run, box_rrd):
    record, extras = box_run
    _, store = box_rrd
    K = len(record["trials"])
    idx, flange = rows(store, "trial", "/world/sim/flange", "Transform3D:translation")
    assert list(idx) == list(range(K))
    _, info = rows(store, "trial", "/trial_info", "TextDocument:text")
    _, target = rows(store, "trial", "/world/sim/target", "Boxes3D:labels")
    _, contacts = rows(store, "trial", "/world/sim/contacts", "Points3D:positions")
    for k, tr in enumerate(record["trials"]):
        traj = extras["results"][k].trajectory
        np.testing.assert_allclose(flange[k][0], traj["gripper"][-1, :3], atol=1e-6)  # trial k's final state
        assert f"trial {k}: rank {tr['rank']}, **{tr['outcome']}**" in info[k][0]
        assert target[k][0] == f"trial {k}: #{tr['rank']} {tr['outcome']}"
        n_last = traj["contact_count"][-1]
        np.testing.assert_allclose(np.array(contacts[k]).reshape(-1, 3), traj["contact_pos"][len(traj["contact_pos"]) - n_last:],
                                   atol=1e-6)
    # the collision at start has only its approach, and shows where the fingers went into the box
    assert record["trials"][5]["outcome"] == "collision_at_start" and len(contacts[5]) > 0
    # one entity per tried grasp, at its pose
    cfg = extras["gripper"].collision_cfg()
    for k, tr in enumerate(record["trials"]):
        _, c = rows(store, None, f"/world/grasps/by_outcome/{k:03d}", "Boxes3D:centers")
        P = np.asarray(tr["pose"])
        w = tr["open_length"] + cfg.open_check_margin
        right = P[:3, :3] @ [w / 2 + cfg.x_thickness / 2, 0, 0] + P[:3, 3]
        np.testing.assert_allclose(c[0][1], right, atol=1e-6)


def link_pose(store, entity: str, t0: int, t1: int) -> np.ndarray:
    """World poses ``(n, 4, 4)`` of a hand link between two sim times."""
    st, tr = rows(store, "sim_time", entity, "Transform3D:translation")
    _, q = rows(store, "sim_time", entity, "Transform3D:quaternion")
    sel = (st >= t0) & (st <= t1)
    T = np.tile(np.eye(4), (int(sel.sum()), 1, 1))
    T[:, :3, 3] = [v[0] for v, s in zip(tr, sel) if s]
    T[:, :3, :3] = Rotation.from_quat([v[0] for v, s in zip(q, sel) if s]).as_matrix()
    return T


def test_the_hand_meshes_move_with_the_fingers_and_touch_where_mujoco_did(box_run, box_rrd):
    record, extras = box_run
    _, store = box_rrd
    for k in (0, 3):
        traj = extras["results"][k].trajectory
        t0, t1 = trial_times(store, k)
        L = link_pose(store, "/world/sim/hand/left_finger", t0, t1)
        R = link_pose(store, "/world/sim/hand/right_finger", t0, t1)
        # each finger joint moves its finger by opening / 2 from the centre (parallel_jaw.urdf)
        np.testing.assert_allclose(np.linalg.norm(L[:, :3, 3] - R[:, :3, 3], axis=1), traj["opening"], atol=1e-6)
    # the left finger's mesh, posed by the recording, carries MuJoCo's finger-0 contacts on its inner face
    _, verts = rows(store, None, "/world/sim/hand/left_finger/part_0", "Mesh3D:vertex_positions")
    V = np.array(verts[0])
    lo, hi = V.min(0), V.max(0)
    np.testing.assert_allclose(hi - lo, [0.01, 0.03, 0.08], atol=1e-6)  # the URDF's finger box
    n_last = traj["contact_count"][-1]
    mine = traj["contact_finger"][-n_last:] == 0
    pts, dist = traj["contact_pos"][-n_last:][mine], traj["contact_dist"][-n_last:][mine]
    assert len(pts) >= 2
    local = (pts - L[-1, :3, 3]) @ L[-1, :3, :3]
    depth = hi[0] - local[:, 0]  # into the finger from its inner face (x = 0)
    assert np.all((depth >= -1e-4) & (depth <= -dist + 1e-4)), (depth, dist)  # within the penetration
    assert np.all((local[:, 1:] > lo[1:] - 1e-4) & (local[:, 1:] < hi[1:] + 1e-4))


def test_contacts_and_normal_forces_per_step(box_run, box_rrd):
    record, extras = box_run
    _, store = box_rrd
    k = 3  # pads parallel to the box's faces: the normal force is the whole finger force
    traj = extras["results"][k].trajectory
    t0, t1 = trial_times(store, k)
    st, pts = rows(store, "sim_time", "/world/sim/contacts", "Points3D:positions")
    sel = (st >= t0) & (st <= t1)
    counts = [len(p) for p, s in zip(pts, sel) if s]
    np.testing.assert_array_equal(counts, traj["contact_count"])
    # the normal force plot: during the hold both fingers squeeze with the rated force, 60 N each
    st_f, force = rows(store, "sim_time", f"/plots/normal_force/trial_{k:03d}", "Scalars:scalars")
    force = np.array([f[0] for f in force])
    hold = traj["phase"] == 3
    assert force.shape == (len(traj["t"]),)
    rated = load_gripper("parallel_jaw").actuation.max_finger_force
    np.testing.assert_allclose(force[hold], 2 * rated, rtol=0.002)
    assert np.all(force[traj["phase"] == 0] == 0)  # nothing touches on the approach
    # every contact point lies on the box's surface (object frame, from the recorded object pose)
    _, obj = rows(store, "sim_time", "/world/sim/object", "Transform3D:translation")
    _, objq = rows(store, "sim_time", "/world/sim/object", "Transform3D:quaternion")
    half = np.array([0.025, 0.04, 0.06])
    dist = np.split(traj["contact_dist"], np.cumsum(traj["contact_count"])[:-1])
    frames = [(p, o, q) for p, o, q, s in zip(pts, obj, objq, sel) if s]
    for (p, o, q), d in zip(frames, dist):
        if not p:
            continue
        local = (np.array(p) - o[0]) @ Rotation.from_quat(q[0]).as_matrix() - [0, 0, 0.06]
        depth = np.min(half - np.abs(local), axis=1)  # distance inside the nearest face
        assert np.all((depth >= -1e-4) & (depth <= -d + 1e-4)), (depth, d)  # within the penetration


def test_recording_ids_are_unique_per_run(box_run, tmp_path):
    record, extras = box_run
    a = log_object_run(tmp_path / "a.rrd", record, extras)
    b = log_object_run(tmp_path / "b.rrd", record, extras)
    ida, idb = (RrdReader(p).recordings()[0].recording_id for p in (a, b))
    assert ida != idb and ida.startswith("graspkit/object/box/") and idb.startswith("graspkit/object/box/")
    c = log_object_run(tmp_path / "c.rrd", record, extras, recording_id="graspkit/run42/box")
    assert RrdReader(c).recordings()[0].recording_id == "graspkit/run42/box"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd", "b.rrd", "c.rrd"]  # no temporary file left


def test_recording_is_free_when_off_and_does_not_change_outcomes(box_run, tmp_path):
    record, extras = box_run
    plain, _, extras2 = run_object(ObjectJob(str(BOX), gripper="parallel_jaw", top_k=3, n_sample=4000, record=False))
    assert all(r.trajectory is None for r in extras2["results"])
    strip = lambda trials: [{k: v for k, v in t.items() if k != "wall_time"} for t in trials]  # noqa: E731
    assert strip(plain["trials"]) == strip(record["trials"][:3])
    with pytest.raises(InputError, match="record=True"):
        log_object_run(tmp_path / "x.rrd", plain, extras2)
    assert not list(tmp_path.iterdir())


def test_demo_records_the_franka_hand_closing(tmp_path, capsys):
    rc = cli_main(["demo", str(BOX), "--top-k", "2", "--out", str(tmp_path)])
    assert rc == 0
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["best_rank"] == 0 and len(data["trials"]) == 2 and "logging" in data["timings"]
    rrd = tmp_path / "demo.rrd"
    assert f"rerun {rrd}" in capsys.readouterr().out
    store = read(rrd)
    t0, t1 = trial_times(store, 0)
    L = link_pose(store, "/world/sim/hand/panda_leftfinger", t0, t1)
    R = link_pose(store, "/world/sim/hand/panda_rightfinger", t0, t1)
    gap = np.linalg.norm(L[:, :3, 3] - R[:, :3, 3], axis=1)  # = q1 + q2, the opening (franka_hand gripper.yaml)
    tr = data["trials"][0]
    assert gap[0] == pytest.approx(tr["open_length"] + 0.01, abs=1e-6)
    st_o, opening = rows(store, "sim_time", "/plots/opening/trial_000", "Scalars:scalars")
    sel = (st_o >= t0) & (st_o <= t1)
    final = [v[0] for v, s in zip(opening, sel) if s][-1]
    # the meshes follow the simulated fingers: closed onto the box (squeezed at 70 N, the soft
    # contacts give a few mm) to the opening the simulation recorded
    assert gap[-1] == pytest.approx(final, abs=1e-4) and tr["open_length"] - 0.01 < gap[-1] < tr["open_length"]
    _, verts = rows(store, None, "/world/sim/hand/panda_hand/part_0", "Mesh3D:vertex_positions")
    assert len(verts[0]) > 1000  # the visual mesh, not the 102-vertex collision hull
    assert RrdReader(rrd).recordings()[0].application_id == "graspkit_demo"


def test_gripper_visuals_are_cached_beside_the_robot_and_checked(tmp_path, monkeypatch):
    """The textured hand meshes are loaded once per robot; the stored copy equals a fresh load,
    and a damaged file is recomputed."""
    from graspkit.gripper import load_gripper
    from sim_eval.physics.replay import cached_link_visuals, link_visuals
    from sim_eval.physics.scene import robot_urdf

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path))
    urdf = robot_urdf(load_gripper("franka_hand"))
    links = ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
    fresh = link_visuals(urdf, links)
    first = cached_link_visuals(urdf, links)
    stored = list(urdf.parent.glob("visuals-*.npz"))
    assert len(stored) == 1
    for visuals in (first, cached_link_visuals(urdf, links)):
        assert sorted(visuals) == sorted(fresh)
        for name in fresh:
            for a, b in zip(visuals[name], fresh[name], strict=True):
                np.testing.assert_array_equal(a.vertices, b.vertices)
                np.testing.assert_array_equal(a.triangles, b.triangles)
                np.testing.assert_array_equal(a.colors, b.colors)
    stored[0].write_bytes(b"not an npz")
    again = cached_link_visuals(urdf, links)
    assert sum(len(p) for p in again.values()) == sum(len(p) for p in fresh.values())
    with np.load(stored[0], allow_pickle=False) as z:  # rewritten
        assert list(z["links"]) == links
