"""Checks for the project-made meshes in data/objects/ (see scripts/make_objects.py)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import trimesh

ROOT = Path(__file__).resolve().parents[2]
OBJ_DIR = ROOT / "data" / "objects"
SCRIPT = ROOT / "scripts" / "make_objects.py"
NAMES = ["mug", "bottle", "box", "cylinder", "bowl", "l_bracket"]


def _load(path):
    return trimesh.load(str(path), force="mesh")


@pytest.mark.parametrize("name", NAMES)
def test_shipped_mesh(name):
    path = OBJ_DIR / f"{name}.obj"
    assert path.is_file(), f"missing {path}; run `make objects`"
    mesh = _load(path)
    assert mesh.is_watertight
    assert mesh.is_winding_consistent
    assert mesh.volume > 0
    ext = mesh.extents
    assert ext.min() >= 0.03 - 1e-6 and ext.max() <= 0.15 + 1e-6, ext
    assert mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-6)
    assert len(mesh.split(only_watertight=False)) == 1
    assert len(mesh.faces) <= 5000


def test_readme_lists_objects():
    text = (OBJ_DIR / "README.md").read_text()
    assert "make objects" in text and "scripts/make_objects.py" in text
    for name in NAMES:
        assert f"{name}.obj" in text


def _surface_distance(a: trimesh.Trimesh, b: trimesh.Trimesh, n: int = 4000) -> float:
    """Largest distance (m) from ``n`` seeded points on ``a``'s surface to ``b``'s surface
    (open3d's exact point-triangle distance)."""
    import open3d as o3d

    points, _ = trimesh.sample.sample_surface(a, n, seed=0)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(b.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(b.faces, np.uint32)))
    return float(scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy().max())


def test_script_reproduces_shipped_meshes(tmp_path):
    """The script's output is the shipped geometry: same volume, bounds and surface (both ways,
    to 20 µm: a real change of a wall, a handle or a radius moves it by far more). Vertex and
    face counts are not compared: they follow the boolean engine's triangulation, which changes
    between manifold3d releases without changing the shape."""
    import manifold3d  # noqa: F401  (installed by make setup: a missing one must fail)
    subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path)],
                   check=True, cwd=ROOT, capture_output=True)
    for name in NAMES:
        shipped = _load(OBJ_DIR / f"{name}.obj")
        fresh = _load(tmp_path / f"{name}.obj")
        assert fresh.is_watertight and fresh.is_winding_consistent, name
        assert len(fresh.split(only_watertight=False)) == 1, name
        assert fresh.volume == pytest.approx(shipped.volume, rel=1e-6), name
        np.testing.assert_allclose(fresh.bounds, shipped.bounds, atol=1e-6, err_msg=name)
        assert fresh.area == pytest.approx(shipped.area, rel=1e-5), name
        assert _surface_distance(fresh, shipped) < 2e-5, name
        assert _surface_distance(shipped, fresh) < 2e-5, name


def test_surface_distance_sees_a_small_change():
    """The reference above is sharp enough: a 0.2 mm thicker wall is far past its tolerance."""
    shipped = _load(OBJ_DIR / "box.obj")
    moved = shipped.copy()
    top = moved.vertices[:, 2] > moved.vertices[:, 2].max() - 1e-9
    moved.vertices[top, 2] += 2e-4
    assert _surface_distance(shipped, moved) > 1e-4 or _surface_distance(moved, shipped) > 1e-4
