"""Shared paths and checks for the assembly tests (real files, real yourdfpy, real MuJoCo).

A uniquely named module (not conftest) so that `from assembly_testlib import ...` cannot pick
up another folder's conftest."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet_data
import trimesh
import yourdfpy
from lxml import etree

REPO = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / "data"
MOUNT = REPO / "data" / "mounts" / "floating_6dof.urdf"
PARALLEL_JAW = REPO / "data" / "grippers" / "parallel_jaw" / "parallel_jaw.urdf"
PANDA = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"


def _geometry_elements(urdf_path: Path, kind: str) -> int:
    """How many ``kind`` (visual/collision) elements have a geometry; every mesh they name must be
    a file that trimesh reads as a non-empty mesh (asserted)."""
    root = etree.parse(str(urdf_path)).getroot()
    count = 0
    for el in root.iter(kind):
        geom = el.find("geometry")
        if geom is None or len(geom) == 0:
            continue
        shape = geom[0]
        if shape.tag == "mesh":
            path = urdf_path.parent / shape.get("filename")
            assert path.is_file(), f"mesh {path} missing"
            loaded = trimesh.load(str(path), force="mesh")
            assert len(loaded.faces) > 0, f"mesh {path} holds no triangles"
        count += 1
    return count


def load_checked(urdf_path: Path) -> yourdfpy.URDF:
    """Load with yourdfpy and assert every visual and collision geometry was really loaded.

    yourdfpy only logs a missing mesh, so each mesh an element names is read here (it must exist
    and hold triangles), and yourdfpy's scenes must hold at least one geometry per element with a
    geometry (how many pieces yourdfpy makes of one file is its own business).
    """
    robot = yourdfpy.URDF.load(
        str(urdf_path), build_scene_graph=True, load_meshes=True,
        build_collision_scene_graph=True, load_collision_meshes=True,
    )
    expected_visual = _geometry_elements(urdf_path, "visual")
    expected_collision = _geometry_elements(urdf_path, "collision")
    assert len(robot.scene.geometry) >= expected_visual
    assert len(robot.collision_scene.geometry) >= expected_collision
    return robot


def fk(robot: yourdfpy.URDF, frame: str, cfg: dict[str, float] | None = None) -> np.ndarray:
    """Pose of ``frame`` in ``base_link`` at joint values ``cfg`` (others 0)."""
    if cfg is not None:
        robot.update_cfg(cfg)
    return robot.get_transform(frame_to=frame, frame_from="base_link")


def files_under(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file() or p.is_symlink()}


def rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T
