"""PyYAML's error messages in plain words, with what to change.

PyYAML names tokens (``<block mapping start>``) and parser states; a deck's author needs the
indentation, the bracket or the quote that is wrong. :func:`_plain_yaml` maps the messages met in
practice (and fuzzed, ``tests/unit/test_deck_fuzz.py``) to sentences; any other message keeps its
text with the token names replaced.
"""

from __future__ import annotations

import re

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
