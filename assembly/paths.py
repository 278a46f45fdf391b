"""Input paths: plain paths and ``pybullet_data://`` references to the installed pybullet package."""

from __future__ import annotations

import os
from pathlib import Path

from assembly.errors import AssemblyError

__all__ = ["PYBULLET_SCHEME", "resolve_input_path"]

PYBULLET_SCHEME = "pybullet_data://"


def resolve_input_path(path: str | os.PathLike[str], base_dir: Path | None = None) -> Path:
    """Resolve ``path`` to an absolute path (not checked for existence).

    ``pybullet_data://REL`` is ``REL`` inside the installed ``pybullet_data`` folder; a relative
    path is taken relative to ``base_dir`` (default: the working directory).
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
    p = Path(text).expanduser()
    if not p.is_absolute():
        p = (base_dir or Path.cwd()) / p
    return Path(os.path.normpath(p.absolute()))
