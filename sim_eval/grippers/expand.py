"""A xacro file expanded for ``graspkit gripper init`` (the ``xacro`` package of PyPI).

Robot descriptions are often shipped as xacro (ROS macros over URDF): ``init`` expands one into
the output folder it was given (``<name>.urdf`` beside ``gripper.yaml``), with every mesh named by
its absolute path, and measures that.  ``$(find PKG)`` is the package's folder as ``package://PKG``
is resolved (``ROS_PACKAGE_PATH``, then the folders above the file): no ROS installation needed.
"""
from __future__ import annotations

import threading
from pathlib import Path

from sim_eval.grippers.init import GripperInitError

__all__ = ["is_xacro", "expand_xacro"]

#: xacro keeps its state in module globals (the file stack, the includes, ``$(find)``): one expansion at a time
_XACRO = threading.Lock()


def is_xacro(path: Path) -> bool:
    """Whether ``path`` is a xacro file: named ``*.xacro``, or XML using xacro's elements (as the
    URDF reader tells them, :func:`assembly.xmlio.xacro_macros`)."""
    from assembly.errors import URDFError, XacroFileError
    from assembly.xmlio import parse_xml_bytes

    if path.suffix.lower() == ".xacro":
        return True
    try:
        data = path.read_bytes()
    except OSError:
        return False  # the URDF reader says what is wrong with it
    if b"xacro" not in data:
        return False
    try:
        parse_xml_bytes(data, str(path))  # the reader refuses a xacro file, naming its macros
    except XacroFileError:
        return True
    except URDFError:  # malformed: the URDF reader says what is wrong with it
        return False
    return False


def expand_xacro(path: Path, target: Path, mappings: dict[str, str] | None = None) -> str:
    """Expand the xacro file ``path`` into ``target`` (its ``<xacro:arg>`` values from
    ``mappings``; mesh filenames made absolute, so the file works from where it is written);
    the report line saying so.  :class:`GripperInitError` when xacro is missing, or cannot
    expand the file (its own message), or a ``$(find PKG)`` names a package not found."""
    try:
        import xacro
        from xacro import substitution_args as subst
    except ImportError:
        raise GripperInitError(f"{path}: a xacro file, and the xacro package is not installed: `pip install xacro` "
                               "(or expand it yourself: `xacro FILE -o robot.urdf`), then run init again") from None
    from lxml import etree

    from assembly.meshes import resolve_mesh_path, resolve_package_dir

    def find(pkg: str) -> str:
        folder = resolve_package_dir(pkg, path.parent)
        if folder is None:
            raise GripperInitError(f"{path}: $(find {pkg}): no folder of package {pkg!r} on ROS_PACKAGE_PATH or above "
                                   f"the file; put the folder that holds {pkg}/ on ROS_PACKAGE_PATH and run init again")
        return str(folder)

    with _XACRO:
        saved = subst._eval_find, subst._eval_dict.get("find")
        subst._eval_find = subst._eval_dict["find"] = find
        try:
            doc = xacro.process_file(str(path), mappings=dict(mappings or {}))
        except GripperInitError:
            raise
        except Exception as exc:  # xacro raises many kinds (XacroException, NameError, ExpatError, ...)
            raise GripperInitError(f"{path}: xacro cannot expand it ({type(exc).__name__}: {exc}); mend it, or give its "
                                   "arguments with --xacro-arg NAME:=VALUE") from None
        finally:
            subst._eval_find, subst._eval_dict["find"] = saved
    root = etree.fromstring(doc.toxml().encode(), etree.XMLParser(resolve_entities=False))
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        found = resolve_mesh_path(name, path.parent)
        if found is not None:
            mesh.set("filename", str(found))
        elif name and "://" not in name and not Path(name).is_absolute():
            mesh.set("filename", str((path.parent / name).absolute()))  # not there: init names it as the file says
    from graspkit.fileio import atomic_write_text

    atomic_write_text(target, etree.tostring(root, xml_declaration=True, encoding="utf-8").decode())
    args = " ".join(f"{k}:={v}" for k, v in sorted((mappings or {}).items()))
    return (f"expanded: {path} with xacro {_version()}" + (f" ({args})" if args else "")
            + f" into {target.name}, meshes by their absolute paths (edit the xacro and run init again to change it)")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("xacro")
    except PackageNotFoundError:  # pragma: no cover - imported, so installed
        return "(unknown version)"
