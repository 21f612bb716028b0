"""TOML text to a dict, with a parse error that names the key path of the statement it is in.

``tomllib`` reports where it stopped by line and column (or "at end of
document"), and a key given twice as "Cannot overwrite a value", without
the key.  :func:`loads` finds the statement that fails -- the shortest
prefix of whole lines, from the line tomllib names, that fails the same
way ends with it; the longest prefix before that which parses starts it --
and names it as the rest of the validator does: ``particles[1].radius_m``
(the nearest table header above gives the table; for ``[[particles]]``
the index is the number of entries the prefix through it holds).  Only
an error is this slow (a few parses of prefixes).

Everything ``tomllib`` can raise on text is caught here: its decode
error, ``ValueError`` for an integer of more than 4300 digits (Python's
limit on converting digits) and ``RecursionError`` for arrays or inline
tables nested a few hundred deep.
"""

from __future__ import annotations

import re
import tomllib

# What tomllib raises on bad text (besides its own error): see the module docstring.
PARSE_ERRORS = (tomllib.TOMLDecodeError, ValueError, RecursionError)

# Beyond this many lines the statement is not searched for (each try parses a prefix).
MAX_LINES_SEARCHED = 5000

_POSITION = re.compile(r"\s*\((at line (\d+), column (\d+)|at end of document)\)\s*$")
# a dotted key of bare keys, the only kind named in a message (a malformed one is not named)
_DOTTED = r"[A-Za-z0-9_-]+(?:\s*\.\s*[A-Za-z0-9_-]+)*"
_ARRAY_HEADER = re.compile(rf"^\s*\[\[\s*({_DOTTED})\s*\]\]\s*(?:#.*)?$")
_TABLE_HEADER = re.compile(rf"^\s*\[\s*({_DOTTED})\s*\]\s*(?:#.*)?$")
_KEY = re.compile(rf"^\s*({_DOTTED})\s*=")

_DUPLICATE_MESSAGES = ("Cannot overwrite a value", "Cannot declare", "Cannot mutate immutable namespace",
                       "Duplicate inline table key")


class TomlSyntaxError(ValueError):
    """Text that is not valid TOML: ``key_path`` of the statement ("" if none), ``message`` why."""

    def __init__(self, key_path: str, message: str):
        self.key_path = key_path
        self.message = message
        super().__init__(f"{key_path}: {message}" if key_path else message)


def loads(text: str) -> dict:
    """Parse TOML ``text``; raise :class:`TomlSyntaxError` naming the failing statement."""
    try:
        return tomllib.loads(text)
    except PARSE_ERRORS as error:
        raise _syntax_error(text, error) from None


def _without_position(error: BaseException) -> str:
    return _POSITION.sub("", str(error))


def _same_failure(a: BaseException, b: BaseException) -> bool:
    return type(a) is type(b) and _without_position(a) == _without_position(b)


def _parses(text: str) -> BaseException | None:
    try:
        tomllib.loads(text)
    except PARSE_ERRORS as error:
        return error
    return None


def _failing_statement(lines: list[str], error: BaseException, line: int | None) -> tuple[int, int] | None:
    """(first line, end line), 0-based and end exclusive, of the statement that fails as ``error`` did.

    ``line`` (1-based), where tomllib stopped, lies inside the statement or
    at its end, so the search for its end starts there; its start is the
    longest prefix before the end that parses.
    """
    first_end = line if line is not None and line <= len(lines) else 1
    for end in range(first_end, min(len(lines), MAX_LINES_SEARCHED) + 1):
        failure = _parses("\n".join(lines[:end]))
        if failure is not None and _same_failure(failure, error):
            break
    else:
        return None
    for start in range(end - 1, -1, -1):
        if _parses("\n".join(lines[:start])) is None:
            return start, end
    return None


def _is_header(lines: list[str], number: int) -> bool:
    """A header-looking line that is a header (not a line inside a multi-line array or string)."""
    return (_parses("\n".join(lines[:number])) is None
            and _parses("\n".join(lines[:number + 1])) is None)


def _header_path(lines: list[str], number: int) -> str:
    """The key path of the table that the header at line ``number`` opens (arrays indexed)."""
    array = _ARRAY_HEADER.match(lines[number])
    name = re.sub(r"\s*\.\s*", ".", (array or _TABLE_HEADER.match(lines[number])).group(1))
    if not array:
        return name
    # the prefix through this header holds the entries so far: the last one is this one
    node = tomllib.loads("\n".join(lines[:number + 1]))
    try:
        *parents, last = name.split(".")
        for part in parents:
            node = node[part]
            node = node[-1] if isinstance(node, list) else node
        return f"{name}[{len(node[last]) - 1}]"
    except (KeyError, TypeError, IndexError):
        return name


def _table_path(lines: list[str], before: int) -> str:
    """The key path of the table that line ``before`` is in: the nearest header above it."""
    for number in range(before - 1, -1, -1):
        if (_ARRAY_HEADER.match(lines[number]) or _TABLE_HEADER.match(lines[number])) \
                and _is_header(lines, number):
            return _header_path(lines, number)
    return ""


def _statement_key_path(lines: list[str], first: int, end: int) -> str:
    for number in range(first, end):
        line = lines[number]
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        if _ARRAY_HEADER.match(line) or _TABLE_HEADER.match(line):
            # the header itself fails (a table declared twice): name the table it declares
            return re.sub(r"\s*\.\s*", ".", (_ARRAY_HEADER.match(line) or _TABLE_HEADER.match(line)).group(1))
        key = _KEY.match(line)
        table = _table_path(lines, number)
        if not key:
            return table
        name = re.sub(r"\s*\.\s*", ".", key.group(1))
        return f"{table}.{name}" if table else name
    return _table_path(lines, first)


def _syntax_error(text: str, error: BaseException) -> TomlSyntaxError:
    lines = text.split("\n")
    position = _POSITION.search(str(error))
    line = int(position.group(2)) if position and position.group(2) else None
    found = _failing_statement(lines, error, line)
    key_path = "" if found is None else _statement_key_path(lines, *found)
    if isinstance(error, RecursionError):
        detail = "arrays or inline tables nested too deeply"
    elif isinstance(error, tomllib.TOMLDecodeError):
        detail = _without_position(error)
        if detail.startswith(_DUPLICATE_MESSAGES):
            detail += " (a key given twice, or both as a value and as a table)"
    elif "integer string conversion" in str(error):
        detail = "an integer of more than 4300 digits (the most Python converts)"
    else:
        detail = f"a value cannot be read ({_without_position(error)})"
    if line is not None:
        where = f"line {line}, column {position.group(3)}"
    elif found is not None:
        where = f"line {found[1]}"
    else:
        where = ""
    return TomlSyntaxError(key_path, "not valid TOML" + (f" at {where}" if where else "") + f": {detail}")
