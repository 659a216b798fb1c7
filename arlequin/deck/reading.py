"""Deck text from a file, and YAML text to plain Python values with the line of every key path.

Reading a deck file refuses what is not UTF-8 text (a folder, a missing file, NUL bytes, UTF-16,
Latin-1) with the line and column of the first bad byte. Composing the YAML refuses nesting deeper
than :data:`MAX_YAML_DEPTH` and alias expansion beyond :data:`MAX_YAML_VALUES` values before
anything is built, so that an alias bomb never exhausts memory. Every YAML error becomes one
issue in plain words (:mod:`arlequin.deck.yaml_words`), never a traceback. Kept apart from
:mod:`arlequin.deck.load` so that the latter reads as the sequence of the load's stages.
"""

from __future__ import annotations

import codecs
import re
import unicodedata
from pathlib import Path

import yaml

from arlequin.deck.errors import NO_VALUE, DeckError, Issue
from arlequin.deck.source import _FAILED, _Source
from arlequin.deck.yaml_words import _plain_yaml

__all__ = ["MAX_DECK_BYTES", "MAX_YAML_DEPTH", "MAX_YAML_VALUES", "read_deck_text"]


#: Bounds on what one YAML text may compose to, aliases expanded: values (scalars, lists and
#: mappings) and nesting depth. A deck is a few hundred values nested about six deep; the bounds
#: refuse an alias bomb ("billion laughs") or a runaway nesting before anything is built from it.
MAX_YAML_VALUES = 1_000_000
MAX_YAML_DEPTH = 32
#: Largest deck file read (bytes): a deck is a few kB of text.
MAX_DECK_BYTES = 16 * 2**20


class _Refused(Exception):
    """YAML that is refused while it is composed (too deep, too many values once expanded)."""

    def __init__(self, rule: str, mark):
        super().__init__(rule)
        self.rule = rule
        self.mark = mark


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``30e-6`` and ``1e4`` as floats (YAML 1.2), not strings, and
    refuses a document that nests deeper than :data:`MAX_YAML_DEPTH` or that expands (aliases
    counted at every use) to more than :data:`MAX_YAML_VALUES` values, while composing it."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._measured: dict[int, tuple[int, int]] = {}  # id(collection node) -> (values, depth)

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _Refused(f"nests deeper than {MAX_YAML_DEPTH} levels", self.peek_event().start_mark)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if isinstance(node, yaml.CollectionNode) and id(node) not in self._measured:
            self._measure(node)
        return node

    def _measure(self, node) -> None:
        children = node.value if isinstance(node, yaml.SequenceNode) else [
            child for pair in node.value for child in pair
        ]
        # a child still being composed (a recursive alias) counts 1: the builder refuses it
        sizes = [self._measured.get(id(c), (1, 1)) for c in children]
        values = 1 + sum(v for v, _ in sizes)
        depth = 1 + max((d for _, d in sizes), default=0)
        if values > MAX_YAML_VALUES:
            raise _Refused(
                f"expands to more than {MAX_YAML_VALUES} values (an alias *name repeats all that "
                "its anchor &name holds, at every use)",
                node.start_mark,
            )
        if depth > MAX_YAML_DEPTH:
            raise _Refused(
                f"nests deeper than {MAX_YAML_DEPTH} levels once its aliases are expanded",
                node.start_mark,
            )
        self._measured[id(node)] = (values, depth)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)

_MAX_NODES = MAX_YAML_VALUES


# --------------------------------------------------------------------------------------------
# YAML -> plain values, with lines
# --------------------------------------------------------------------------------------------
class _Builder:
    def __init__(self, loader: _Loader, src: _Source, record: bool, path0: tuple = ()):
        self.loader = loader
        self.src = src
        self.record = record
        self.path0 = path0
        self.count = 0
        self.active: set[int] = set()

    def _issue(self, path: tuple, node, rule: str) -> None:
        if self.record:
            self.src.issues.append(
                Issue(".".join(map(str, path)), node.start_mark.line + 1, NO_VALUE, rule)
            )
        else:
            self.src.add(self.path0 + path, rule)

    def build(self, node, path: tuple = ()):
        self.count += 1
        if self.count > _MAX_NODES:
            raise _TooLarge
        if id(node) in self.active:
            self._issue(path, node, "recursive YAML alias")
            return None
        if isinstance(node, yaml.MappingNode):
            self.active.add(id(node))
            try:
                explicit = sum(1 for k, _ in node.value if k.tag != "tag:yaml.org,2002:merge")
                self.loader.flatten_mapping(node)
                merged = len(node.value) - explicit  # merged (<<) pairs come first
                result = {}
                explicit_keys: set[str] = set()
                for index, (key_node, value_node) in enumerate(node.value):
                    if not isinstance(key_node, yaml.ScalarNode):
                        self._issue(path, key_node, "a key must be a plain name")
                        continue
                    key = key_node.value
                    if _SURROGATE.search(key):
                        self._issue(path, key_node, _SURROGATE_RULE)
                        continue
                    child = path + (key,)
                    if index >= merged:
                        if key in explicit_keys:
                            self._issue(child, key_node, "duplicate key")
                            continue
                        explicit_keys.add(key)
                    if self.record:
                        self.src.lines[child] = key_node.start_mark.line + 1
                    result[key] = self.build(value_node, child)
                return result
            finally:
                self.active.discard(id(node))
        if isinstance(node, yaml.SequenceNode):
            self.active.add(id(node))
            try:
                items = []
                for i, item in enumerate(node.value):
                    child = path + (i,)
                    if self.record:
                        self.src.lines[child] = item.start_mark.line + 1
                    items.append(self.build(item, child))
                return items
            finally:
                self.active.discard(id(node))
        try:
            value = self.loader.construct_object(node)
        except (ValueError, OverflowError):
            # a timestamp that is no date (2001-13-45), an integer of more than 4300 digits:
            # keep the text, validation judges it
            return node.value
        if isinstance(value, int) and value.bit_length() > _MAX_INT_BITS:
            # 0x followed by thousands of digits: no number a deck means, and more than the 4300
            # decimal digits Python prints (validation messages show the text instead)
            return node.value
        if isinstance(value, str) and _SURROGATE.search(value):
            self._issue(path, node, _SURROGATE_RULE)
            return None
        if value is not None and not isinstance(value, (str, int, float, bool)):
            return node.value  # timestamps, binary...: keep the text, validation judges it
        return value


# "\ud800" in a double-quoted string: no character, and no text can be printed or written with it
_SURROGATE = re.compile("[\ud800-\udfff]")
_SURROGATE_RULE = "an escape \\uD800-\\uDFFF (a lone surrogate) is not a character"


_MAX_INT_BITS = 4096


class _TooLarge(Exception):
    pass


def _yaml_issue(exc: Exception, text: str) -> tuple[str, int | None, int | None]:
    """(rule, line, column) of a YAML error or a refused composition."""
    if isinstance(exc, _Refused):
        mark = exc.mark
        return f"invalid YAML: {exc.rule}", mark.line + 1, mark.column + 1
    if isinstance(exc, yaml.reader.ReaderError):
        # a character YAML does not allow (a control character, U+FFFE...)
        pos = max(0, min(int(exc.position), len(text)))
        line = text.count("\n", 0, pos) + 1
        column = pos - (text.rfind("\n", 0, pos) + 1) + 1
        code = exc.character if isinstance(exc.character, int) else ord(str(exc.character)[:1] or "?")
        char = chr(code) if 0 <= code < 0x110000 else "?"
        kind = "a control character" if unicodedata.category(char) == "Cc" else "not a character"
        return (f"invalid YAML: the character U+{code:04X} ({kind}) is not allowed in YAML text",
                line, column)
    problem = str(getattr(exc, "problem", None) or exc)
    context = str(getattr(exc, "context", None) or "")
    where = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    start = getattr(exc, "context_mark", None)
    if start is where:
        start = None
    rule = "invalid YAML: " + _plain_yaml(problem, context, where, start)
    if where is None:
        return rule, None, None
    return rule, where.line + 1, where.column + 1


def _parse(text: str, src: _Source, record: bool = True, path0: tuple = ()):
    """YAML text -> plain values; on a YAML error, one issue and ``_FAILED``."""
    loader = None
    try:
        loader = _Loader(text)  # the reader checks every character here
        node = loader.get_single_node()
        if node is None:
            return None
        if not record and isinstance(node, yaml.CollectionNode) and not node.flow_style:
            # `--set title=Run: 2` is meant as text, not as a block mapping
            return text.strip()
        return _Builder(loader, src, record, path0).build(node)
    except _TooLarge:
        rule, line, column = (
            f"invalid YAML: expands to more than {_MAX_NODES} values (aliases?)", None, None
        )
    except (yaml.YAMLError, _Refused) as exc:
        rule, line, column = _yaml_issue(exc, text)
    except RecursionError:  # pragma: no cover - the depth bound comes first
        rule, line, column = f"invalid YAML: nests deeper than {MAX_YAML_DEPTH} levels", None, None
    finally:
        if loader is not None:
            loader.dispose()
    if record:
        src.issues.append(Issue("", line, NO_VALUE, rule, column=column))
    else:
        src.add(path0, rule.replace("invalid YAML", "invalid value"))
    return _FAILED


_BOMS = (
    (codecs.BOM_UTF32_LE, "UTF-32"),  # before UTF-16: its mark starts with UTF-16's
    (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"),
    (codecs.BOM_UTF16_BE, "UTF-16"),
)


def _position(data: bytes, pos: int) -> tuple[int, int]:
    """1-based (line, column in characters) of byte offset ``pos`` of ``data``."""
    start = data.rfind(b"\n", 0, pos) + 1
    return data.count(b"\n", 0, pos) + 1, len(data[start:pos].decode("utf-8", "replace")) + 1


def read_deck_text(path: Path) -> str:
    """The text of deck file ``path``: UTF-8 (a UTF-8 byte order mark is allowed).

    Raises
    ------
    DeckError
        A missing file, a folder, a file that cannot be read or is larger than
        :data:`MAX_DECK_BYTES`, bytes that are not text (NUL), text in UTF-16 or UTF-32, or bytes
        that are not UTF-8 (the line and column of the first one).
    """

    shown = str(path).encode("utf-8", "backslashreplace").decode("utf-8")  # a name's bytes

    def refuse(rule: str, line: int | None = None, column: int | None = None):
        return DeckError([Issue("", line, NO_VALUE, f"{shown}: {rule}", column=column)])

    try:
        if path.is_dir():
            raise refuse("is a folder, not a deck file")
        with path.open("rb") as stream:
            data = stream.read(MAX_DECK_BYTES + 1)
    except FileNotFoundError:
        raise refuse("no such deck file") from None
    except ValueError:  # a NUL in the name
        raise refuse("not a file name") from None
    except OSError as exc:
        raise refuse(f"cannot read the deck file ({exc.strerror or exc})") from None
    if len(data) > MAX_DECK_BYTES:
        raise refuse(f"the file is larger than {MAX_DECK_BYTES // 2**20} MiB: not a deck")
    for bom, name in _BOMS:
        if data.startswith(bom):
            raise refuse(f"the file is {name} text: save it as UTF-8")
    nul = data.find(b"\0")
    if nul >= 0:
        raise refuse("the file holds NUL bytes: binary data (or UTF-16 text), not a YAML deck",
                     *_position(data, nul))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, column = _position(data, exc.start)
        raise refuse(f"the file is not UTF-8 text (byte 0x{data[exc.start]:02x}): save it as UTF-8",
                     line, column) from None
