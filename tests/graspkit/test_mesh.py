"""load_mesh / validate_mesh: every MeshError case, the warnings and the scale argument."""
from __future__ import annotations

import logging
import os

import numpy as np
import pytest
import torch

import graspkit
from graspkit import MeshError, load_mesh, validate_mesh

TET_V = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.05]], np.float64)
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int64)


def _warnings(caplog):
    return [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]


# --- reading files --------------------------------------------------------------------------

def test_load_box(objects_dir):
    v, f = load_mesh(objects_dir / "box.obj")
    assert isinstance(v, torch.Tensor) and isinstance(f, torch.Tensor)
    assert v.dtype == torch.float32 and f.dtype == torch.int64
    assert v.shape[1] == 3 and f.shape == (12, 3)
    ext = (v.max(0).values - v.min(0).values).numpy()
    np.testing.assert_allclose(ext, [0.05, 0.08, 0.12], atol=1e-6)
    assert float(v[:, 2].min()) == pytest.approx(0.0, abs=1e-7)


def test_load_accepts_str_path(objects_dir):
    v, f = load_mesh(str(objects_dir / "cylinder.obj"))
    assert f.shape[0] == 256


def test_scale_argument(objects_dir):
    v1, f1 = load_mesh(objects_dir / "box.obj")
    v2, f2 = load_mesh(objects_dir / "box.obj", scale=0.5)
    torch.testing.assert_close(v2, v1 * 0.5)
    assert torch.equal(f1, f2)
    v3, _ = load_mesh(objects_dir / "box.obj", scale=(1.0, 2.0, 3.0))
    torch.testing.assert_close(v3, v1 * torch.tensor([1.0, 2.0, 3.0]))


@pytest.mark.parametrize("scale", [0, -1.0, float("nan"), (1.0, 2.0), (1.0, -1.0, 1.0)])
def test_bad_scale(objects_dir, scale):
    with pytest.raises(MeshError, match="scale"):
        load_mesh(objects_dir / "box.obj", scale=scale)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.obj"
    with pytest.raises(MeshError, match="nope.obj") as info:
        load_mesh(path)
    assert isinstance(info.value, ValueError)


def test_directory_is_not_a_mesh(tmp_path):
    with pytest.raises(MeshError):
        load_mesh(tmp_path)


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".off"])
def test_garbage_bytes(tmp_path, suffix):
    path = tmp_path / f"garbage{suffix}"
    path.write_bytes(os.urandom(64) + b"\x00\xff garbage \xfe\n" * 20)
    with pytest.raises(MeshError, match="garbage"):
        load_mesh(path)


def test_empty_obj_file(tmp_path):
    path = tmp_path / "empty.obj"
    path.write_text("# nothing here\n")
    with pytest.raises(MeshError):
        load_mesh(path)


def test_obj_with_vertices_only(tmp_path):
    path = tmp_path / "points.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(MeshError):
        load_mesh(path)


def test_obj_with_only_degenerate_faces(tmp_path):
    path = tmp_path / "flat.obj"
    path.write_text("v 0 0 0\nv 0.01 0 0\nv 0.02 0 0\nv 0.03 0 0\nf 1 2 3\nf 2 3 4\n")
    with pytest.raises(MeshError, match="degenerate"):
        load_mesh(path)


def test_obj_with_nan_vertex(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n")
    with pytest.raises(MeshError, match="NaN"):
        load_mesh(path)


# --- validate_mesh on arrays ---------------------------------------------------------------------

def test_validate_good_tetrahedron_numpy_and_torch():
    v, f = validate_mesh(TET_V, TET_F)
    assert v.dtype == torch.float32 and f.dtype == torch.int64
    torch.testing.assert_close(v, torch.from_numpy(TET_V).float())
    v2, f2 = validate_mesh(torch.from_numpy(TET_V), torch.from_numpy(TET_F).int())
    assert torch.equal(f, f2) and f2.dtype == torch.int64
    # lists work as well
    v3, _ = validate_mesh(TET_V.tolist(), TET_F.tolist())
    torch.testing.assert_close(v3, v)


@pytest.mark.parametrize(
    "vertices,faces,match",
    [
        (np.zeros((0, 3)), np.zeros((0, 3), np.int64), "empty"),
        (TET_V, np.zeros((0, 3), np.int64), "empty"),
        (np.zeros((0, 3)), TET_F, None),
        (TET_V[:, :2], TET_F, "shape"),
        (TET_V, TET_F[:, :2], "shape"),
        (TET_V.reshape(-1), TET_F, "shape"),
        (TET_V, np.concatenate([TET_F, TET_F[:, :1]], axis=1), "shape"),
        (TET_V[None], TET_F, "shape"),
        (TET_V, TET_F + 0.5, "integer"),
        (np.array([["a", "b", "c"]] * 4), TET_F, None),
        (TET_V, np.array([[0, 1, 4]]), "out of range"),
        (TET_V, np.array([[0, 1, -1]]), "out of range"),
        (np.where(np.arange(12).reshape(4, 3) == 4, np.nan, TET_V), TET_F, "NaN"),
        (np.where(np.arange(12).reshape(4, 3) == 7, np.inf, TET_V), TET_F, "NaN or infinite"),
        (TET_V, np.array([[0, 0, 1], [2, 2, 2], [1, 1, 3]]), "degenerate"),
        (np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2.0]]) * 0.01, np.array([[0, 1, 2]]), "degenerate"),
    ],
)
def test_validate_mesh_errors(vertices, faces, match):
    with pytest.raises(MeshError, match=match) as info:
        validate_mesh(vertices, faces, name="my_mesh")
    assert isinstance(info.value, ValueError)
    assert "my_mesh" in str(info.value)


def test_degenerate_faces_among_good_ones_are_kept():
    faces = np.concatenate([TET_F, [[0, 0, 1]]])
    v, f = validate_mesh(TET_V, faces)
    assert f.shape[0] == 5


# --- warnings ------------------------------------------------------------------------------------

def test_no_warning_for_clean_metre_mesh(objects_dir, caplog):
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        load_mesh(objects_dir / "box.obj")
    assert _warnings(caplog) == []


def test_warning_for_non_watertight_pybullet_mug(caplog):
    import pybullet_data
    path = os.path.join(pybullet_data.getDataPath(), "objects", "mug.obj")
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        v, f = load_mesh(path)
    msgs = _warnings(caplog)
    assert any("watertight" in m and "mug.obj" in m for m in msgs), msgs
    assert not any("millimetres" in m for m in msgs)
    assert v.shape[0] > 100


def test_warning_for_open_array_mesh(caplog):
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        validate_mesh(TET_V, TET_F[:3], name="open_tet")
    assert any("watertight" in m and "open_tet" in m for m in _warnings(caplog))
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        validate_mesh(TET_V, TET_F[:3], name="open_tet", warn=False)
    assert _warnings(caplog) == []


def test_warning_for_millimetre_scale(objects_dir, caplog):
    with caplog.at_level(logging.WARNING, logger="graspkit"):
        v, _ = load_mesh(objects_dir / "box.obj", scale=1000)
    msgs = _warnings(caplog)
    assert any("millimetres" in m for m in msgs), msgs
    assert float(v[:, 2].max()) == pytest.approx(120.0, rel=1e-5)


def test_mesh_error_is_exported():
    assert issubclass(graspkit.MeshError, ValueError)
    assert issubclass(graspkit.MeshError, graspkit.GraspkitError)
