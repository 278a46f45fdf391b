"""The batch-level recording (``graspkit review BATCH_DIR``), read back with Rerun's dataframe API.

One real batch (box, cylinder and an unreadable mesh; Franka hand, top 2 grasps) runs once per
module; the references are its results.json files and the Franka hand's geometry.
"""
from __future__ import annotations

import json
import logging
import shutil
import subprocess
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from graspkit.errors import InputError
from graspkit_cli.main import main as cli_main
from sim_eval.batch import BatchObject, run_batch
from sim_eval.physics.config import OUTCOMES
from sim_eval.records.review import write_batch_review

ROOT = Path(__file__).resolve().parents[2]
OBJ = ROOT / "data" / "objects"
NAMES = ["box", "cylinder", "bad"]


def static(store, entity: str, component: str):
    t = store.reader(None, contents=entity).to_arrow_table()
    return t.column(f"{entity}:{component}").to_pylist()[0]


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    bad = d / "bad.obj"
    bad.write_text("this is not a mesh\nv 1 2\nf 9 9 9\n")
    out = d / "out"
    objs = [BatchObject("box", str(OBJ / "box.obj")), BatchObject("cylinder", str(OBJ / "cylinder.obj")),
            BatchObject("bad", str(bad))]
    run_batch(objs, out, top_k=2, n_sample=2000, workers=2, progress=False)
    records = {n: json.loads((out / "objects" / n / "results.json").read_text()) for n in NAMES}
    assert [records[n]["status"] for n in NAMES] == ["ok", "ok", "error"]
    return out, records


@pytest.fixture(scope="module")
def review(batch):
    out, _ = batch
    path = write_batch_review(out)
    return path, RrdReader(path).stream().collect()


def test_review_is_one_file_in_the_batch_folder_that_verifies(batch, review, rerun_bin):
    out, _ = batch
    path, _ = review
    assert path == out / "review.rrd"
    verify = subprocess.run([str(rerun_bin), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr
    (entry,) = RrdReader(path).recordings()
    batch_json = json.loads((out / "batch.json").read_text())
    assert entry.recording_id.startswith(f"graspkit/review/{batch_json['run_id']}/")
    assert RrdReader(path).blueprints()
    again = write_batch_review(out, out.parent / "again.rrd")
    assert RrdReader(again).recordings()[0].recording_id != entry.recording_id  # unique per run
    assert not list(out.glob("*.tmp")) and not list(out.parent.glob("*.tmp"))


def test_every_object_shows_its_best_grasp_with_the_real_hand(batch, review):
    _, records = batch
    _, store = review
    cells = {n: np.array(static(store, f"/batch/objects/{n}", "Transform3D:translation")[0]) for n in NAMES}
    assert len({tuple(c) for c in cells.values()}) == 3  # one grid cell each
    assert min(np.linalg.norm(cells["box"] - cells["cylinder"]), np.linalg.norm(cells["box"] - cells["bad"])) > 0.3
    margin = 0.01  # franka_hand open_check_margin
    hand = {side: np.array(static(store, f"/batch/hands/panda_{side}finger/part_0", "InstancePoses3D:translations"))
            for side in ("left", "right")}
    assert hand["left"].shape == (2, 3)  # one instance per object with trials
    for i, n in enumerate(["box", "cylinder"]):
        rec = records[n]
        best = rec["trials"][rec["best_rank"]]
        assert best["outcome"] == "success"
        P = np.asarray(best["pose"])
        # the shown box model is the best grasp's (docs/design.md box model, in the object's cell)
        c = np.array(static(store, f"/batch/objects/{n}/best/box_model", "Boxes3D:centers"))
        w = best["open_length"] + margin
        np.testing.assert_allclose(c[0], P[:3, :3] @ [-(w / 2 + 0.01), 0, 0] + P[:3, 3], atol=1e-6)
        assert static(store, f"/batch/objects/{n}/best/box_model", "Boxes3D:labels")[0] == f"#{best['rank']} success"
        # the Franka fingers are opened to the trial's opening around the grasp centre: q1 + q2 = opening,
        # both finger frames on the grasp's closing axis through its centre (panda.urdf)
        left, right = hand["left"][i] - cells[n], hand["right"][i] - cells[n]
        assert np.linalg.norm(left - right) == pytest.approx(w, abs=1e-5)
        mid = (left + right) / 2
        along = P[:3, :3].T @ (mid - P[:3, 3])  # the finger joints sit 0.0891 - 0.0584 m behind the grasp centre
        np.testing.assert_allclose(along, [0, 0, -(0.0891 - 0.0584)], atol=1e-5)
        np.testing.assert_allclose(P[:3, :3].T @ (left - right), [w, 0, 0], atol=1e-5)  # left finger on +x
        # the other tried grasps are one entity each
        for tr in rec["trials"]:
            if tr is not best:
                assert static(store, f"/batch/objects/{n}/tried/{tr['rank']:03d}", "Boxes3D:labels")[0] == \
                    f"#{tr['rank']} {tr['outcome']}"
        # the object mesh at its resting pose: it stands on the floor
        v = np.array(static(store, f"/batch/objects/{n}/mesh", "Mesh3D:vertex_positions"))
        assert v[:, 2].min() == pytest.approx(0.0, abs=1e-6)
        label = static(store, f"/batch/objects/{n}/label", "Points3D:labels")[0]
        assert label == f"{n}: {rec['counts']['successes']}/{rec['counts']['trials']} held, best #{rec['best_rank']}"
    assert static(store, "/batch/objects/bad/label", "Points3D:labels")[0].startswith("bad: FAILED (")


def test_outcome_statistics_match_the_results_files(batch, review):
    _, records = batch
    _, store = review
    counts = Counter(tr["outcome"] for rec in records.values() for tr in rec.get("trials", []))
    assert sum(counts.values()) == 4  # 2 objects x top 2
    for outcome in OUTCOMES:  # one bar per outcome: {"shape", "names", "buffer"} (Rerun's TensorData)
        assert static(store, f"/stats/outcomes/{outcome}", "BarChart:values")[0]["buffer"] == [counts[outcome]]
    prec = static(store, "/stats/top_k_precision", "BarChart:values")[0]["buffer"]
    np.testing.assert_allclose(prec, [records["box"]["top_k_precision"], records["cylinder"]["top_k_precision"], 0.0])
    text = static(store, "/stats/summary", "TextDocument:text")[0]
    n = sum(counts.values())
    assert f"| success | {counts['success']} | {counts['success'] / n:.0%} |" in text
    assert "**bad**" in text and records["bad"]["error"]["type"] in text  # the failed object and why


def test_review_cli_writes_and_says_how_to_open(batch, tmp_path, capsys):
    out, _ = batch
    target = tmp_path / "r.rrd"
    assert cli_main(["review", str(out), "--out", str(target)]) == 0
    assert f"rerun {target}" in capsys.readouterr().out and target.is_file()


def test_a_moved_mesh_is_left_out_with_a_warning(batch, tmp_path, caplog):
    out, _ = batch
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    f = copy / "objects" / "cylinder" / "results.json"
    rec = json.loads(f.read_text())
    rec["mesh"] = str(tmp_path / "gone.obj")
    f.write_text(json.dumps(rec))
    with caplog.at_level(logging.WARNING, logger="sim_eval.records.review"):
        path = write_batch_review(copy)
    assert "cylinder: mesh" in caplog.text and "not shown" in caplog.text
    store = RrdReader(path).stream().collect()
    assert "/batch/objects/cylinder/mesh" not in store.summary()
    assert static(store, "/batch/objects/cylinder/best/box_model", "Boxes3D:labels")[0].endswith("success")


def test_not_a_batch_folder_is_an_explained_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        write_batch_review(tmp_path / "nope")
    with pytest.raises(InputError, match="results.json"):
        write_batch_review(tmp_path)
    assert not list(tmp_path.iterdir())
