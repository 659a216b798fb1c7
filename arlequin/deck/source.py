"""Per-load bookkeeping shared by the deck reader's stages: the line of every key path and the
issues found so far.

Reading the YAML records lines, overrides mark the paths they set, validation and the checks
across sections add issues; each stage gets the one :class:`_Source` of a load so that every
problem is reported at once, at its line, in :func:`arlequin.deck.load.load_deck`.
"""

from __future__ import annotations

from arlequin.deck.errors import FROM_DECK, FROM_OVERRIDE, NO_VALUE, Issue

#: What a stage returns for a value it could not read or validate (the issue is already added).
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
