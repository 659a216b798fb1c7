"""Read a deck: YAML with line numbers, ``--set`` overrides, and every problem collected at once.

Steps: compose the YAML (PyYAML nodes carry marks) into plain Python values while recording the
line of every key path; apply the ``KEY=VALUE`` overrides (their paths report ``(--set)``);
validate each section, and each item of a section, on its own so that one bad item does not
hide the others; check names across sections; refuse features that are not available yet.
Any problem raises one :class:`DeckError` listing them all. Nothing here evaluates deck text:
expressions go through :mod:`arlequin.deck.expr`.

Input that is not a deck ends the same way, never in a traceback: a missing file, a folder, a
file that is not UTF-8 text (NUL bytes, UTF-16, Latin-1) at its line and column, YAML syntax
errors told in plain words with line and column, YAML that nests deeper than
:data:`MAX_YAML_DEPTH` or expands (aliases) to more than :data:`MAX_YAML_VALUES` values, refused
while it is composed. Number ranges are the schema's (:data:`arlequin.deck.types.RANGES`).
"""

from __future__ import annotations

import codecs
import difflib
import functools
import hashlib
import re
import unicodedata
from collections.abc import Sequence
from pathlib import Path

import yaml
from pydantic import TypeAdapter, ValidationError

from arlequin.deck import schema
from arlequin.deck.errors import FROM_DECK, FROM_OVERRIDE, NO_VALUE, DeckError, Issue, UnitError
from arlequin.deck.schema import (
    FEATURE_NAMES,
    NOT_AVAILABLE_YET,
    ConstraintSpec,
    ContactSpec,
    CouplingSpec,
    Deck,
    InitialSpec,
    LoadSpec,
    OutputSpec,
    PartSpec,
    ReferenceSpec,
    TimeSpec,
)
from arlequin.deck.units import DIMENSIONS, to_si_any

__all__ = ["MAX_DECK_BYTES", "MAX_YAML_DEPTH", "MAX_YAML_VALUES", "SECTIONS", "load_deck", "load_deck_text", "read_deck_text"]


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

#: Top-level sections, in the order they are validated and written.
SECTIONS = (
    "title",
    "materials",
    "parts",
    "couplings",
    "initial",
    "constraints",
    "loads",
    "contacts",
    "time",
    "output",
    "reference",
)
_REQUIRED = ("materials", "parts", "time")
_LIST_SECTIONS = {
    "couplings": CouplingSpec,
    "initial": InitialSpec,
    "constraints": ConstraintSpec,
    "loads": LoadSpec,
    "contacts": ContactSpec,
}
_QUANTITY_DIMENSION = {
    "displacement": "length",
    "velocity": "velocity",
    "acceleration": "acceleration",
    "force": "force",
}
_MAX_NODES = MAX_YAML_VALUES
_FAILED = object()


class _Source:
    """Per-load bookkeeping: the line of each key path and the issues found so far."""

    def __init__(self) -> None:
        self.lines: dict[tuple, int | str] = {}
        self.issues: list[Issue] = []

    def locate(self, path: tuple) -> tuple[int | None, str]:
        for n in range(len(path), 0, -1):
            where = self.lines.get(path[:n])
            if where == FROM_OVERRIDE:
                return None, FROM_OVERRIDE
            if where is not None:
                return where, FROM_DECK
        return None, FROM_DECK

    def add(self, path: tuple, rule: str, value: object = NO_VALUE) -> None:
        line, origin = self.locate(path)
        issue = Issue(".".join(str(p) for p in path), line, value, rule, origin)
        if not any(i.path == issue.path and i.rule == issue.rule for i in self.issues):
            self.issues.append(issue)

    def mark_override(self, path: tuple) -> None:
        n = len(path)
        for key in [k for k in self.lines if k[:n] == path]:
            del self.lines[key]
        self.lines[path] = FROM_OVERRIDE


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


# PyYAML's token names, in words
_TOKENS = {
    "<block mapping start>": "a key",
    "<block sequence start>": "a list item '-'",
    "<block end>": "the end of the indented block",
    "<stream end>": "the end of the text",
    "<scalar>": "a value",
    "<alias>": "an alias (*name)",
    "<anchor>": "an anchor (&name)",
    "<tag>": "a tag (!name)",
    "<document start>": "a document start '---'",
    "<document end>": "a document end '...'",
    "<directive>": "a directive (%...)",
    "?": "a key",
    "-": "a list item '-'",
}
_FOUND = re.compile(r"(?:found|got) (<[a-z ]+>|'[^']*')")


def _words(token: str) -> str:
    return _TOKENS.get(token.strip("'"), _TOKENS.get(token, token))


def _plain_yaml(problem: str, context: str, where, start) -> str:
    """A PyYAML problem in plain words; ``where`` the problem's mark, ``start`` the mark where the
    construct that failed began (or None)."""
    found = _FOUND.search(problem)
    token = found.group(1) if found else ""
    if token.startswith("'<"):
        token = token[1:-1]  # PyYAML quotes some token names: '<stream end>'
    what = _words(token) if token else ""
    at = f" (line {start.line + 1})" if start is not None else ""
    if problem.startswith("expected <block end>"):
        if token in ("']'", "'}'"):
            return f"a closing {token} without its opening bracket"
        if "block mapping" in context and token in ("'-'", "<block sequence start>"):
            return ("a list item '-' among the keys of a mapping" + at + ": put the list under a "
                    "key, indented more than the key")
        if "block mapping" in context and start is not None:
            return (f"this line is indented to column {where.column + 1}, but the keys of its "
                    f"mapping{at} are at column {start.column + 1}: indent the keys of one "
                    "mapping alike")
        if start is not None:
            return (f"{what} where the list{at} expects another item '-' at column "
                    f"{start.column + 1}: check the indentation")
        return f"{what} where the indented block should end: check the indentation"
    if problem.startswith("expected ',' or ']'") or problem.startswith("expected ',' or '}'"):
        kind, opening, closing = (
            ("list", "[", "]") if "']'" in problem else ("mapping", "{", "}")
        )
        if token == "<stream end>":
            return f"the {kind} opened with '{opening}'{at} is not closed with '{closing}'"
        return (f"the {kind} opened with '{opening}'{at} expects ',' or '{closing}' here, found "
                f"{what} (a missing '{closing}' or ',')")
    if problem == "mapping values are not allowed here":
        return ("a ':' that cannot start a value here: quote a value that holds ': ' "
                "(\"a: b\"), or check this line's indentation")
    if problem.startswith("found character '\\t'"):
        return "a tab character: YAML indents with spaces only"
    if "that cannot start any token" in problem:
        char = problem.split("'")[1] if problem.count("'") >= 2 else "this character"
        return f"a value cannot start with '{char}': quote it"
    if problem == "found unexpected end of stream" and "quoted" in context:
        return f"the quoted string{at} is not closed"
    if problem.startswith("found unknown escape character"):
        return (f"unknown escape {problem.rsplit(' ', 1)[-1]} in a double-quoted string: use "
                "single quotes for text with backslashes")
    if problem.startswith("found undefined alias"):
        name = problem.rsplit(" ", 1)[-1].strip("'")
        return f"the alias *{name} names no anchor &{name} defined above it"
    if problem == "second occurrence" and "duplicate anchor" in context:
        return f"{context.split(';')[0].replace('found duplicate', 'the')} is defined twice{at}"
    if problem == "but found another document":
        return "a second document ('---'): a deck is one YAML document"
    if problem.startswith("could not determine a constructor for the tag"):
        tag = problem.split("'")[1] if problem.count("'") >= 2 else "this tag"
        tag = tag.replace("tag:yaml.org,2002:", "!!")
        return f"the tag {tag} is not allowed: a deck holds text, numbers, lists and mappings"
    if problem == "sequence entries are not allowed here":
        return "a list item '-' cannot start here: start the list on its own line under its key"
    if problem == "could not find expected ':'":
        return f"a key without its ':'{at}"
    if problem.startswith("expected the node content"):
        return f"a value is expected here, found {what}"
    text = problem
    for name, words in _TOKENS.items():
        if name.startswith("<"):
            text = text.replace(f"'{name}'", words).replace(name, words)
    return text + (f" ({context})" if context else "")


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


# --------------------------------------------------------------------------------------------
# Overrides
# --------------------------------------------------------------------------------------------
def _apply_override(data, text: str, src: _Source):
    if _SURROGATE.search(text):
        # bytes of the command line that are not UTF-8 (Python keeps them as lone surrogates)
        shown = text.partition("=")[0].encode("utf-8", "backslashreplace").decode("utf-8")
        src.issues.append(Issue(shown, None, NO_VALUE, "an override must be UTF-8 text", FROM_OVERRIDE))
        return data
    key, sep, value_text = text.partition("=")
    key = key.strip()
    segments = key.split(".") if key else []
    if not sep or not segments or any(s.strip() == "" for s in segments):
        src.issues.append(
            Issue(
                key or text,
                None,
                text,
                "an override must be KEY=VALUE with a dotted key path",
                FROM_OVERRIDE,
            )
        )
        return data
    segments = [s.strip() for s in segments]
    path_str = tuple(int(s) if s.isdigit() else s for s in segments)
    src.mark_override(path_str)
    value = _parse(value_text, src, record=False, path0=path_str)
    if value is _FAILED:
        return data
    if data is None:
        data = {}
    if not isinstance(data, dict):
        return data  # the deck itself is not a mapping: already an issue
    node = data
    path: tuple = ()
    for i, seg in enumerate(segments):
        last = i == len(segments) - 1
        if isinstance(node, dict):
            step: str | int = seg
            if last:
                node[seg] = value
            elif not isinstance(node.get(seg), (dict, list)):
                if seg in node and node[seg] is not None:
                    src.mark_override(path + (seg,))
                    src.add(
                        path + (seg,),
                        f"cannot set {key}: {'.'.join(map(str, path + (seg,)))} "
                        "is a value, not a mapping or a list",
                    )
                    return data
                node[seg] = [] if segments[i + 1].isdigit() else {}
                src.mark_override(path + (seg,))
        elif isinstance(node, list):
            if not seg.isdigit():
                src.mark_override(path + (seg,))
                where = ".".join(map(str, path)) or "deck"
                src.add(path + (seg,), f"{where} is a list: use an item index 0..{len(node)}")
                return data
            step = int(seg)
            if step > len(node):
                src.mark_override(path + (step,))
                src.add(
                    path + (step,),
                    f"no such list item (the list has {len(node)} items; "
                    f"index {len(node)} appends one)",
                )
                return data
            if step == len(node):
                node.append(value if last else ([] if segments[i + 1].isdigit() else {}))
                if not last:
                    src.mark_override(path + (step,))
            elif last:
                node[step] = value
            elif not isinstance(node[step], (dict, list)):
                src.mark_override(path + (step,))
                src.add(path + (step,), f"cannot set {key}: the item is a value, not a mapping")
                return data
        else:  # pragma: no cover - containers are created above
            return data
        path = path + (step,)
        if not last:
            node = node[step]
    src.mark_override(path)
    return data


# --------------------------------------------------------------------------------------------
# Validation errors -> issues
# --------------------------------------------------------------------------------------------
def _strip_tags(loc: tuple) -> tuple:
    return tuple(p for p in loc if not (isinstance(p, str) and p.startswith("@")))


def _member(root, loc: tuple) -> tuple[str, str, tuple[str, ...]] | None:
    """``(key, value, all values)`` when ``loc`` is a key of one member of the tagged union
    ``root`` (a part of kind ``value``, a material of model ``value``), else None."""
    union = schema.union_choices(root)
    if union is None or len(loc) != 2 or not str(loc[0]).startswith("@"):
        return None
    key, values = union
    return key, str(loc[0])[1:], values


def _unknown_key_rule(root, loc: tuple) -> str:
    member = _member(root, loc)
    if member is not None:
        # a key of other members of the union: say which (`beta` on an elastic material)
        key, own, values = member
        others = [v for v in values if v != own and loc[1] in schema.allowed_keys(root, ("@" + v,))]
        if others:
            return f"only for {key} {' | '.join(others)}"
    allowed = schema.allowed_keys(root, loc[:-1])
    if not allowed:
        return "unknown key"
    close = difflib.get_close_matches(str(loc[-1]), allowed, n=1, cutoff=0.6)
    if close:
        return f"unknown key (did you mean {close[0]}?)"
    return f"unknown key (allowed: {', '.join(allowed)})"


def _missing_key_rule(root, loc: tuple) -> str:
    member = _member(root, loc)
    if member is not None:
        # a key that only some members of the union require: say whose (`young` of an elastic)
        key, own, values = member
        if not all(loc[1] in schema.allowed_keys(root, ("@" + v,)) for v in values):
            return f"required key missing (for {key} {own})"
    return "required key missing"


def _translate(exc: ValidationError, root, prefix: tuple, src: _Source) -> None:
    union = schema.union_choices(root)
    for err in exc.errors(include_url=False):
        raw_loc = tuple(err["loc"])
        loc = prefix + _strip_tags(raw_loc)
        kind = err["type"]
        ctx = err.get("ctx") or {}
        value = err.get("input", NO_VALUE)
        if kind == "deck":
            for sub, rule, bad in ctx["issues"]:
                src.add(loc + tuple(sub), rule, bad)
        elif kind == "missing":
            src.add(loc, _missing_key_rule(root, raw_loc))
        elif kind == "extra_forbidden":
            src.add(loc, _unknown_key_rule(root, raw_loc))
        elif kind in ("model_type", "model_attributes_type", "dict_type", "mapping_type"):
            src.add(loc, "must be a mapping", value)
        elif kind in ("tuple_type", "list_type", "iterable_type"):
            src.add(loc, "must be a list", value)
        elif kind in ("union_tag_invalid", "union_tag_not_found") and union is not None:
            key, values = union
            options = " | ".join(values)
            if isinstance(value, dict) and key in value:
                src.add(loc + (key,), f"must be one of {options}", value[key])
            elif isinstance(value, dict):
                src.add(loc + (key,), f"required key missing ({options})")
            else:
                src.add(loc, "must be a mapping", value)
        elif kind in ("too_short", "too_long"):
            src.add(loc, "has the wrong number of items", value)
        elif kind == "literal_error":
            expected = str(ctx.get("expected", "")).replace("'", "").replace(" or ", " | ")
            src.add(loc, f"must be one of {expected.replace(', ', ' | ')}", value)
        else:
            src.add(loc, err["msg"][:1].lower() + err["msg"][1:], value)


@functools.cache
def _adapter(root) -> TypeAdapter:
    """The validator of deck type ``root`` (a section model, PartSpec, the material union)."""
    return TypeAdapter(root)


def _validate(root, value, prefix: tuple, context: dict, src: _Source):
    try:
        return _adapter(root).validate_python(value, context=context)
    except ValidationError as exc:
        _translate(exc, root, prefix, src)
        return _FAILED


# --------------------------------------------------------------------------------------------
# Cross-section checks (on the raw values, so that they run even where a section failed)
# --------------------------------------------------------------------------------------------
def _get(data, *keys):
    for key in keys:
        if isinstance(data, dict) and isinstance(key, str):
            data = data.get(key)
        elif isinstance(data, list) and isinstance(key, int) and 0 <= key < len(data):
            data = data[key]
        else:
            return None
    return data


def _items(value) -> list:
    return list(enumerate(value)) if isinstance(value, list) else []


def _mapping(value) -> dict:
    return value if isinstance(value, dict) else {}


def _known(names) -> str:
    return ", ".join(sorted(names)) or "none"


class _Quiet:
    """Adds an issue only where validation found none at the same path (no double reports)."""

    def __init__(self, src: _Source):
        self.src = src
        self.taken = {issue.path for issue in src.issues}

    def add(self, path: tuple, rule: str, value: object = NO_VALUE) -> None:
        if ".".join(map(str, path)) not in self.taken:
            self.src.add(path, rule, value)


def _cross_check(data: dict, validated: dict, src_: _Source) -> None:
    src = _Quiet(src_)
    materials = _mapping(data.get("materials"))
    parts = _mapping(data.get("parts"))
    kinds = {n: _get(p, "kind") for n, p in parts.items()}

    def check_part_names(path: tuple, names) -> None:
        for j, name in _items(names):
            if isinstance(name, str) and name not in parts:
                src.add(path + (j,), f"unknown part (parts: {_known(parts)})", name)

    def check_part_name(path: tuple, name, kind: str | None = None) -> None:
        if not isinstance(name, str):
            return
        if name not in parts:
            src.add(path, f"unknown part (parts: {_known(parts)})", name)
        elif kind is not None and kinds.get(name) != kind:
            src.add(path, f"must name a {kind} part", name)

    for name, part in parts.items():
        material = _get(part, "material")
        if not isinstance(material, str):
            continue
        if material not in materials:
            src.add(
                ("parts", name, "material"),
                f"unknown material (materials: {_known(materials)})",
                material,
            )
            continue
        model = _get(materials[material], "model")
        kind = kinds[name]
        if kind == "rigid" and isinstance(model, str) and model != "rigid":
            src.add(
                ("parts", name, "material"),
                f"a rigid part needs a material of model rigid ({material} is {model})",
                material,
            )
        if kind in ("fe", "sph") and model == "rigid":
            src.add(
                ("parts", name, "material"),
                f"model rigid is only for rigid parts ({name} is {kind})",
                material,
            )
        if kind == "fe" and model == "mazars":
            # METHOD.md section 6: the FE zone never damages; damage belongs in the SPH zone
            src.add(
                ("parts", name, "material"),
                f"an fe part stays elastic: model mazars is only for sph parts ({material} is mazars)",
                material,
            )

    def check_pair_kinds(path, names, pair, rule):
        """A two-part list whose kinds must be ``pair`` (sorted)."""
        if (
            isinstance(names, list)
            and len(names) == 2
            and all(isinstance(n, str) and kinds.get(n) in schema.PART_KINDS for n in names)
            and sorted(str(kinds[n]) for n in names) != list(pair)
        ):
            src.add(path, rule, [kinds[n] for n in names])

    for i, coupling in _items(data.get("couplings")):
        names = _get(coupling, "parts")
        check_part_names(("couplings", i, "parts"), names)
        check_pair_kinds(("couplings", i, "parts"), names, ("fe", "sph"), "must couple one fe part and one sph part")

    for section in ("initial", "constraints", "loads", "contacts"):
        for i, item in _items(data.get(section)):
            check_part_names((section, i, "parts"), _get(item, "parts"))
    for i, contact in _items(data.get("contacts")):
        check_pair_kinds(("contacts", i, "parts"), _get(contact, "parts"), ("rigid", "sph"),
                         "must pair one rigid part and one sph part (the only contact built so far)")

    output = _mapping(data.get("output"))
    probes = {}
    for i, probe in _items(output.get("probes")):
        name = _get(probe, "name")
        if isinstance(name, str):
            if name in probes:
                src.add(("output", "probes", i, "name"), "duplicate probe name", name)
            probes.setdefault(name, probe)
        check_part_name(("output", "probes", i, "part"), _get(probe, "part"))
    for i, extremum in _items(output.get("extrema")):
        name = _get(extremum, "probe")
        if isinstance(name, str) and name not in probes:
            src.add(
                ("output", "extrema", i, "probe"), f"unknown probe (probes: {_known(probes)})", name
            )
    crater = _mapping(output.get("crater"))
    check_part_name(("output", "crater", "target"), crater.get("target"), "sph")
    check_part_name(("output", "crater", "projectile"), crater.get("projectile"), "rigid")
    face = crater.get("face")
    if isinstance(face, dict) and "plane" not in face:
        src.add(("output", "crater", "face"), "must be a plane selection (the struck face)")
    if _get(data, "reference", "crater") is not None and _get(data, "output", "crater") is None:
        src.add(("reference", "crater"), "needs output.crater (the figures it is compared with)")

    for name, entries in _mapping(_get(data, "reference", "extrema")).items():
        if name not in probes:
            src.add(("reference", "extrema", name), f"unknown probe (probes: {_known(probes)})")
            continue
        quantity = _get(probes[name], "quantity")
        dimension = _QUANTITY_DIMENSION.get(quantity) if isinstance(quantity, str) else None
        for k, entry in _items(entries):
            raw = _get(entry, "value")
            try:
                found = to_si_any(raw)[1]
            except UnitError:
                continue  # reported by validation
            if dimension is not None and found not in ("dimensionless", dimension):
                src.add(
                    ("reference", "extrema", name, k, "value"),
                    f"must be {DIMENSIONS[dimension][1]} (probe {name} measures "
                    f"{_get(probes[name], 'quantity')})",
                    raw,
                )

    time = validated.get("time")
    out = validated.get("output")
    if isinstance(time, TimeSpec) and isinstance(out, OutputSpec) and out.fields is not None:
        if out.fields.every is not None and out.fields.every > time.end:
            src.add(
                ("output", "fields", "every"),
                f"must be <= time.end ({time.end:g})",
                out.fields.every,
            )


def _check_available(data: dict, src: _Source) -> None:
    def gate(feature: str, path: tuple) -> None:
        if feature in NOT_AVAILABLE_YET:
            src.add(path, f"not available yet: {FEATURE_NAMES[feature]} lands with a later issue")

    for i, contact in _items(data.get("contacts")):
        try:
            friction = float(_get(contact, "friction") or 0.0)
        except (TypeError, ValueError, OverflowError):
            continue  # reported by validation
        if friction > 0.0:
            gate("friction", ("contacts", i, "friction"))


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------
def _validate_sections(data: dict, base_dir: Path, src: _Source) -> dict:
    validated: dict = {}
    for key in data:
        if key not in SECTIONS:
            close = difflib.get_close_matches(key, SECTIONS, n=1)
            hint = f"did you mean {close[0]}?" if close else f"allowed: {', '.join(SECTIONS)}"
            src.add((key,), f"unknown key ({hint})")
    for key in _REQUIRED:
        if data.get(key) is None:
            src.add((key,), "required key missing")

    context: dict = {"base_dir": base_dir, "time_end": None}
    if data.get("time") is not None:
        time = _validate(TimeSpec, data["time"], ("time",), context, src)
        if time is not _FAILED:
            validated["time"] = time
            context["time_end"] = time.end

    validated["title"] = ""
    if data.get("title") is not None:
        title = _validate(schema.Text, data["title"], ("title",), context, src)
        validated["title"] = title if title is not _FAILED else ""

    for key, spec in (("materials", schema.material_spec()), ("parts", PartSpec)):
        raw = data.get(key)
        if raw is None:
            continue
        if not isinstance(raw, dict):
            src.add((key,), "must be a mapping of names", raw)
            continue
        if not raw:
            src.add((key,), "must not be empty")
        entries = {}
        for name, value in raw.items():
            result = _validate(spec, value, (key, name), context, src)
            if result is not _FAILED:
                entries[name] = result
        validated[key] = entries

    for key, spec in _LIST_SECTIONS.items():
        raw = data.get(key)
        items = []
        if raw is not None and not isinstance(raw, list):
            src.add((key,), "must be a list", raw)
        for i, value in _items(raw):
            result = _validate(spec, value, (key, i), context, src)
            if result is not _FAILED:
                items.append(result)
        validated[key] = tuple(items)

    raw_output = data.get("output")
    output = _validate(
        OutputSpec, {} if raw_output is None else raw_output, ("output",), context, src
    )
    if output is not _FAILED:
        validated["output"] = output
    validated["reference"] = None
    if data.get("reference") is not None:
        reference = _validate(ReferenceSpec, data["reference"], ("reference",), context, src)
        if reference is not _FAILED:
            validated["reference"] = reference
    return validated


def _sort_key(item: tuple[int, Issue]):
    index, issue = item
    return (issue.origin == FROM_OVERRIDE, issue.line is None, issue.line or 0, index)


def _load(
    text: str, base_dir: Path, overrides: Sequence[str], name: str, path: Path | None
) -> Deck:
    if isinstance(overrides, str):
        overrides = (overrides,)
    overrides = tuple(overrides)
    src = _Source()
    data = _parse(text, src)
    if data is not _FAILED:
        for override in overrides:
            data = _apply_override(data, str(override), src)
        if data is None:
            src.add((), "the deck is empty")
        elif not isinstance(data, dict):
            src.add(
                (), "the deck must be a mapping of sections (title, materials, parts, ...)", data
            )
        else:
            validated = _validate_sections(data, base_dir, src)
            _cross_check(data, validated, src)
            _check_available(data, src)
    if src.issues:
        raise DeckError(issue for _, issue in sorted(enumerate(src.issues), key=_sort_key))

    kinds = {n: p.kind for n, p in validated["parts"].items()}
    return Deck(
        title=validated["title"],
        materials=validated["materials"],
        parts=validated["parts"],
        couplings=tuple(c.with_default_weights(kinds) for c in validated["couplings"]),
        initial=validated["initial"],
        constraints=validated["constraints"],
        loads=validated["loads"],
        contacts=validated["contacts"],
        time=validated["time"],
        output=validated["output"],
        reference=validated["reference"],
        text=text,
        path=path,
        base_dir=base_dir,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
        overrides=overrides,
        name=name,
        key_lines={".".join(map(str, k)): v for k, v in src.lines.items()},
    )


def load_deck_text(
    text: str, base_dir: Path, overrides: Sequence[str] = (), name: str = "deck"
) -> Deck:
    """Validate deck ``text``; relative file paths in it are resolved against ``base_dir``.

    Raises
    ------
    DeckError
        Listing every problem (YAML syntax, schema, cross-section names, unavailable features).
    """
    return _load(text, Path(base_dir).resolve(), overrides, name, None)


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


def load_deck(path: str | Path, overrides: Sequence[str] = ()) -> Deck:
    """Read and validate the deck file ``path``, after applying ``KEY=VALUE`` ``overrides``."""
    path = Path(path)
    text = read_deck_text(path)
    resolved = path.resolve()
    return _load(text, resolved.parent, overrides, path.stem, resolved)
