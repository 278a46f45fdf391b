"""Input paths: plain paths, ``pybullet_data://`` references to the installed pybullet package
and ``pkg://PACKAGE/REL`` references to an installed Python package's folder (resolved as
``graspkit.gripper.resolve_asset_uri`` resolves a gripper.yaml's ``urdf:``; the two are kept in
step, as ``assembly`` does not import ``graspkit``)."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from assembly.errors import AssemblyError

__all__ = ["PYBULLET_SCHEME", "PKG_SCHEME", "resolve_input_path"]

PYBULLET_SCHEME = "pybullet_data://"
PKG_SCHEME = "pkg://"


def resolve_input_path(path: str | os.PathLike[str], base_dir: Path | None = None) -> Path:
    """Resolve ``path`` to an absolute path (not checked for existence).

    ``pybullet_data://REL`` is ``REL`` inside the installed ``pybullet_data`` folder;
    ``pkg://PACKAGE/REL`` is ``REL`` inside the folder of the installed Python package
    ``PACKAGE`` (:class:`AssemblyError` when it is not installed); a relative path is taken
    relative to ``base_dir`` (default: the working directory).
    """
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = text.decode()
    if text.startswith(PYBULLET_SCHEME):
        try:
            import pybullet_data  # optional dependency (the `assets`/`dev` extras)
        except ImportError as exc:
            raise AssemblyError(
                f"'{text}' refers to the pybullet_data package, which is not installed; "
                "install it with `pip install pybullet`."
            ) from exc
        return Path(pybullet_data.getDataPath()) / text[len(PYBULLET_SCHEME):]
    if text.startswith(PKG_SCHEME):
        package, _, rel = text[len(PKG_SCHEME):].partition("/")
        spec = importlib.util.find_spec(package) if package.isidentifier() else None
        if spec is None or not spec.submodule_search_locations:
            raise AssemblyError(f"'{text}' needs the Python package {package!r}, which is not installed "
                                f"(`pip install {package.replace('_', '-')}`).")
        return (Path(list(spec.submodule_search_locations)[0]) / rel).absolute()
    p = Path(text).expanduser()
    if not p.is_absolute():
        p = (base_dir or Path.cwd()) / p
    return Path(os.path.normpath(p.absolute()))
