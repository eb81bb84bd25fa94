"""Line numbers for description errors: ``file:line: key: message``.

tomllib reports positions only for syntax errors; a DescriptionError about a
key's value (``limbs[0] (leg 1).limits.stroke: min 0.4 must be below max
0.1``) is placed here by one pass over the text that records, for every key
path, the line where it is written: table headers (``[pose]``,
``[[limbs]]`` counted per array, ``[limbs.limits]`` under the latest limb),
``key = value`` lines, the keys of inline tables and the elements of arrays of
inline tables (``angles = [ {...}, {...} ]``, over several lines too).
Multi-line strings are skipped.  A key path that is not written literally
(a default, a key of an expanded ``foreach`` limb) gets the line of its
longest written prefix.

The text is untrusted but bounded (at most
:data:`parakin.mechanisms.resource_limits.MAX_FILE_BYTES`, checked before parsing):
the scan is linear in its length, and any surprise in it gives no line
rather than an error (the message stays as it was, with the key).
"""

from __future__ import annotations

import re

__all__ = ["key_lines", "line_of", "with_line"]

_HEADER = re.compile(r"^\s*(\[\[|\[)\s*([A-Za-z0-9_\-]+(?:\s*\.\s*[A-Za-z0-9_\-]+)*)\s*(\]\]|\])\s*(?:#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-]+(?:\s*\.\s*[A-Za-z0-9_\-]+)*)\s*=")
_INNER_KEY = re.compile(r"([A-Za-z0-9_\-]+)\s*=")
_LIMB_NAME = re.compile(r"(\[\d+\]) \(.*?\)(?=\.|$)")


def _dotted(name: str) -> str:
    return ".".join(p.strip() for p in name.split("."))


def _scan_value(text: str, start: int, state: dict, path: str, line: int, lines: dict) -> None:
    """Scan one line's value part for arrays of inline tables and inline-table keys; ``state``
    carries the bracket depth, the element counter and string mode across lines."""
    i, n = start, len(text)
    while i < n:
        c = text[i]
        if state["string"]:
            if text.startswith(state["string"], i):
                i += len(state["string"])
                state["string"] = ""
                continue
            i += 2 if c == "\\" and state["string"] in ('"', '"""') else 1
            continue
        if c == "#":
            return
        if text.startswith('"""', i) or text.startswith("'''", i):
            state["string"] = text[i:i + 3]
            i += 3
            continue
        if c in "\"'":
            state["string"] = c
            i += 1
            continue
        if c in "[{":
            state["stack"].append(c)
            if c == "{" and state["stack"] == ["[", "{"]:  # an element of an array of inline tables
                state["element"] = f"{path}[{state['count']}]"
                state["count"] += 1
                lines.setdefault(state["element"], line)
        elif c in "]}":
            if state["stack"]:
                state["stack"].pop()
        elif c == "=" or (c.isalnum() or c in "_-"):
            m = _INNER_KEY.match(text, i)
            if m and state["stack"] in (["{"], ["[", "{"]):
                owner = path if state["stack"] == ["{"] else state["element"]
                lines.setdefault(f"{owner}.{m.group(1)}", line)
                i = m.end()
                continue
        i += 1


def key_lines(text: str) -> dict[str, int]:
    """Every written key path (``limbs[1].joints[0].type``, ``pose.home.x``) and its 1-based line."""
    lines: dict[str, int] = {}
    latest: dict[str, str] = {}  # dotted table name as written -> its resolved path (arrays: latest element)
    counts: dict[str, int] = {}
    table = ""
    state = {"stack": [], "string": "", "count": 0, "element": ""}
    value_path = ""
    for number, raw in enumerate(text.splitlines(), start=1):
        if state["string"] or state["stack"]:  # a value continued from an earlier line
            _scan_value(raw, 0, state, value_path, number, lines)
            continue
        m = _HEADER.match(raw)
        if m:
            name = _dotted(m.group(2))
            parent, _, last = name.rpartition(".")
            base = (latest.get(parent, parent) + "." if parent else "") + last
            if m.group(1) == "[[":
                k = counts.get(base, 0)
                counts[base] = k + 1
                table = f"{base}[{k}]"
            else:
                table = base
            latest[name] = table
            lines.setdefault(table, number)
            continue
        m = _KEY.match(raw)
        if m:
            value_path = (table + "." if table else "") + _dotted(m.group(1))
            lines.setdefault(value_path, number)
            state = {"stack": [], "string": "", "count": 0, "element": ""}
            _scan_value(raw, m.end(), state, value_path, number, lines)
    return lines


def line_of(text: str, path: str) -> int | None:
    """The line of ``path`` (``limbs[0].limits.stroke``) or of its longest written prefix; None
    when nothing of it is written (or the text is not scannable)."""
    try:
        lines = key_lines(text)
    except Exception:  # noqa: BLE001 - never let the error path fail
        return None
    while path:
        if path in lines:
            return lines[path]
        cut = max(path.rfind("."), path.rfind("["))
        path = path[:cut] if cut > 0 else ""
    return None


def with_line(message: str, where: str, text: str) -> str:
    """``where.key: message`` (a parse error's form) -> ``where:line: key: message``.

    Parameters
    ----------
    message : str
        The DescriptionError's message.
    where : str
        Its prefix: the file (or the description's source).
    text : str
        The file's text.

    Returns
    -------
    str
        The message with the line of the key (of the first unknown key for "unknown key(s)"),
        or unchanged when it does not start with ``where``.
    """
    if not message.startswith(where) or not text:
        return message
    rest = message[len(where):]
    if rest.startswith("."):
        key, sep, msg = rest[1:].partition(": ")
        if not sep:
            return message
    elif rest.startswith(": "):
        key, msg = "", rest[2:]
    else:
        return message
    path = _LIMB_NAME.sub(r"\1", key)
    if msg.startswith("unknown key(s) "):
        first = msg[len("unknown key(s) "):].split(",")[0].split(" ")[0]
        path = f"{path}.{first}" if path else first
    word = msg.split(" ", 1)[0]
    if path and re.fullmatch(r"[a-z_]+", word):  # "default must be ...": the key the message is about
        line = line_of(text, f"{path}.{word}")
    else:
        line = line_of(text, path) if path else None
    head = f"{where}:{line}" if line is not None else where
    return f"{head}: {key}: {msg}" if key else f"{head}: {msg}"
