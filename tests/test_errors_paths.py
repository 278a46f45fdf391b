"""The failure paths: what raises DecompositionError (real CoACD) and SimulationError (real
MuJoCo scenes), and a cache that cannot be written (generation still works, with a warning)."""
from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg, GripperCollisionChecker
from graspkit.cache import cache_dir
from graspkit.convex import ConvexCollisionChecker, decompose
from graspkit.errors import DecompositionError, GraspkitError
from graspkit.gripper import GRIPPERS_DIR, load_gripper
from sim_eval import GraspEvaluator, SimulationError

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "data" / "objects" / "box.obj"

TRIANGLE = (np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]]), np.array([[0, 1, 2]]))
SQUARE = (np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.05, 0.05, 0.0], [0.0, 0.05, 0.0]]),
          np.array([[0, 1, 2], [0, 2, 3]]))


# --- DecompositionError ---------------------------------------------------------------------

def test_a_single_triangle_gives_no_usable_hull(fresh_cache):
    """CoACD runs on the open triangle and returns nothing with volume (CoACD 1.0.14: one flat
    3-vertex part, which the project drops) or fails on it (what another release may do): either
    way the project says there is no hull to check against."""
    no_hull = "no usable hull|CoACD failed on the mesh"
    with pytest.raises(DecompositionError, match=no_hull) as info:
        decompose(*TRIANGLE, max_hulls=4)
    assert isinstance(info.value, RuntimeError) and isinstance(info.value, GraspkitError)
    with pytest.raises(DecompositionError, match=no_hull):
        ConvexCollisionChecker(*TRIANGLE)
    gen = GraspGenerator(*TRIANGLE)
    with pytest.raises(DecompositionError):
        gen.hulls
    assert not list(fresh_cache.rglob("*.npz"))  # a failure is not cached


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")  # trimesh, flat square
def test_unknown_coacd_options_are_refused_before_coacd_runs(fresh_cache):
    """An option CoACD does not know is an InputError naming it, raised before any work (CoACD
    itself would raise a bare TypeError, and hangs on some bad values such as threshold=-1)."""
    from graspkit.errors import InputError

    with pytest.raises(InputError, match="no_such_option"):
        decompose(*SQUARE, max_hulls=4, params={"no_such_option": 1})
    with pytest.raises(InputError, match="no_such_option"):
        GripperCollisionChecker(*SQUARE, coacd_params={"no_such_option": 1})
    assert not list(fresh_cache.rglob("*.npz"))


def test_convex_meshes_never_reach_coacd(fresh_cache):
    """A closed convex box is its own hull: CoACD's settings do not matter for it."""
    import trimesh

    b = trimesh.creation.box([0.04, 0.05, 0.06])
    hulls, cached = decompose(np.asarray(b.vertices), np.asarray(b.faces), max_hulls=4, params={"threshold": 0.9})
    assert not cached and len(hulls) == 1
    np.testing.assert_allclose(np.sort(np.abs(hulls[0][0]), axis=0)[-1], [0.02, 0.025, 0.03], atol=1e-12)


# --- SimulationError ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def box():
    from graspkit import load_mesh

    return load_mesh(BOX)


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")  # trimesh, flat hull
def test_simulation_error_for_unusable_hulls(box):
    with pytest.raises(SimulationError, match="hulls is empty") as info:
        GraspEvaluator(*box, gripper="parallel_jaw", hulls=[])
    assert isinstance(info.value, RuntimeError) and isinstance(info.value, GraspkitError)
    flat = (SQUARE[0], np.array([[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]]))  # both sides of a square
    with pytest.raises(SimulationError, match="enclose no volume"):
        GraspEvaluator(*box, gripper="parallel_jaw", hulls=[flat])


def _gripper_variant(tmp_path: Path, urdf_edit=None, yaml_edit=None) -> Path:
    """A copy of the shipped parallel_jaw gripper (yaml + URDF) with one thing changed."""
    src = GRIPPERS_DIR / "parallel_jaw"
    folder = tmp_path / "variant"
    folder.mkdir()
    text = (src / "parallel_jaw.urdf").read_text()
    (folder / "parallel_jaw.urdf").write_text(urdf_edit(text) if urdf_edit else text)
    data = yaml.safe_load((src / "gripper.yaml").read_text())
    if yaml_edit:
        yaml_edit(data)
    (folder / "gripper.yaml").write_text(yaml.safe_dump(data))
    return folder / "gripper.yaml"


def test_simulation_error_for_a_finger_without_collision_geometry(box, tmp_path):
    def drop_left_finger_collision(text: str) -> str:
        i = text.index('<link name="left_finger">')
        j = text.index("</link>", i)
        return text[:i] + re.sub(r"<collision>.*?</collision>", "", text[i:j], flags=re.S) + text[j:]

    grip = load_gripper(_gripper_variant(tmp_path, urdf_edit=drop_left_finger_collision))
    with pytest.raises(SimulationError, match="a finger body has no collision geometry"):
        GraspEvaluator(*box, gripper=grip)


def test_simulation_error_for_a_finger_joint_missing_from_the_urdf(box, tmp_path):
    def rename(data):
        data["fingers"]["joints"][0]["name"] = "no_such_joint"

    grip = load_gripper(_gripper_variant(tmp_path, yaml_edit=rename))
    with pytest.raises(SimulationError, match="finger joint 'no_such_joint' .* is not in"):
        GraspEvaluator(*box, gripper=grip)


# --- a cache that cannot be written -----------------------------------------------------------

def test_generation_works_when_the_cache_cannot_be_written(box, tmp_path, monkeypatch, caplog):
    """The cache root lies under a regular file, so every write fails (even as root): pairs,
    hulls and poses are still computed, each failed write is a warning (an error for the
    annotation), nothing is cached, and the results equal an in-memory run."""
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the cache folder should be")
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(blocker / "cache"))
    assert cache_dir() == blocker / "cache"
    cfg = GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=2000, seed=0))
    gen = GraspGenerator(*box, cfg=cfg)
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        pairs = gen.generate()
        hulls = gen.hulls
        ok, pose, width = gen.get_grasp_poses(torch.eye(4), [0, 0, -1])
    assert pairs.shape[0] > 500 and len(hulls) == 1 and ok
    writes = [r.getMessage() for r in caplog.records
              if r.levelno == logging.WARNING and "could not write cache file" in r.getMessage()]
    assert len(writes) == 2
    assert any(f"{blocker / 'cache' / 'pairs'}/" in m for m in writes)
    assert any(f"{blocker / 'cache' / 'hulls'}/" in m for m in writes)
    assert gen.last_from_cache is False
    again = gen.generate()
    assert gen.last_from_cache is False and torch.equal(again, pairs)  # recomputed, not read back
    ref = GraspGenerator(*box, cfg=cfg, use_cache=False)
    assert torch.equal(ref.generate(), pairs)
    ok_ref, pose_ref, width_ref = ref.get_grasp_poses(torch.eye(4), [0, 0, -1])
    assert ok_ref and torch.equal(pose_ref, pose) and width_ref == width
    caplog.clear()
    with caplog.at_level(logging.ERROR, logger="graspkit"):
        gen.save_annotation(pairs[:10], np.array([0, 1]))
    assert any("could not write the annotation" in r.getMessage() for r in caplog.records)
    assert gen.load_annotation() is None
    assert blocker.is_file() and blocker.read_text().startswith("a file")
