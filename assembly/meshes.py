"""Mesh files: resolving URDF mesh references and planning their copies into the output folder.

Resolution lives here and only here: relative paths (to the URDF's folder), absolute paths,
``file://`` URIs and ``package://NAME/...`` (given package dirs, then ``ROS_PACKAGE_PATH``, then the
folders above the URDF). Copies always land inside the output folder: the destination name is the
sanitised base name of the source, whatever ``../``, absolute or symlinked path the URDF used.
OBJ material libraries (and their textures) and COLLADA images travel with their mesh.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse

from lxml import etree

from assembly.errors import AssemblyError, URDFError
from assembly.xmlio import file_mode

__all__ = [
    "PackageDirs",
    "normalize_package_dirs",
    "resolve_mesh_path",
    "PlannedFile",
    "MeshPlanner",
    "MUJOCO_UNREADABLE",
]

logger = logging.getLogger(__name__)

PackageDirs = tuple[tuple[str | None, Path], ...]

_SAFE = re.compile(r"[^A-Za-z0-9._-]")
_MTL_TEXTURE_KEYS = {
    "map_ka", "map_kd", "map_ks", "map_ke", "map_ns", "map_d", "map_bump", "bump", "disp",
    "decal", "refl", "norm", "map_pr", "map_pm", "map_ps",
}


def normalize_package_dirs(value: object, what: str = "package_dirs") -> PackageDirs:
    """Normalise ``package_dirs`` to ``((package name or None, folder), ...)``.

    Accepts None, one path, a list of paths (each a package folder itself or a folder that holds
    packages) or a mapping ``{package name: folder}``. :class:`AssemblyError` if a folder is missing.
    """
    if value is None:
        return ()
    items: list[tuple[str | None, object]]
    if isinstance(value, (str, os.PathLike)):
        items = [(None, value)]
    elif isinstance(value, Mapping):
        items = [(str(k), v) for k, v in value.items()]
    elif isinstance(value, Iterable):
        items = [(None, v) for v in value]
    else:
        raise AssemblyError(
            f"{what}: expected a folder, a list of folders or a {{package: folder}} mapping, got "
            f"{type(value).__name__}."
        )
    out = []
    for name, folder in items:
        if not isinstance(folder, (str, os.PathLike)):
            raise AssemblyError(f"{what}: {folder!r} is not a folder path.")
        p = Path(folder).expanduser()
        if not p.is_dir():
            raise AssemblyError(f"{what}: folder '{p}' does not exist; pass existing folders.")
        out.append((name, p.absolute()))
    return tuple(out)


def _package_candidates(pkg: str, rest: str, urdf_dir: Path, package_dirs: PackageDirs) -> list[Path]:
    cands: list[Path] = []
    for name, folder in package_dirs:
        if name is not None:
            if name == pkg:
                cands.append(folder / rest)
        else:
            if folder.name == pkg:
                cands.append(folder / rest)
            cands.append(folder / pkg / rest)
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            folder = Path(entry)
            if folder.name == pkg:
                cands.append(folder / rest)
            cands.append(folder / pkg / rest)
    for folder in [urdf_dir, *urdf_dir.parents]:
        if folder.name == pkg:
            cands.append(folder / rest)
        cands.append(folder / pkg / rest)
    return cands


def resolve_package_dir(pkg: str, urdf_dir: Path, package_dirs: PackageDirs = ()) -> Path | None:
    """The folder of ROS package ``pkg`` as ``package://pkg/...`` is resolved (given package dirs,
    then ``ROS_PACKAGE_PATH``, then the folders above ``urdf_dir``), or None."""
    if not pkg:
        return None
    for cand in _package_candidates(pkg, "", urdf_dir, package_dirs):
        if cand.is_dir():
            return cand.absolute()
    return None


def resolve_mesh_path(filename: str, urdf_dir: Path, package_dirs: PackageDirs = ()) -> Path | None:
    """Resolve a URDF ``<mesh filename=...>`` to an existing file, or None when none is found.

    Raises :class:`AssemblyError` for URI schemes other than ``package://`` and ``file://``.
    """
    filename = filename.strip()
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        pkg, _, rel = rest.partition("/")
        if not rel:
            return None
        if not pkg:  # package:///file.stl (no package name, seen in exported URDFs): beside the URDF, or above it
            for folder in [urdf_dir, *list(urdf_dir.parents)[:2]]:
                cand = folder / unquote(rel)
                if cand.is_file():
                    return cand.absolute()
            return None
        for cand in _package_candidates(pkg, unquote(rel), urdf_dir, package_dirs):
            if cand.is_file():
                return cand.absolute()
        return None
    if filename.startswith("file://"):
        parsed = urlparse(filename)
        path = unquote(parsed.path)
        if parsed.netloc and parsed.netloc != "localhost":
            path = parsed.netloc + path  # file://relative/path (not RFC, but seen in the wild)
        p = Path(path)
    elif re.match(r"^[A-Za-z][A-Za-z0-9+.-]*://", filename):
        raise AssemblyError(
            f"mesh '{filename}': unsupported URI scheme; use a relative or absolute path, "
            "file:// or package://."
        )
    else:
        p = Path(filename)
    if not p.is_absolute():
        p = urdf_dir / p
    return p.absolute() if p.is_file() else None


#: mesh formats MuJoCo cannot read that trimesh can: converted to STL for a simulation (MeshPlanner's ``convert``)
MUJOCO_UNREADABLE = (".dae", ".ply", ".glb")


def _as_stl(source: Path) -> bytes:
    """``source`` (any mesh format trimesh reads, every part merged, scene transforms applied)
    as binary STL bytes; :class:`URDFError` when it holds no triangles or cannot be read."""
    import trimesh

    try:
        mesh = trimesh.load(str(source), force="mesh", skip_materials=True)
    except Exception as exc:
        raise URDFError(f"mesh '{source}': cannot be read to convert it for MuJoCo ({exc}).") from exc
    if not isinstance(mesh, trimesh.Trimesh) or not len(mesh.faces):
        raise URDFError(f"mesh '{source}': holds no triangles; MuJoCo needs a triangle mesh.")
    return mesh.export(file_type="stl")


def _safe_name(name: str, default: str = "mesh") -> str:
    cleaned = _SAFE.sub("_", name).lstrip(".")
    return cleaned or default


def _is_safe_relative(ref: str) -> bool:
    if not ref or "\\" in ref or ref.startswith("/") or re.match(r"^[A-Za-z]:", ref):
        return False
    parts = PurePosixPath(ref).parts
    return all(part not in ("..", ".", "") and _SAFE.sub("", part) == part for part in parts)


@dataclass
class PlannedFile:
    """One file to write: ``dest`` (absolute, inside the output folder) from ``source``.

    ``data`` holds rewritten content (an OBJ/MTL/DAE whose references changed); None means copy
    ``source`` byte for byte.
    """

    dest: Path
    source: Path
    data: bytes | None = None

    def digest(self) -> str:
        """sha256 of the bytes that will be written."""
        h = hashlib.sha256()
        if self.data is not None:
            h.update(self.data)
        else:
            with open(self.source, "rb") as fh:
                for chunk in iter(lambda: fh.read(1 << 20), b""):
                    h.update(chunk)
        return h.hexdigest()


class MeshPlanner:
    """Plans where each mesh (and its sidecar files) goes inside ``out_dir``; writes them later.

    Mesh file stems are unique across the whole output (MuJoCo's URDF importer names mesh assets
    by stem, so two different ``finger.obj`` would otherwise be merged into one asset).
    """

    def __init__(self, out_dir: Path, convert: Iterable[str] = ()) -> None:
        self.out_dir = Path(out_dir).absolute()
        #: lower-case extensions written as binary STL instead (MuJoCo reads only STL, OBJ and MSH)
        self.convert = frozenset(e.lower() for e in convert)
        self.files: dict[Path, PlannedFile] = {}
        self._by_key: dict[tuple[str, Path], str] = {}
        self._stems: set[str] = set()

    # -- planning -------------------------------------------------------------------------------
    def add_mesh(self, source: Path, folder: str) -> str:
        """Plan ``source`` into ``out_dir/folder``; return its path relative to ``out_dir``."""
        key = (folder, Path(os.path.realpath(source)))
        if key in self._by_key:
            return self._by_key[key]
        name = _safe_name(source.name)
        stem, ext = os.path.splitext(name)
        if stem.lower() in self._stems:
            tag = "_".join(PurePosixPath(folder).parts[1:]) or "mesh"
            base, n = f"{stem}_{_safe_name(tag)}", 1
            stem = base
            while stem.lower() in self._stems or (self.out_dir / folder / f"{stem}{ext}") in self.files:
                n += 1
                stem = f"{base}_{n}"
        self._stems.add(stem.lower())
        dest = self.out_dir / folder / f"{stem}{ext}"
        data = None
        lower = ext.lower()
        if lower in self.convert:
            dest = dest.with_suffix(".stl")
            data = _as_stl(source)
        elif lower == ".obj":
            data = self._plan_obj(source, dest.parent)
        elif lower == ".dae":
            data = self._plan_dae(source, dest.parent)
        self._put(PlannedFile(dest, source, data))
        rel = dest.relative_to(self.out_dir).as_posix()
        self._by_key[key] = rel
        return rel

    def add_file(self, source: Path, folder: str) -> str:
        """Plan a plain file (a texture named by a URDF ``<texture>``) into ``out_dir/folder``."""
        key = (folder, Path(os.path.realpath(source)))
        if key in self._by_key:
            return self._by_key[key]
        dest = self._free_dest(self.out_dir / folder / _safe_name(source.name), source)
        self._put(PlannedFile(dest, source))
        rel = dest.relative_to(self.out_dir).as_posix()
        self._by_key[key] = rel
        return rel

    def _put(self, planned: PlannedFile) -> None:
        try:
            planned.dest.relative_to(self.out_dir)
        except ValueError as exc:  # pragma: no cover - names are sanitised above
            raise AssemblyError(f"refusing to write '{planned.dest}' outside '{self.out_dir}'.") from exc
        self.files[planned.dest] = planned

    def _free_dest(self, dest: Path, source: Path) -> Path:
        """``dest`` if unused or planned from the same source, else ``stem_N.ext`` that is free."""
        real = Path(os.path.realpath(source))
        stem, ext = os.path.splitext(dest.name)
        cand, n = dest, 1
        while cand in self.files and Path(os.path.realpath(self.files[cand].source)) != real:
            n += 1
            cand = dest.with_name(f"{stem}_{n}{ext}")
        return cand

    def _sidecar(self, ref: str, src_dir: Path, dest_dir: Path, owner: Path) -> str | None:
        """Plan a file referenced as ``ref`` from a file in ``src_dir``; return the new reference."""
        src = (src_dir / unquote(ref)) if not os.path.isabs(ref) else Path(ref)
        if not src.is_file():
            # info, not warning: pybullet's Franka meshes name .mtl files they do not ship, and
            # the geometry is unaffected
            logger.info(
                "%s references '%s', which does not exist; the reference is dropped (the mesh "
                "geometry is unaffected, its material or texture is lost)", owner, ref
            )
            return None
        if _is_safe_relative(ref):
            dest = dest_dir / ref
        else:
            dest = dest_dir / _safe_name(Path(ref).name)
        dest = self._free_dest(dest, src)
        if dest not in self.files:
            data = self._plan_mtl(src, dest.parent) if dest.suffix.lower() == ".mtl" else None
            self._put(PlannedFile(dest, src, data))
        return dest.relative_to(dest_dir).as_posix()

    def _plan_obj(self, source: Path, dest_dir: Path) -> bytes | None:
        text = source.read_bytes().decode("utf-8", errors="surrogateescape")
        lines = text.splitlines(keepends=True)
        changed = False
        for i, line in enumerate(lines):
            tokens = line.split()
            if not tokens or tokens[0] != "mtllib":
                continue
            new_refs = []
            for ref in tokens[1:]:
                new = self._sidecar(ref, source.parent, dest_dir, source)
                if new is not None:
                    new_refs.append(new)
            if new_refs != tokens[1:]:
                changed = True
                lines[i] = ("mtllib " + " ".join(new_refs) + "\n") if new_refs else "\n"
        return "".join(lines).encode("utf-8", errors="surrogateescape") if changed else None

    def _plan_mtl(self, source: Path, dest_dir: Path) -> bytes | None:
        text = source.read_bytes().decode("utf-8", errors="surrogateescape")
        lines = text.splitlines(keepends=True)
        changed = False
        for i, line in enumerate(lines):
            tokens = line.split()
            if len(tokens) < 2 or tokens[0].lower() not in _MTL_TEXTURE_KEYS:
                continue
            ref = tokens[-1]
            new = self._sidecar(ref, source.parent, dest_dir, source)
            if new != ref:
                changed = True
                lines[i] = (" ".join(tokens[:-1] + [new]) + "\n") if new is not None else "\n"
        return "".join(lines).encode("utf-8", errors="surrogateescape") if changed else None

    def _plan_dae(self, source: Path, dest_dir: Path) -> bytes | None:
        from assembly.xmlio import parse_xml_bytes  # local: avoids a cycle at import time

        try:
            root = parse_xml_bytes(source.read_bytes(), str(source))
        except URDFError as exc:
            raise AssemblyError(f"COLLADA mesh {exc}") from exc
        changed = False
        for el in root.iter():
            if not isinstance(el.tag, str) or etree.QName(el).localname not in ("init_from", "ref"):
                continue
            ref = (el.text or "").strip()
            if not ref or ref.startswith("#") or "." not in ref or len(el):
                continue
            if etree.QName(el).localname == "init_from" and etree.QName(el.getparent()).localname != "image":
                continue
            local = ref[len("file://"):] if ref.startswith("file://") else ref
            new = self._sidecar(local, source.parent, dest_dir, source)
            if new != ref:
                changed = True
                el.text = new if new is not None else ""
        if not changed:
            return None
        return etree.tostring(root, xml_declaration=True, encoding="utf-8")

    # -- writing --------------------------------------------------------------------------------
    @staticmethod
    def _check_inside(real_out: Path, folder: Path, dest: Path) -> None:
        real = Path(os.path.realpath(folder))
        if real != real_out and real_out not in real.parents:
            raise AssemblyError(
                f"refusing to write '{dest}': its folder resolves to '{real}', outside the output "
                f"folder '{real_out}' (a symlink?); remove the link."
            )

    def write_all(self) -> None:
        """Write every planned file (temp file then rename), refusing any path outside ``out_dir``."""
        real_out = Path(os.path.realpath(self.out_dir))
        for planned in self.files.values():
            # check the deepest existing folder before creating anything, then the result
            existing = planned.dest.parent
            while not existing.exists() and existing != existing.parent:
                existing = existing.parent
            self._check_inside(real_out, existing, planned.dest)
            planned.dest.parent.mkdir(parents=True, exist_ok=True)
            self._check_inside(real_out, planned.dest.parent, planned.dest)
            fd, tmp = tempfile.mkstemp(dir=planned.dest.parent, prefix=f".{planned.dest.name}.", suffix=".tmp")
            try:
                with os.fdopen(fd, "wb") as fh:
                    if planned.data is not None:
                        fh.write(planned.data)
                    else:
                        with open(planned.source, "rb") as src:
                            shutil.copyfileobj(src, fh, 1 << 20)
                os.chmod(tmp, file_mode())  # as open() would create it, not mkstemp's 0o600
                os.replace(tmp, planned.dest)
            except BaseException:
                try:
                    os.unlink(tmp)
                except FileNotFoundError:
                    pass
                raise
