"""Free text of a description (title, limb names, file path) in generated source, inert.

A description file is untrusted: its text may contain ``\"\"\"``, ``*/``,
newlines or NUL bytes.  Every piece of such text is written into generated
Python or C only through these functions, which escape it so that it stays
text: it cannot close the docstring or comment it is in, start a new line
of code, or make the file unparsable.
"""

from __future__ import annotations

import re

__all__ = ["py_docstring", "py_comment", "c_comment"]


def _escape(text: str, quote: str) -> str:
    """Backslash-escape backslashes, ``quote`` and every non-printable character (but newlines)."""
    out = []
    for ch in text:
        if ch == "\\" or ch == quote:
            out.append("\\" + ch)
        elif ch == "\n" or ch.isprintable():
            out.append(ch)
        else:  # \r, NUL, U+2028, ...: Python would read some of them as line ends or refuse them
            code = ord(ch)
            out.append(f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}")
    return "".join(out)


def py_docstring(text: str, indent: str = "") -> str:
    """A triple-quoted Python string literal whose value is ``text`` (lines after the first
    indented by ``indent``): every ``"`` and backslash is escaped, so nothing can close it."""
    body = _escape(text, '"')
    lines = body.split("\n")
    lines = [lines[0]] + [(indent + ln).rstrip() if ln else "" for ln in lines[1:]]
    return '"""' + "\n".join(lines) + '"""'


def _one_line(text: str) -> str:
    """``text`` on one line of printable characters (newlines and control characters escaped)."""
    return _escape(text, "").replace("\n", "\\n")


def py_comment(text: str) -> str:
    """Text for a ``#`` comment: one line, so it cannot end the comment."""
    return _one_line(text)


def c_comment(text: str) -> str:
    """Text for a ``/* */`` comment: one line without ``*/`` (nor ``/*``, which -Wcomment reports),
    and no two ``?`` in a row (``-std=c99`` reads trigraphs: ``??/`` is a backslash, which at the
    end of the line would join the next line to the comment and trips -Wtrigraphs).  A backslash
    (escaped, ``\\``) may end the line: inside a block comment that joins the next line of the
    same comment, and the comment ends where it did."""
    text = _one_line(text).replace("*/", "*\\/").replace("/*", "/\\*")
    return re.sub(r"\?(?=\?)", "?\\\\", text)  # "???/" -> "?\?\?/" (a plain replace of "??" left "?\??/")
