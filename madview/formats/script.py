"""The game's text-script tokenizer, shared by the .shp and .lod readers.

Rules (FORMATS.md, ".SHP and .LOD — text scripts"), and the decisions taken
where the spec leaves room:

- Bytes are decoded as latin-1, so any byte sequence decodes (byte-exact).
- Lines are split on ``\\n`` only; trailing ``\\r`` characters are removed
  (CRLF files read like LF files). A bare ``\\r`` elsewhere is *not* a line
  end: the game reads with C ``fgets``, so a CR-only file is one long line
  (finding ``SCRIPT_CR_LINE_ENDS``).
- A NUL byte ends the line, as it ends a C string (``SCRIPT_NUL_BYTE``).
- ``;`` or ``//`` starts a comment, wherever it stands; the comment is cut.
- Leading blanks (space, tab, and the other C ``isspace`` characters) before the key are
  skipped. A line whose first
  non-blank character is ``[`` or ``]`` is skipped.
- The key runs to the first space, tab or ``=``. The *separator* is the whole
  run of blanks (C ``isspace``) and ``=`` characters that follows, so ``Key = value``,
  ``Key=value`` and ``Key\\tvalue`` all give ``value``. (The spec says "the
  value is the rest, leading blanks skipped"; an ``=`` used between key and
  value is treated as part of that delimiter.)
- The value is the rest of the line with trailing blanks (space, tab, and the
  other C ``isspace`` characters) cut. Blanks inside the value are kept as
  written (tabs included).
- Keys are case-sensitive. Every entry is kept, unknown keys included, with
  its 1-based line number; :meth:`ScriptFile.get` returns the last one.

Nothing here raises except :class:`~madview.errors.FormatError` from
:func:`load_bytes` (missing file, directory, unreadable file). Oddities are
:class:`~madview.findings.Finding` objects in ``ScriptFile.findings``.

The module also holds the C number parsers (:func:`c_atof`, :func:`c_atoi`,
:func:`c_strtol`) the .shp and .lod readers use.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from madview.findings import Finding, codes_in
from madview.formats._binary import load_bytes

# C isspace() in the "C" locale. Never use str.split()/str.strip() without
# arguments on script text: Python also treats \x1c-\x1f, \x85 and \xa0 as space.
C_SPACE = " \t\n\v\f\r"
# blanks between key and value, and before the key
KEY_END = " \t="
SEP_CHARS = C_SPACE + "="
LEAD_BLANKS = C_SPACE

CODES = codes_in("script")  # defined in madview.findings.REGISTRY, the one table of codes

_NON_ASCII = re.compile("[\x80-\xff]")
_KEY_END_RE = re.compile("[ \t=]")
_MAX_REPEAT = 10  # per-line findings of one code before they are summarised
#: hostile-input caps (no real .shp/.lod comes near them): a line is cut after MAX_LINE characters,
#: and lines after the first MAX_LINES are not read; each gives one error finding
MAX_LINE = 1 << 20
MAX_LINES = 100_000


@dataclass
class ScriptEntry:
    key: str
    value: str
    line: int


@dataclass
class ScriptFile:
    path: str | None
    entries: list[ScriptEntry] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)

    def get(self, key: str) -> ScriptEntry | None:
        """The last entry with exactly this key (keys are case-sensitive), or None."""
        for e in reversed(self.entries):
            if e.key == key:
                return e
        return None

    def get_all(self, key: str) -> list[ScriptEntry]:
        """Every entry with exactly this key, in file order."""
        return [e for e in self.entries if e.key == key]

    def keys(self) -> list[str]:
        """The distinct keys, in order of first appearance."""
        return list(dict.fromkeys(e.key for e in self.entries))


def _finding(path, code: str, message: str, line: int | None, **kw) -> Finding:
    return Finding(code=code, severity=CODES[code][0], message=message, file=path, line=line, **kw)


def _find_comment(text: str) -> int:
    """Index where a ';' or '//' comment starts, or -1."""
    a = text.find(";")
    b = text.find("//")
    if a < 0:
        return b
    if b < 0:
        return a
    return min(a, b)


def _lines(text: str):
    """(1-based number, text) of each line split at LF, one at a time (no list of every line)."""
    pos = 0
    n = len(text)
    lineno = 0
    while pos < n:
        lineno += 1
        end = text.find("\n", pos)
        if end < 0:
            end = n
        yield lineno, text[pos:end]
        pos = end + 1


def tokenize(source, kind: str = "script") -> ScriptFile:
    """Read a .shp/.lod-style script from a path, bytes, or a resource (``read_bytes()`` + ``display``).

    ``kind`` names the file type in error messages ("shp", "lod").
    """
    data, path = load_bytes(source, kind)
    return tokenize_bytes(data, path)


def tokenize_bytes(data: bytes, path: str | None = None) -> ScriptFile:
    """Tokenize bytes already in memory; ``path`` is used in findings."""
    sf = ScriptFile(path=path)
    text = bytes(data).decode("latin-1")
    counts: dict[str, int] = {}
    lines_over: dict[str, int] = {}

    def report(code: str, message: str, line: int | None) -> None:
        n = counts.get(code, 0) + 1
        counts[code] = n
        if code in ("SCRIPT_NON_ASCII", "SCRIPT_NUL_BYTE") and n > _MAX_REPEAT:
            lines_over[code] = lines_over.get(code, 0) + 1
            return
        sf.findings.append(_finding(path, code, message, line))

    if text.startswith("\xef\xbb\xbf"):
        report(
            "SCRIPT_BOM",
            "the file starts with a UTF-8 byte-order mark (bytes EF BB BF); the game reads it as part of "
            "the first key, so that key is not recognised: save the file without a BOM (plain ASCII/ANSI)",
            1,
        )

    bare_cr_lines: list[int] = []
    for lineno, raw in _lines(text):
        if lineno > MAX_LINES:
            report(
                "SCRIPT_TOO_MANY_LINES",
                f"the file has more than {MAX_LINES:,} lines: madview stops reading at line {MAX_LINES:,} "
                "(a real .shp or .lod has a few hundred); is this really a script?",
                lineno,
            )
            break
        if len(raw) > MAX_LINE:
            report(
                "SCRIPT_LONG_LINE",
                f"the line is {len(raw):,} characters long: madview reads only the first {MAX_LINE:,} "
                "(a real script line is under a few hundred); is this really a script?",
                lineno,
            )
            raw = raw[:MAX_LINE]
        line = raw.rstrip("\r")
        nul = line.find("\0")
        if nul >= 0:
            report(
                "SCRIPT_NUL_BYTE",
                f"NUL byte at column {nul + 1}: the game's C string ends there and ignores the rest of "
                "the line; remove it (is this really a text file?)",
                lineno,
            )
            line = line[:nul]
        if "\r" in line:
            bare_cr_lines.append(lineno)
        # strip the comment
        cpos = _find_comment(line)
        comment = None
        if cpos >= 0:
            comment = line[cpos:]
            body = line[:cpos]
        else:
            body = line
        if _NON_ASCII.search(line):
            where = "in a key or value" if _NON_ASCII.search(body) else "in a comment"
            report(
                "SCRIPT_NON_ASCII",
                f"non-ASCII bytes {where} (read as raw bytes, latin-1); "
                + (
                    "harmless in a comment, but safer as plain ASCII"
                    if where == "in a comment"
                    else "names and paths must match byte for byte: use plain ASCII"
                ),
                lineno,
            )
        stripped = body.lstrip(LEAD_BLANKS)
        if not stripped.strip(C_SPACE):
            continue
        if stripped[0] in "[]":
            continue
        # key: up to the first space, tab or '='
        m = _KEY_END_RE.search(stripped)
        end = m.start() if m else len(stripped)
        key = stripped[:end]
        rest = stripped[end:].lstrip(SEP_CHARS)
        value = rest.rstrip(C_SPACE)
        if not key:
            report(
                "SCRIPT_NO_KEY",
                f"the line starts with '=' and has no key; the game ignores it: {stripped!r}",
                lineno,
            )
            continue
        if comment is not None and value:
            report(
                "SCRIPT_TRAILING_COMMENT",
                f"comment after the value of {key!r}: the value is read as {value!r} (cut at "
                f"{comment[:2] if comment.startswith('//') else ';'!r}); if the text after it belongs to the "
                "value, remove the comment character",
                lineno,
            )
        sf.entries.append(ScriptEntry(key=key, value=value, line=lineno))

    for code, n in lines_over.items():
        sf.findings.append(_finding(path, code, f"... and {n} more line(s) like this", None))
    if bare_cr_lines:
        sf.findings.append(
            _finding(
                path,
                "SCRIPT_CR_LINE_ENDS",
                f"{len(bare_cr_lines)} line(s) contain a bare CR (first at line {bare_cr_lines[0]}): the game "
                "splits lines only at LF, so text after a CR stays on the same line (CR-only, old-Mac line ends): "
                "save the file with CRLF or LF line ends",
                bare_cr_lines[0],
            )
        )
    return sf


# --- C number parsing -----------------------------------------------------------

_FLOAT_RE = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_INT_RE = re.compile(r"[+-]?[0-9]+", re.ASCII)
INT_MIN, INT_MAX = -(2**31), 2**31 - 1


def _match_after_space(pattern: re.Pattern[str], s: str) -> re.Match[str] | None:
    """``pattern`` matched where the leading C whitespace of ``s`` ends (strtod and strtol skip it)."""
    i = 0
    while i < len(s) and s[i] in C_SPACE:
        i += 1
    return pattern.match(s, i)


def c_strtod(s: str) -> tuple[float | None, int]:
    """C ``strtod`` as a 1999 runtime has it: skip leading C whitespace, read an optional sign,
    digits with an optional point, and an optional exponent. No inf/nan/hex.

    Returns (value, characters consumed) or (None, 0) when no number could be read.
    Out-of-range values give +-inf (HUGE_VAL) or 0.0 as strtod does.
    """
    m = _match_after_space(_FLOAT_RE, s)
    if not m:
        return None, 0
    txt = m.group(0)
    try:
        v = float(txt)
    except (ValueError, OverflowError):  # pragma: no cover - the regex only admits valid text
        return None, 0
    return v, m.end()


def c_atof(s: str) -> float:
    """C ``atof``: the leading number of ``s``, 0.0 when there is none."""
    v, _ = c_strtod(s)
    return 0.0 if v is None else v


def to_float32(v: float) -> float:
    """The value a C ``float`` variable holds after ``f = (float)v`` (overflow gives inf)."""
    with np.errstate(over="ignore"):
        return float(np.float32(v))


def c_strtol(s: str) -> tuple[int | None, int]:
    """C ``strtol(s, &end, 10)`` / scanf ``%d``: skip C whitespace, optional sign, decimal digits.

    Returns (value, characters consumed) or (None, 0) when no digits follow. The value is
    clamped to the 32-bit range (strtol's LONG_MIN/LONG_MAX on a 32-bit program).
    """
    m = _match_after_space(_INT_RE, s)
    if not m:
        return None, 0
    txt = m.group(0)
    digits = txt.lstrip("+-").lstrip("0") or "0"
    neg = txt.startswith("-")
    if len(digits) > 11:  # far outside 32 bits; avoid Python's int() digit limit
        v = INT_MIN if neg else INT_MAX
    else:
        v = int(digits)
        v = -v if neg else v
        v = max(INT_MIN, min(INT_MAX, v))
    return v, m.end()


def c_atoi(s: str) -> int:
    """C ``atoi``: the leading integer of ``s``, 0 when there is none."""
    v, _ = c_strtol(s)
    return 0 if v is None else v


def is_c_int(s: str) -> bool:
    """True when the whole token is a decimal integer (optional sign), as a count should be."""
    return _INT_RE.fullmatch(s) is not None
