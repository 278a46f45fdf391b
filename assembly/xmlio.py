"""Safe XML parsing and atomic file writing.

Parsing never expands entities and never touches the network: a document that declares entities
(the "billion laughs" attack and its relatives) is rejected before libxml2 sees its body.
Writing always goes to a temporary file in the destination folder, then ``os.replace``; the file
gets the mode ``open(path, "w")`` would give it (``0o666`` less the umask).
"""

from __future__ import annotations

import logging
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from lxml import etree

from assembly.errors import URDFError, XacroFileError

__all__ = [
    "parse_xml_bytes",
    "parse_xml_file",
    "to_lxml",
    "xml_bytes",
    "atomic_write_bytes",
    "file_mode",
]

logger = logging.getLogger(__name__)

# The internal DTD subset of a DOCTYPE, ``<!DOCTYPE name [ ... ]>``, is found by forward-only
# searches (see _doctype_subset): a pattern such as ``<!DOCTYPE[^\[>]*\[(.*?)\]\s*>`` rescans the
# rest of the input from every ``<!DOCTYPE``, quadratic time on a file of repeated openings.
_DOCTYPE = b"<!DOCTYPE"
_SUBSET_OPEN_OR_END = re.compile(rb"[\[>]")
_SUBSET_CLOSE = re.compile(rb"\]\s*>")


def _parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_blank_text=True,
        remove_comments=True,
        remove_pis=True,
    )


def _doctype_subset(data: bytes) -> bytes | None:
    r"""The internal subset of the first ``<!DOCTYPE name [ ... ]>`` of ``data`` (what the regex
    ``<!DOCTYPE[^\[>]*\[(.*?)\]\s*>`` finds first), or None; linear time: every search starts
    where the previous one ended."""
    pos = 0
    while True:
        start = data.find(_DOCTYPE, pos)
        if start < 0:
            return None
        delim = _SUBSET_OPEN_OR_END.search(data, start + len(_DOCTYPE))
        if delim is None:
            return None
        if delim.group() == b">":  # no subset; a DOCTYPE that starts before this '>' ends at it too
            pos = delim.end()
            continue
        close = _SUBSET_CLOSE.search(data, delim.end())  # none here: none after any later '[' either
        return None if close is None else data[delim.end():close.start()]


def _reject_entities(data: bytes, source: str) -> None:
    subset = _doctype_subset(data[: 1 << 20])
    if subset is not None and b"<!ENTITY" in subset:
        raise URDFError(
            f"{source}: the document declares XML entities in its DOCTYPE; entity expansion is "
            "disabled for safety (billion-laughs protection). Remove the <!DOCTYPE ...> block "
            "and write the values out."
        )


def parse_xml_bytes(data: bytes, source: str = "<bytes>") -> etree._Element:
    """Parse ``data`` into an lxml element without entity expansion or network access.

    Raises :class:`URDFError` (naming ``source``) for malformed XML or entity declarations.
    """
    _reject_entities(data, source)
    undeclared: list[str] = []
    try:
        tree = etree.ElementTree(etree.fromstring(data, parser=_parser()))
    except etree.XMLSyntaxError as exc:
        undeclared = _undeclared_prefixes(data) if "Namespace prefix" in str(exc) else []
        if not undeclared:
            raise URDFError(
                f"{source}: malformed XML ({exc}); fix the file so that it is well-formed XML."
            ) from exc
        try:
            tree = etree.ElementTree(etree.fromstring(_declare_prefixes(data, undeclared), parser=_parser()))
        except etree.XMLSyntaxError as exc2:
            raise URDFError(
                f"{source}: malformed XML ({exc2}); fix the file so that it is well-formed XML."
            ) from exc2
        _reject_xacro(tree.getroot(), source)
        _drop_namespaces(tree.getroot(), undeclared, source)
    _reject_xacro(tree.getroot(), source)
    dtd = tree.docinfo.internalDTD
    if dtd is not None and any(True for _ in dtd.iterentities()):
        raise URDFError(
            f"{source}: the document declares XML entities; entity expansion is disabled for "
            "safety. Remove the <!DOCTYPE ...> block."
        )
    root = tree.getroot()
    if any(isinstance(node, etree._Entity) for node in root.iter()):
        raise URDFError(
            f"{source}: the document uses XML entity references that are not expanded for "
            "safety; write the values out."
        )
    return root


# ``<\s*(?:/\s*)?``, not ``<\s*/?\s*``: two adjacent ``\s*`` split a run of blanks in quadratically many ways
_PREFIX_USE = re.compile(rb"<\s*(?:/\s*)?([A-Za-z_][\w.-]*):[A-Za-z_]|\s([A-Za-z_][\w.-]*):[A-Za-z_][\w.-]*\s*=")
_PREFIX_DECL = re.compile(rb"xmlns:([A-Za-z_][\w.-]*)\s*=")
_UNDECLARED_NS = "urn:graspkit:undeclared:"


def _undeclared_prefixes(data: bytes) -> list[str]:
    """Namespace prefixes used in ``data`` but never declared (``drake:``, ``gazebo`` tags)."""
    used = {(a or b).decode() for a, b in _PREFIX_USE.findall(data)}
    declared = {p.decode() for p in _PREFIX_DECL.findall(data)}
    return sorted(used - declared - {"xml", "xmlns"})


_START_TAG = re.compile(rb"<([A-Za-z_][\w.:-]*)")
_SKIPPED = ((b"<?", b"?>"), (b"<!--", b"-->"), (b"<!DOCTYPE", b">"))  # PIs, comments, the DOCTYPE


def _first_start_tag(data: bytes) -> re.Match[bytes] | None:
    r"""The first ``<name`` of ``data`` outside processing instructions, comments and the
    DOCTYPE, in linear time: each closer is searched forward from where it was last found
    (``re.sub(rb"<\?.*?\?>|...")`` rescans to the end from every unclosed ``<?``)."""
    found: dict[bytes, tuple[int, int]] = {}  # closer -> (searched from, found at or -1)

    def closer_at(closer: bytes, start: int) -> int:
        since, at = found.get(closer, (len(data) + 1, -1))
        if not (since <= start and (at < 0 or at >= start)):
            at = data.find(closer, start)
            found[closer] = (start, at)
        return at

    pos = 0
    while True:
        i = data.find(b"<", pos)
        if i < 0:
            return None
        opener = next((o for o in _SKIPPED if data.startswith(o[0], i)), None)
        if opener is None:
            m = _START_TAG.match(data, i)
            if m is not None:
                return m
            pos = i + 1
            continue
        end = closer_at(opener[1], i + len(opener[0]))
        pos = i + 1 if end < 0 else end + len(opener[1])


def _declare_prefixes(data: bytes, prefixes: list[str]) -> bytes:
    """``data`` with ``prefixes`` declared on its root element (a placeholder namespace each)."""
    m = _first_start_tag(data)
    if m is None:
        return data
    decl = b"".join(f' xmlns:{p}="{_UNDECLARED_NS}{p}"'.encode() for p in prefixes)
    return data[: m.end()] + decl + data[m.end():]


def xacro_macros(root: etree._Element) -> list[str]:
    """The xacro elements of a parsed document, as ``<xacro:NAME>`` (sorted, each once): those in
    xacro's namespace (``http://www.ros.org/wiki/xacro``, with or without ``www.``) or under an
    undeclared ``xacro:`` prefix; empty for a URDF (xacro's output keeps the namespace
    declaration and no such element)."""
    found = set()
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        q = etree.QName(el)
        ns = q.namespace or ""
        if ns.rstrip("/").endswith("ros.org/wiki/xacro") or ns == f"{_UNDECLARED_NS}xacro":
            found.add(f"<xacro:{q.localname}>")
    return sorted(found)


def _reject_xacro(root: etree._Element, source: str) -> None:
    """:class:`URDFError` for a xacro file that was not expanded: its macros would be ignored
    (a robot of its few plain links, the arm of ``<xacro:fr3_robot/>`` missing)."""
    macros = xacro_macros(root)
    if macros:
        raise XacroFileError(
            f"{source}: a xacro file, not a URDF: it uses {', '.join(macros[:4])}"
            + (f" and {len(macros) - 4} more" if len(macros) > 4 else "")
            + "; expand it first: `pip install xacro`, then `xacro FILE -o robot.urdf` (NAME:=VALUE sets its "
            "<xacro:arg>s; `$(find PKG)` needs PKG's folder on ROS_PACKAGE_PATH)"
        )


def _drop_namespaces(root: etree._Element, prefixes: list[str], source: str) -> None:
    """Remove the elements and attributes of the undeclared ``prefixes`` (yourdfpy and MuJoCo
    ignore them too), with one warning that names them."""
    spaces = {f"{_UNDECLARED_NS}{p}" for p in prefixes}
    dropped: list[str] = []
    for el in list(root.iter()):
        if not isinstance(el.tag, str):
            continue
        q = etree.QName(el)
        if q.namespace in spaces:
            dropped.append(f"<{q.namespace.rsplit(':', 1)[-1]}:{q.localname}>")
            parent = el.getparent()
            if parent is not None:
                parent.remove(el)
            continue
        for attr in list(el.attrib):
            qa = etree.QName(attr)
            if qa.namespace in spaces:
                dropped.append(f"{qa.namespace.rsplit(':', 1)[-1]}:{qa.localname}=")
                del el.attrib[attr]
    etree.cleanup_namespaces(root)
    logger.warning("%s: namespace prefix(es) %s are used but never declared; dropped %d element(s) and "
                   "attribute(s) of them (%s), as yourdfpy and MuJoCo ignore them", source, prefixes,
                   len(dropped), ", ".join(sorted(set(dropped))[:6]))


def parse_xml_file(path: str | os.PathLike[str]) -> etree._Element:
    """Read and safely parse the XML file at ``path``; :class:`URDFError` if missing or bad."""
    p = Path(path)
    if not p.is_file():
        raise URDFError(f"{p}: file not found (or not a regular file); check the path.")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise URDFError(f"{p}: cannot read the file ({exc}); check permissions.") from exc
    return parse_xml_bytes(data, str(p))


def to_lxml(element: ET.Element | etree._Element, source: str = "<element>") -> etree._Element:
    """Return an lxml copy of ``element`` (an ``xml.etree`` or lxml element), parsed safely."""
    if isinstance(element, etree._Element):
        return parse_xml_bytes(etree.tostring(element), source)
    if isinstance(element, ET.Element):
        return parse_xml_bytes(ET.tostring(element), source)
    raise URDFError(
        f"{source}: expected an xml.etree.ElementTree.Element or a URDF path, got "
        f"{type(element).__name__}."
    )


def xml_bytes(root: etree._Element) -> bytes:
    """Serialise ``root`` as pretty-printed UTF-8 XML with a declaration."""
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="utf-8")


def file_mode() -> int:
    """``0o666`` less the process's umask: the mode of a file created by ``open(path, "w")``.
    The umask is read from ``/proc/self/status`` where there is one (Linux), which changes
    nothing; elsewhere set and restored with ``os.umask``.  (``graspkit.fileio.current_umask``
    is the same; the packages do not import each other.)"""
    mask = None
    try:
        with open("/proc/self/status", "rb") as fh:
            for line in fh:
                if line.startswith(b"Umask:"):
                    mask = int(line.split()[1], 8)
                    break
    except (OSError, ValueError, IndexError):
        pass
    if mask is None:
        mask = os.umask(0o022)
        os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    The folder must exist. A reader never sees a half-written file at ``path``.
    """
    dest = Path(path)
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, file_mode())  # mkstemp's 0o600 would survive the rename
        os.replace(tmp, dest)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
