"""Checks for the project-made meshes in data/objects/ (see scripts/make_objects.py)."""

import subprocess
import sys
from pathlib import Path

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


def test_script_reproduces_shipped_meshes(tmp_path):
    import manifold3d  # noqa: F401  (installed by make setup: a missing one must fail)
    subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path)],
                   check=True, cwd=ROOT, capture_output=True)
    for name in NAMES:
        shipped = _load(OBJ_DIR / f"{name}.obj")
        fresh = _load(tmp_path / f"{name}.obj")
        assert len(fresh.vertices) == len(shipped.vertices), name
        assert len(fresh.faces) == len(shipped.faces), name
        assert fresh.volume == pytest.approx(shipped.volume, rel=1e-9), name
