"""A small XML reader for untrusted robot descriptions: elements with line numbers, no DTD at all.

Why this and not ElementTree or defusedxml: ElementTree drops line numbers, which the error
messages need; defusedxml is a further dependency and its tree builders keep no line numbers
either. So this drives the standard library's ``xml.parsers.expat`` directly, which reports the
line and column of every start tag, and makes it safe by refusing what a URDF never needs:

- a ``<!DOCTYPE ...>`` is refused the moment expat reports it, before any entity declaration in
  it is read, so no entity is ever defined and none can be expanded ("billion laughs");
- an entity declaration or an external entity reference, should one reach a handler, is refused
  too, and parameter entities are never parsed, so no file (``/etc/passwd``) or URL is ever read;
- a document larger than ``MAX_DOCUMENT_BYTES`` is refused before parsing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

MAX_DOCUMENT_BYTES = 64 * 1024 * 1024  # far above any real URDF (they are kilobytes to a few megabytes)
READ_CHUNK_BYTES = 64 * 1024  # files are read in chunks, so a refused one costs no more memory than this


class XmlError(ValueError):
    """A document that is not well-formed XML or uses a refused feature; ``line`` and ``column`` are 1-based."""

    def __init__(self, message: str, line: int, column: int) -> None:
        self.message = message
        self.line = line
        self.column = column
        super().__init__(f"{line}:{column}: {message}")


@dataclass
class Element:
    """One XML element: tag, attributes, children in document order, and where its start tag is."""

    tag: str
    attrib: dict[str, str]
    line: int
    column: int
    children: list[Element] = field(default_factory=list)

    def find(self, tag: str) -> Element | None:
        """The first child with this tag, or None."""
        return next((child for child in self.children if child.tag == tag), None)

    def findall(self, tag: str) -> list[Element]:
        """Every child with this tag, in document order."""
        return [child for child in self.children if child.tag == tag]

    def iter(self) -> list[Element]:
        """This element and all its descendants, depth first in document order (no recursion: any depth)."""
        out: list[Element] = []
        stack = [self]
        while stack:
            element = stack.pop()
            out.append(element)
            stack.extend(reversed(element.children))
        return out


class _Refused(Exception):
    """Raised from an expat handler to stop parsing at a refused construct."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


def parse_bytes(data: bytes) -> Element:
    """The root element of an XML document, refusing DTDs and entities (see the module docstring)."""
    if len(data) > MAX_DOCUMENT_BYTES:
        raise XmlError(f"document of {len(data)} bytes is larger than the {MAX_DOCUMENT_BYTES} allowed", 1, 1)
    parser = expat.ParserCreate()
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list[Element] = []
    roots: list[Element] = []

    def start(tag: str, attrib: dict[str, str]) -> None:
        element = Element(tag, attrib, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)
        (stack[-1].children if stack else roots).append(element)
        stack.append(element)

    def end(_tag: str) -> None:
        stack.pop()

    def doctype(name: str, *_: object) -> None:
        raise _Refused(f"<!DOCTYPE {name}> refused: a URDF needs no DTD, and DTD entities are unsafe")

    def entity(name: str, *_: object) -> None:
        raise _Refused(f"entity declaration {name!r} refused")

    def external(*_: object) -> int:
        raise _Refused("external entity reference refused")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    parser.ExternalEntityRefHandler = external
    try:
        parser.Parse(data, True)
    except _Refused as refused:
        raise XmlError(refused.message, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1) from None
    except expat.ExpatError as error:
        raise XmlError(expat.errors.messages[error.code], error.lineno, error.offset + 1) from None
    return roots[0]


def parse_file(path: str | Path) -> Element:
    """The root element of an XML file (see ``parse_bytes``); stops reading past ``MAX_DOCUMENT_BYTES``."""
    chunks: list[bytes] = []
    size = 0
    with open(path, "rb") as stream:
        while size <= MAX_DOCUMENT_BYTES and (chunk := stream.read(READ_CHUNK_BYTES)):
            chunks.append(chunk)
            size += len(chunk)
    return parse_bytes(b"".join(chunks))
