"""The .lod text script (FORMATS.md ".LOD"): levels of detail and team-colour scalars.

Keys (case-sensitive): ``type0``..``type5``, ``pMeshFile0``..``pMeshFile5``,
``mOn0``/``mOff0``/``bOn0``/``bOff0``..5, ``pointColor``, ``baseScalar``, ``stripeScalar``.

- A level's type is the first of Mesh, TinySprite, SubPixel, Function, NULL found in the value
  as a case-insensitive substring (checked in that order); ``LodLevel.type`` holds that canonical
  spelling.
- Levels are read from 0 up to the first missing or invalid one: a missing ``typeN``, a type
  that names none of the five, or a Mesh level without ``pMeshFileN`` ends the list (a finding,
  unless nothing at all is written for that level or later ones). At most 6 levels (0..5).
- ``mesh_file`` is set for Mesh levels only, kept as written (``\\`` separators, relative to the
  race folder).
- Numbers are C ``atof`` (leading number; no number reads as 0.0) stored as float32 values.
  The distances are None when absent. ``baseScalar`` and ``stripeScalar`` default to **1.0**
  when absent (team colour applied at the strength the texture's team-effect bytes give);
  ``pointColor`` is kept as the raw string (None when absent).

:func:`read` never raises for any bytes; only a missing or unreadable file is a FormatError.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from madview.findings import Finding, codes_in
from madview.formats._binary import load_bytes
from madview.formats.script import C_SPACE, ScriptEntry, ScriptFile, c_strtod, to_float32, tokenize_bytes

MAX_LEVELS = 6
LEVEL_TYPES = ("Mesh", "TinySprite", "SubPixel", "Function", "NULL")
_LEVEL_KEYS = ("type", "pMeshFile", "mOn", "mOff", "bOn", "bOff")
_LEVEL_KEY_RE = re.compile(r"(type|pMeshFile|mOn|mOff|bOn|bOff)([0-9]|[1-9][0-9]+)", re.ASCII)
_GLOBAL_KEYS = ("pointColor", "baseScalar", "stripeScalar")

CODES = codes_in("lod")  # defined in madview.findings.REGISTRY, the one table of codes


@dataclass
class LodLevel:
    index: int
    type: str  # one of LEVEL_TYPES
    mesh_file: str | None  # Mesh levels only, as written
    m_on: float | None = None
    m_off: float | None = None
    b_on: float | None = None
    b_off: float | None = None
    line: int | None = None  # line of typeN


@dataclass
class LodFile:
    path: str | None
    levels: list[LodLevel]
    base_scalar: float = 1.0
    stripe_scalar: float = 1.0
    point_color: str | None = None
    findings: list[Finding] = field(default_factory=list)  # the tokenizer's, then the .lod's own
    script: ScriptFile | None = None


def level_type(value: str) -> str | None:
    """The level type a ``typeN`` value names (case-insensitive substring), or None."""
    low = value.lower()
    for t in LEVEL_TYPES:
        if t.lower() in low:
            return t
    return None


def read(source) -> LodFile:
    """Read a .lod from a path, bytes, or a resource (``read_bytes()`` + ``display``)."""
    data, path = load_bytes(source, "lod")
    return parse(tokenize_bytes(data, path))


def parse(script: ScriptFile) -> LodFile:
    """Interpret an already tokenized .lod."""
    path = script.path
    findings: list[Finding] = list(script.findings)

    def add(code: str, message: str, line: int | None) -> None:
        findings.append(Finding(code=code, severity=CODES[code][0], message=message, file=path, line=line))

    # key spelling and duplicates
    known_lower = {k.lower(): k for k in _GLOBAL_KEYS}
    level_lower = {k.lower(): k for k in _LEVEL_KEYS}
    seen: dict[str, list[ScriptEntry]] = {}
    level_keys_present: dict[int, list[ScriptEntry]] = {}
    for e in script.entries:
        m = _LEVEL_KEY_RE.fullmatch(e.key)
        if e.key in _GLOBAL_KEYS or m:
            seen.setdefault(e.key, []).append(e)
            if m:
                level_keys_present.setdefault(_level_index(m.group(2)), []).append(e)
            continue
        right = known_lower.get(e.key.lower())
        if right is None:
            mi = re.fullmatch(r"([a-z]+)([0-9]|[1-9][0-9]+)", e.key.lower(), re.ASCII)
            if mi and mi.group(1) in level_lower:
                right = level_lower[mi.group(1)] + e.key[mi.start(2) :]
        if right is not None:
            add(
                "LOD_KEY_CASE",
                f"key {e.key!r} is not {right!r}: keys are case-sensitive and the game ignores this line; "
                f"write {right!r}",
                e.line,
            )
    for k, es in seen.items():
        if len(es) > 1:
            add(
                "LOD_DUPLICATE_KEY",
                f"{k} appears {len(es)} times (lines {', '.join(str(e.line) for e in es)}): the last one "
                f"(line {es[-1].line}) wins; delete the others",
                es[-1].line,
            )

    def number(key: str) -> float | None:
        e = script.get(key)
        if e is None:
            return None
        v, used = c_strtod(e.value)
        if v is None:
            add(
                "LOD_NUMBER",
                f"{key} {e.value!r} is not a number: the game reads 0; write a decimal number",
                e.line,
            )
            return 0.0
        rest = e.value[used:].strip(C_SPACE)
        f = to_float32(v)
        if rest:
            add(
                "LOD_NUMBER",
                f"{key} {e.value!r}: the game reads {f:g} and ignores {rest!r}; write a plain decimal number",
                e.line,
            )
        return f

    levels: list[LodLevel] = []
    for i in range(MAX_LEVELS):
        later = sorted(j for j in level_keys_present if j > i)
        later_note = f"; level(s) {', '.join(map(str, later))} after it are ignored" if later else ""
        te = script.get(f"type{i}")
        if te is None:
            if i in level_keys_present or later:
                first = (
                    level_keys_present[i][0] if i in level_keys_present else level_keys_present[later[0]][0]
                )
                add(
                    "LOD_LEVEL_GAP",
                    f"no type{i}: the game reads {i} level(s) and stops there{later_note}; add 'type{i} Mesh' "
                    f"(and pMeshFile{i}) or renumber the levels from 0 without gaps",
                    first.line,
                )
            break
        t = level_type(te.value)
        if t is None:
            add(
                "LOD_TYPE_UNKNOWN",
                f"type{i} {te.value!r} names none of {', '.join(LEVEL_TYPES)}: the game reads {i} level(s) "
                f"and stops there{later_note}; write one of those words",
                te.line,
            )
            break
        mesh = None
        if t == "Mesh":
            me = script.get(f"pMeshFile{i}")
            if me is None or not me.value:
                add(
                    "LOD_NO_MESHFILE",
                    f"type{i} is Mesh but pMeshFile{i} is {'empty' if me is not None else 'missing'}: the game "
                    f"reads {i} level(s) and stops there{later_note}; add 'pMeshFile{i} <race-relative path to the .geo>'",
                    me.line if me is not None else te.line,
                )
                break
            mesh = me.value
        levels.append(
            LodLevel(
                index=i,
                type=t,
                mesh_file=mesh,
                m_on=number(f"mOn{i}"),
                m_off=number(f"mOff{i}"),
                b_on=number(f"bOn{i}"),
                b_off=number(f"bOff{i}"),
                line=te.line,
            )
        )
    extra = sorted(j for j in level_keys_present if j >= MAX_LEVELS)
    if extra and len(levels) == MAX_LEVELS:
        first = level_keys_present[extra[0]][0]
        add(
            "LOD_EXTRA_LEVEL",
            f"keys for level(s) {', '.join(map(str, extra))}: at most {MAX_LEVELS} levels (0..5) are read; "
            "remove them",
            first.line,
        )
    if levels and levels[0].type != "Mesh":
        add(
            "LOD_LEVEL0_NOT_MESH",
            f"level 0 is {levels[0].type}, not Mesh: the ship shows no mesh up close; make type0 a Mesh level "
            "with pMeshFile0",
            levels[0].line,
        )
    if not levels:
        add(
            "LOD_NO_LEVELS",
            "no usable level 0: write 'type0 Mesh' and 'pMeshFile0 <race-relative path to the .geo>'",
            None,
        )

    pc = script.get("pointColor")
    base = number("baseScalar")
    stripe = number("stripeScalar")
    for key, val in (("baseScalar", base), ("stripeScalar", stripe)):
        if val is not None and val < 0.0:
            ent = script.get(key)
            add(
                "LOD_SCALAR_RANGE",
                f"{key} is {val:g}: a negative scalar pulls colours away from the team colour; use 0 or more "
                "(1.0 = as the texture's team-effect bytes say)",
                ent.line if ent else None,
            )

    return LodFile(
        path=path,
        levels=levels,
        base_scalar=1.0 if base is None else base,
        stripe_scalar=1.0 if stripe is None else stripe,
        point_color=pc.value if pc is not None else None,
        findings=findings,
        script=script,
    )


def _level_index(digits: str) -> int:
    d = digits.lstrip("0") or "0"
    return int(d) if len(d) <= 6 else 10**6
