"""Write a MuJoCo-ready copy of any URDF (MuJoCo itself is not imported here).

MuJoCo's URDF importer strips mesh folders by default, cannot resolve ``package://`` and reads
only STL/OBJ/MSH meshes. The copy written here fixes all three: every mesh path is resolved and
rewritten relative to the copy, visuals are dropped (or only those MuJoCo cannot read), and a
``<mujoco><compiler .../></mujoco>`` block sets the importer options. The merged output of
:class:`~assembly.manager.URDFAssemblyManager` already carries that block and compiles as is.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from lxml import etree

from assembly.errors import AssemblyError
from assembly.manager import DEFAULT_MUJOCO_COMPILER
from assembly.meshes import normalize_package_dirs, resolve_mesh_path
from assembly.xmlio import atomic_write_bytes, parse_xml_file, xml_bytes

__all__ = ["MUJOCO_MESH_TYPES", "write_mujoco_urdf"]

logger = logging.getLogger(__name__)

#: Mesh formats MuJoCo reads.
MUJOCO_MESH_TYPES = ("stl", "obj", "msh")


def write_mujoco_urdf(
    urdf_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str] | None = None,
    *,
    discard_visual: bool = True,
    package_dirs: object = None,
) -> Path:
    """Write a copy of ``urdf_path`` that ``mujoco.MjModel.from_xml_path`` compiles; return its path.

    ``out_path`` defaults to ``<stem>.mujoco.urdf`` beside the input. Raises
    :class:`AssemblyError` for a missing mesh or a collision mesh MuJoCo cannot read.
    """
    src = Path(urdf_path).absolute()
    dest = Path(out_path).absolute() if out_path is not None else src.with_name(src.stem + ".mujoco.urdf")
    dirs = normalize_package_dirs(package_dirs)
    robot = parse_xml_file(src)
    for link in robot.findall("link"):
        for kind in ("visual", "collision"):
            for el in link.findall(kind):
                mesh = el.find("geometry/mesh")
                if kind == "visual" and discard_visual:
                    link.remove(el)
                    continue
                if mesh is None:
                    continue
                filename = mesh.get("filename", "")
                resolved = resolve_mesh_path(filename, src.parent, dirs)
                if resolved is None:
                    raise AssemblyError(
                        f"{src}: link '{link.get('name')}' ({kind}) mesh '{filename}' was not found."
                    )
                ext = resolved.suffix.lower().lstrip(".")
                if ext not in MUJOCO_MESH_TYPES:
                    if kind == "visual":
                        logger.info("%s: dropping visual mesh '%s' of link '%s' (MuJoCo cannot "
                                    "read .%s)", src, filename, link.get("name"), ext)
                        link.remove(el)
                        continue
                    raise AssemblyError(
                        f"{src}: link '{link.get('name')}' has collision mesh '{filename}' in .{ext}, "
                        f"which MuJoCo cannot read; convert it to one of {', '.join(MUJOCO_MESH_TYPES)}."
                    )
                try:
                    rel = os.path.relpath(resolved, dest.parent)
                except ValueError:  # different drive (Windows)
                    rel = str(resolved)
                mesh.set("filename", Path(rel).as_posix())
    block = robot.find("mujoco")
    if block is None:
        block = etree.Element("mujoco")
        robot.insert(0, block)
    compiler = block.find("compiler")
    if compiler is None:
        compiler = etree.SubElement(block, "compiler")
    for key, value in DEFAULT_MUJOCO_COMPILER.items():
        compiler.set(key, value)
    compiler.set("discardvisual", "true" if discard_visual else "false")
    atomic_write_bytes(dest, xml_bytes(robot))
    return dest
