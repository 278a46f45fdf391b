"""Hardening (issue 9): cache contents are validated, not only shape-checked (bad face indices,
NaN vertices or pairs, hulls over the vertex cap are recomputed with a warning), and an
unseeded sampler is never served from the cache."""
from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
import trimesh

from graspkit import AntipodalSamplerCfg, GraspGenerator, GraspGeneratorCfg

DOWN = [0.0, 0.0, -1.0]


def _cfg(n_sample=3000, seed=0):
    return GraspGeneratorCfg(antipodal_sampler_cfg=AntipodalSamplerCfg(n_sample=n_sample, seed=seed))


def _only(folder):
    files = sorted(folder.glob("*.npz"))
    assert len(files) == 1, files
    return files[0]


def _rewrite(path, **changes):
    """Rewrite a cache file with some arrays replaced (as a damaged or foreign file would be)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    np.savez(path, **arrays)


def _result(gen):
    ok, poses, widths, costs = gen.get_valid_grasp_poses(torch.eye(4), DOWN)
    return ok, poses, costs


def _warned(caplog, *words):
    return any(all(w in r.getMessage() for w in words) for r in caplog.records if r.levelno >= logging.WARNING)


# --- hull cache ------------------------------------------------------------------------------------

@pytest.fixture
def box_reference(box_mesh, fresh_cache):
    """Hulls, pairs and grasps of the box from a clean cache, and the hull cache file."""
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    gen.generate()
    ref = _result(gen)
    return gen.hulls, ref, _only(fresh_cache / "hulls")


def test_hull_cache_with_out_of_range_face_indices_is_recomputed(box_mesh, box_reference, caplog):
    hulls, ref, path = box_reference
    with np.load(path) as z:
        faces = z["faces"].copy()
    faces[0, 0] = 999  # the box hull has 8 vertices
    _rewrite(path, faces=faces)
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        got = gen.hulls  # before: IndexError on every run, the file was never replaced
    assert gen.collision_checker.convex.from_cache is False
    assert _warned(caplog, str(path), "out of range", "recomputing")
    assert len(got) == len(hulls) and all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(got, hulls))
    # the file was rewritten: the next run reads it
    again = GraspGenerator(*box_mesh, cfg=_cfg())
    again.hulls
    assert again.collision_checker.convex.from_cache is True


def test_hull_cache_with_nan_vertices_is_recomputed(box_mesh, box_reference, caplog):
    hulls, ref, path = box_reference
    with np.load(path) as z:
        verts = z["verts"].copy()
    verts[3] = np.nan
    _rewrite(path, verts=verts)
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    gen.generate()
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        ok, poses, costs = _result(gen)  # before: silently other grasps
    assert gen.collision_checker.convex.from_cache is False
    assert _warned(caplog, "NaN", "recomputing")
    assert ok == ref[0] and torch.equal(poses, ref[1]) and torch.equal(costs, ref[2])


def test_hull_cache_over_the_vertex_cap_is_recomputed(box_mesh, box_reference, caplog):
    """A stored hull with more vertices than max_hull_vertices (a file written without the cap)
    would bring back the O(V·F) memory: it is recomputed."""
    hulls, _, path = box_reference
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.02)  # 642 vertices, inside the box
    bv = np.asarray(ball.vertices) + [0.0, 0.0, 0.06]
    _rewrite(path, verts=bv, faces=np.asarray(ball.faces, np.int64), nv=np.array([len(bv)]), nf=np.array([len(ball.faces)]))
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        got = gen.hulls
    assert _warned(caplog, "642 vertices", "max_hull_vertices=256")
    assert len(got) == 1 and len(got[0][0]) == 8 and np.array_equal(got[0][0], hulls[0][0])


def test_hull_cache_far_outside_the_mesh_is_recomputed(box_mesh, box_reference, caplog):
    hulls, _, path = box_reference
    with np.load(path) as z:
        verts = z["verts"].copy()
    verts[0] = [5.0, 5.0, 5.0]  # finite, but 5 m away from a 12 cm box
    _rewrite(path, verts=verts)
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        got = gen.hulls
    assert _warned(caplog, "outside the mesh's bounding box")
    assert np.array_equal(got[0][0], hulls[0][0])


# --- pairs cache -----------------------------------------------------------------------------------

def test_pairs_cache_with_nan_is_recomputed(box_mesh, fresh_cache, caplog):
    a = GraspGenerator(*box_mesh, cfg=_cfg()).generate()
    path = _only(fresh_cache / "pairs")
    with np.load(path) as z:
        pairs = z["pairs"].copy()
    pairs[::2] = np.nan  # half of them: before, 8 grasps instead of 17, or 0, without a word
    _rewrite(path, pairs=pairs)
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        b = gen.generate()
    assert gen.last_from_cache is False and torch.equal(a, b)
    assert _warned(caplog, str(path), "NaN", "recomputing")
    gen.generate()
    assert gen.last_from_cache is True  # rewritten with good contents


def test_pairs_cache_with_foreign_contents_is_recomputed(box_mesh, fresh_cache, caplog):
    a = GraspGenerator(*box_mesh, cfg=_cfg()).generate()
    path = _only(fresh_cache / "pairs")
    good = a.numpy()
    for bad, why in (
        (dict(pairs=good + 3.0), "outside the mesh's bounding box"),  # 3 m off a 12 cm box
        (dict(pairs=np.zeros(good.shape, np.int64)), "dtype"),
        (dict(stats=np.array([1, 2, 3])), "shape"),
    ):
        _rewrite(path, **bad)
        gen = GraspGenerator(*box_mesh, cfg=_cfg())
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="graspkit"):
            b = gen.generate()
        assert gen.last_from_cache is False and torch.equal(a, b), why
        assert _warned(caplog, why), why


def test_annotation_with_nan_pairs_is_ignored(box_mesh, fresh_cache, caplog):
    gen = GraspGenerator(*box_mesh, cfg=_cfg())
    pairs = gen.generate(face_indices=[0, 1]).clone()
    pairs[0, 0, 0] = float("nan")
    gen.save_annotation(pairs, np.array([0, 1]))
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        whole = gen.generate(use_annotation=True)
    assert gen.last_from_annotation is False
    assert torch.equal(whole, gen.generate(use_annotation=False))  # the whole mesh, sampled as usual
    assert _warned(caplog, "annotation", "NaN")


# --- seed=None -------------------------------------------------------------------------------------

def test_unseeded_generate_is_not_served_from_the_cache(box_mesh, fresh_cache):
    gen = GraspGenerator(*box_mesh, cfg=_cfg(seed=None))
    a = gen.generate()
    b = gen.generate()
    other = GraspGenerator(*box_mesh, cfg=_cfg(seed=None)).generate()
    assert gen.last_from_cache is False
    assert a.shape[0] > 0 and b.shape[0] > 0
    assert not torch.equal(a, b) and not torch.equal(a, other)  # fresh random streams, as documented
    assert not (fresh_cache / "pairs").exists() or not list((fresh_cache / "pairs").glob("*.npz"))
    # a seeded run is still cached
    seeded = GraspGenerator(*box_mesh, cfg=_cfg(seed=3))
    seeded.generate()
    seeded.generate()
    assert seeded.last_from_cache is True


# --- the cache helper --------------------------------------------------------------------------------

def test_cached_npz_validator_reasons_and_bad_results_are_not_stored(fresh_cache, caplog):
    from graspkit.cache import CacheContentError, cache_path, cached_npz, require_array

    calls = []

    def compute():
        calls.append(1)
        return {"x": np.arange(4.0)}

    def check(d):
        x = require_array(d, "x", "f", (4,))
        if x[0] != 0:
            return "x[0] must be 0"

    data, cached = cached_npz("t", "k", compute, check)
    assert not cached and len(calls) == 1
    data, cached = cached_npz("t", "k", compute, check)
    assert cached and len(calls) == 1
    np.savez(cache_path("t", "k"), x=np.arange(1.0, 5.0))
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        data, cached = cached_npz("t", "k", compute, check)  # a reason string rejects the file
    assert not cached and len(calls) == 2 and _warned(caplog, "x[0] must be 0", "recomputing")
    np.savez(cache_path("t", "k"), x=np.array([0.0, np.nan, 1.0, 2.0]))
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        data, cached = cached_npz("t", "k", compute, check)  # require_array rejects NaN
    assert not cached and _warned(caplog, "NaN")
    # a result that fails its own check is returned but never written
    cache_path("t", "bad").unlink(missing_ok=True)
    out, cached = cached_npz("t", "bad", lambda: {"x": np.ones(4)}, check)
    assert not cached and np.array_equal(out["x"], np.ones(4)) and not cache_path("t", "bad").exists()
    with pytest.raises(CacheContentError, match="no array 'y'"):
        require_array({"x": np.ones(3)}, "y", "f", (3,))
