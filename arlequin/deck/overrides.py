"""``--set KEY=VALUE`` overrides applied to the plain values of a deck before validation.

The value is YAML (``--set time.end=2e-5``, ``--set parts.bar.size=[0.1, 0.01, 0.01]``); the
key is a dotted path whose missing mappings and lists are created, ``len(list)`` appending an
item. Each path set is marked so that its problems report ``(--set)`` instead of a deck line.
"""

from __future__ import annotations

from arlequin.deck.errors import FROM_OVERRIDE, NO_VALUE, Issue
from arlequin.deck.reading import _SURROGATE, _parse
from arlequin.deck.source import _FAILED, _Source


def _apply_override(data, text: str, src: _Source):
    """``data`` with the override ``text`` (``KEY=VALUE``) applied; a bad one is an issue."""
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
    return _set_override(data, key, segments, value, src)


def _set_override(data: dict, key: str, segments: list[str], value, src: _Source):
    """Set ``value`` at the dotted path ``segments`` of ``data``, creating the mappings and
    lists on the way (index ``len(list)`` appends); a path through a value is an issue."""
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
