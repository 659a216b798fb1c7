"""Validation errors of pydantic turned into deck issues at their key paths, in a deck's words.

Each section (and each item of a list section) is validated on its own by :func:`_validate`, so
that one bad item does not hide the others; :func:`_translate` rewrites pydantic's error kinds
("extra_forbidden", "union_tag_invalid"...) as rules a deck's author reads ("unknown key (did you
mean young?)", "only for model mazars"), dropping the union tags (``@elastic``) from the paths.
"""

from __future__ import annotations

import difflib
import functools

from pydantic import TypeAdapter, ValidationError

from arlequin.deck import schema
from arlequin.deck.errors import NO_VALUE
from arlequin.deck.source import _FAILED, _Source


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
