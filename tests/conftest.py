"""Shared fixtures: an isolated cache folder and the meshes the tests run on.

* Every test runs with ``GRASPKIT_CACHE_DIR`` pointing into one per-session temporary folder,
  so no test reads or writes ``~/.cache/graspkit``.  Tests that need an empty cache set the
  variable again to their own ``tmp_path``.
* Mesh fixtures return ``(vertices (V, 3) float32, triangles (F, 3) int64)`` tensors as
  :func:`graspkit.load_mesh` gives them: the project meshes in ``data/objects/`` and real
  meshes from the installed ``pybullet_data`` package (with the scale of their URDFs).
"""
from __future__ import annotations

import functools
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
OBJECTS_DIR = ROOT / "data" / "objects"

#: pybullet_data meshes used by the tests: name -> (path inside pybullet_data, scale)
PYBULLET_MESHES = {
    "mug": ("objects/mug.obj", 1.0),
    "duck": ("duck_vhacd.obj", 0.05),
    "teddy": ("teddy2_VHACD_CHs.obj", 0.1),
    "blob000": ("random_urdfs/000/000.obj", 0.015),
}


@pytest.fixture(scope="session")
def graspkit_cache_root(tmp_path_factory) -> Path:
    """The per-session cache folder (shared by all tests, so hulls are decomposed once)."""
    return tmp_path_factory.mktemp("graspkit_cache")


@pytest.fixture(autouse=True)
def _isolated_graspkit_cache(graspkit_cache_root, monkeypatch):
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(graspkit_cache_root))
    yield


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch) -> Path:
    """An empty cache folder of this test's own (``GRASPKIT_CACHE_DIR``), for tests that count
    or damage cache files."""
    from graspkit.cache import cache_dir

    root = tmp_path / "cache"
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(root))
    assert cache_dir() == root
    return root


@functools.lru_cache(maxsize=None)
def _load_project(name: str):
    import graspkit

    return graspkit.load_mesh(OBJECTS_DIR / f"{name}.obj")


def pybullet_data_path() -> Path:
    import pybullet_data
    return Path(pybullet_data.getDataPath())


@functools.lru_cache(maxsize=None)
def _load_pybullet(name: str):
    import graspkit

    rel, scale = PYBULLET_MESHES[name]
    return graspkit.load_mesh(pybullet_data_path() / rel, scale=scale)


def _fresh(mesh):
    """Copies, so a test that modifies its mesh cannot affect another test."""
    v, f = mesh
    return v.clone(), f.clone()


def rerun_binary() -> Path:
    """The ``rerun`` CLI that ships with rerun-sdk, beside this interpreter (``.venv/bin/rerun``);
    fails the calling test (never skips) when it is missing."""
    path = Path(sys.executable).parent / "rerun"
    if not path.is_file():
        pytest.fail(f"the rerun CLI is missing at {path}: it ships with rerun-sdk; run `make setup`")
    return path


@pytest.fixture(scope="session")
def rerun_bin() -> Path:
    """Path of the ``rerun`` CLI (see :func:`rerun_binary`)."""
    return rerun_binary()


@pytest.fixture(scope="session")
def objects_dir() -> Path:
    return OBJECTS_DIR


@pytest.fixture
def project_mesh():
    """Loader of a project mesh by name: ``project_mesh("box")`` -> (vertices, triangles)."""
    return lambda name: _fresh(_load_project(name))


@pytest.fixture
def pybullet_mesh():
    """Loader of a pybullet_data mesh by key of :data:`PYBULLET_MESHES`."""
    return lambda name: _fresh(_load_pybullet(name))


@pytest.fixture
def box_mesh():
    """data/objects/box.obj: 5 x 8 x 12 cm (x, y, z), centred in x/y, resting on z = 0."""
    return _fresh(_load_project("box"))


@pytest.fixture
def cylinder_mesh():
    """data/objects/cylinder.obj: radius 3 cm, height 10 cm along z, resting on z = 0."""
    return _fresh(_load_project("cylinder"))


@pytest.fixture
def mug_mesh():
    """data/objects/mug.obj: the project's watertight mug with a handle."""
    return _fresh(_load_project("mug"))


@pytest.fixture
def pb_mug_mesh():
    """pybullet_data/objects/mug.obj (scale 1): not watertight."""
    return _fresh(_load_pybullet("mug"))


@pytest.fixture
def duck_mesh():
    return _fresh(_load_pybullet("duck"))


@pytest.fixture
def teddy_mesh():
    return _fresh(_load_pybullet("teddy"))


@pytest.fixture
def blob_mesh():
    """pybullet_data/random_urdfs/000/000.obj at scale 0.015."""
    return _fresh(_load_pybullet("blob000"))
