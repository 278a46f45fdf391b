"""Trials scheduled, not objects (issue N, section 1): a dataset's objects are planned once and
their trials split into chunks that any worker runs; the files are the same for one worker, two
workers, and one process building the object alone (``build_object_dataset``)."""
from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from graspkit import load_mesh
from graspkit.gripper import load_gripper
from sim_eval.batch.inputs import BatchObject
from sim_eval.dataset import DatasetCfg, read_object_h5, run_dataset
from sim_eval.dataset.build import (build_object_dataset, finish_object_dataset, plan_object_dataset,
                                    run_dataset_trials)
from sim_eval.dataset.run import chunk_size

ROOT = Path(__file__).resolve().parents[2]
BOX = ROOT / "data" / "objects" / "box.obj"
CYL = ROOT / "data" / "objects" / "cylinder.obj"
CFG = DatasetCfg(grasps_per_object=60, n_directions=8, robustness=1, keep_collision=True)

# what changes between runs (wall time), and what names the run rather than the grasps
VOLATILE = {"timings", "trials_per_s", "key"}


def _same(a: dict, b: dict) -> list[str]:
    """Keys of two read_object_h5 dicts whose values differ (NaN equal to NaN)."""
    bad = []
    for k in sorted(set(a) | set(b)):
        if k == "graspkit/record":  # the raw JSON of "record" (timings included)
            continue
        if k == "record":
            ra, rb = a[k], b[k]
            bad += [f"record.{x}" for x in sorted(set(ra) | set(rb)) if x not in VOLATILE and ra.get(x) != rb.get(x)]
            continue
        x, y = np.asarray(a.get(k)), np.asarray(b.get(k))
        same = (x.shape == y.shape and (np.array_equal(x, y, equal_nan=True) if x.dtype.kind in "fc" else np.array_equal(x, y)))
        if not same:
            bad.append(k)
    return bad


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("schedule")
    objs = [BatchObject("box", str(BOX), 1.0), BatchObject("cylinder", str(CYL), 1.0)]
    one = run_dataset(objs, root / "one", cfg=CFG, workers=1, progress=False)
    two = run_dataset(objs, root / "two", cfg=CFG, workers=2, progress=False)
    return root, one, two


def test_two_workers_write_the_files_one_worker_writes(built):
    root, one, two = built
    assert one["failed"] == [] and two["failed"] == []
    for name in ("box", "cylinder"):
        a, b = read_object_h5(root / "one" / f"{name}.h5"), read_object_h5(root / "two" / f"{name}.h5")
        assert a["record"]["grasps"] == 60 and a["record"]["trials"] == 120  # 60 grasps, 1 re-run each
        assert _same(a, b) == []
    assert not (root / "two" / "objects").exists()  # the plans were scratch: removed with their folders


def test_the_chunks_of_two_workers_equal_one_process_building_the_object(built):
    root, _, _ = built
    v, f = load_mesh(BOX)
    record, arrays = build_object_dataset(v, f, load_gripper("franka_hand"), CFG)
    stored = read_object_h5(root / "two" / "box.h5")
    for key in ("success", "outcome", "robustness", "margin", "open_length", "lift_height"):
        a, b = np.asarray(arrays[key]), np.asarray(stored[f"graspkit/{key}"])
        assert (np.array_equal(a, b, equal_nan=True) if a.dtype.kind == "f" else np.array_equal(a.astype(str), b.astype(str))), key
    assert record["outcomes"] == stored["record"]["outcomes"] and record["n_candidates"] == stored["record"]["n_candidates"]


def test_a_plan_survives_pickling_and_any_split_of_its_trials_gives_the_same_labels():
    v, f = load_mesh(BOX)
    cfg = DatasetCfg(grasps_per_object=12, n_directions=6, robustness=2)
    plan = plan_object_dataset(v, f, load_gripper("franka_hand"), cfg)
    whole = finish_object_dataset(plan, [run_dataset_trials(plan)])[1]
    again = pickle.loads(pickle.dumps(plan))
    parts = [run_dataset_trials(again, idx) for idx in ([7, 3, 11], [0, 1, 2, 4, 5, 6, 8, 9, 10])]
    split = finish_object_dataset(again, parts)[1]
    for key in ("success", "robustness", "lift_height", "outcome"):
        assert np.array_equal(np.asarray(whole[key]), np.asarray(split[key])), key
    with pytest.raises(ValueError, match="2 grasp\\(s\\) have no trial result"):
        finish_object_dataset(again, [run_dataset_trials(again, range(10))])


def test_chunks_are_a_few_per_worker_and_bounded():
    assert chunk_size(1000, 0, 2) == 250  # 4 chunks: two per worker
    assert chunk_size(1000, 4, 2) == 50  # 250 trials with 4 re-runs each
    assert chunk_size(60, 0, 2) == 25  # never below 25 grasps (a scene compile each)
    assert chunk_size(10, 0, 8) == 10  # never above the object's grasps
    assert chunk_size(0, 0, 2) >= 1


def test_the_run_reports_how_long_workers_sat_idle(built):
    _, one, two = built
    for res, workers in ((one, 1), (two, 2)):
        t = res["totals"]
        assert t["workers"] == workers and 0.0 <= t["worker_idle_s"] <= workers * t["wall_s"]
