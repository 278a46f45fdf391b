"""Safe XML parsing and atomic file writing.

Parsing never expands entities and never touches the network: a document that declares entities
(the "billion laughs" attack and its relatives) is rejected before libxml2 sees its body.
Writing always goes to a temporary file in the destination folder, then ``os.replace``.
"""

from __future__ import annotations

import logging
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from lxml import etree

from assembly.errors import URDFError

__all__ = [
    "parse_xml_bytes",
    "parse_xml_file",
    "to_lxml",
    "xml_bytes",
    "atomic_write_bytes",
]

logger = logging.getLogger(__name__)

# The internal DTD subset of a DOCTYPE: ``<!DOCTYPE name [ ... ]>``.
_DOCTYPE_SUBSET = re.compile(rb"<!DOCTYPE[^\[>]*\[(.*?)\]\s*>", re.DOTALL)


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


def _reject_entities(data: bytes, source: str) -> None:
    match = _DOCTYPE_SUBSET.search(data[: 1 << 20])
    if match is not None and b"<!ENTITY" in match.group(1):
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
        _drop_namespaces(tree.getroot(), undeclared, source)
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


_PREFIX_USE = re.compile(rb"<\s*/?\s*([A-Za-z_][\w.-]*):[A-Za-z_]|\s([A-Za-z_][\w.-]*):[A-Za-z_][\w.-]*\s*=")
_PREFIX_DECL = re.compile(rb"xmlns:([A-Za-z_][\w.-]*)\s*=")
_UNDECLARED_NS = "urn:graspkit:undeclared:"


def _undeclared_prefixes(data: bytes) -> list[str]:
    """Namespace prefixes used in ``data`` but never declared (``drake:``, ``gazebo`` tags)."""
    used = {(a or b).decode() for a, b in _PREFIX_USE.findall(data)}
    declared = {p.decode() for p in _PREFIX_DECL.findall(data)}
    return sorted(used - declared - {"xml", "xmlns"})


def _declare_prefixes(data: bytes, prefixes: list[str]) -> bytes:
    """``data`` with ``prefixes`` declared on its root element (a placeholder namespace each)."""
    m = re.search(rb"<([A-Za-z_][\w.:-]*)", re.sub(rb"<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>", lambda x: b" " * len(x.group()),
                                                 data, flags=re.S))
    if m is None:
        return data
    decl = b"".join(f' xmlns:{p}="{_UNDECLARED_NS}{p}"'.encode() for p in prefixes)
    return data[: m.end()] + decl + data[m.end():]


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


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    The folder must exist. A reader never sees a half-written file at ``path``.
    """
    dest = Path(path)
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, dest)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
