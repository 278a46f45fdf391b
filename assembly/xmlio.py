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
    try:
        tree = etree.ElementTree(etree.fromstring(data, parser=_parser()))
    except etree.XMLSyntaxError as exc:
        raise URDFError(
            f"{source}: malformed XML ({exc}); fix the file so that it is well-formed XML."
        ) from exc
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
