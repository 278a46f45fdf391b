"""Every stored result's key (batch, dataset, label, scene) carries the simulated model's version
(``TRIAL_MODEL_VERSION``): a model change that is no trial setting (the armature of light mimic
pairs) makes ``--resume`` run again what the older model judged, instead of keeping its verdict."""
from __future__ import annotations

import pytest

from sim_eval.batch.store import result_key
from sim_eval.dataset.run import _key as dataset_key
from sim_eval.label.run import _file_key as label_key
from sim_eval.physics import config
from sim_eval.scene.run import _scene_key as scene_key

JOBS = {
    "batch": (result_key, {"mesh": "m.obj", "object_sha256": "a" * 64, "scale": 1.0, "gripper_sha256": "g" * 64,
                           "approach": [0.0, 0.0, -1.0], "top_k": 3, "n_sample": 4000,
                           "configs": {"generator": {}, "trial": {}}}),
    "dataset": (dataset_key, {"mesh": "/data/m.obj", "object_root": "/data", "object_sha256": "a" * 64, "scale": 1.0,
                              "gripper_sha256": "g" * 64, "dataset_cfg": {}, "trial_cfg": {}}),
    "label": (label_key, {"input_sha256": "i" * 64, "object_sha256": "a" * 64, "scale": 1.0, "gripper_sha256": "g" * 64,
                          "trial_cfg": {}, "robustness": 0, "seed": 0}),
    "scene": (scene_key, {"inputs": [{"sha256": "a" * 64, "scale": 1.0}], "gripper_sha256": "g" * 64, "cfg": {},
                          "trial_cfg": {}, "scene": 0}),
}


@pytest.mark.parametrize("kind", sorted(JOBS))
def test_a_result_key_changes_with_the_simulated_model(kind, monkeypatch):
    key, job = JOBS[kind]
    base = key(job)
    assert key(dict(job)) == base  # the same job, the same key
    monkeypatch.setattr(config, "TRIAL_MODEL_VERSION", config.TRIAL_MODEL_VERSION + 1)
    assert key(job) != base
