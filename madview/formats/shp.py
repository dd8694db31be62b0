"""The .shp keys madview uses (FORMATS.md ".SHP keys this project uses"), read as the game reads them.

:func:`read` never raises for any bytes; only a missing or unreadable file is a
:class:`~madview.errors.FormatError`. Everything odd is a finding with a code
from :data:`CODES` (plus the tokenizer's ``SCRIPT_*`` codes).

How the game's readings are modelled:

- **Animation groups** (``MadGunAnims``, ``MadSpecialCaseAnims``, ``MadDockAnims``: 4 groups;
  ``MadMothershipDockingAnims``: 2). The value is split on commas and spaces only (a tab stays
  inside a token) and empty tokens are dropped. Then, group by group: one token is the count
  (read like C ``atoi``: ``"Open"`` reads as 0, ``"1\\tGun"`` as 1), then that many tokens are the
  names. Tokens left after the last group are ignored. ``AnimGroups.groups`` holds what that
  reading gives (always 4 lists, 2 for the door: a group the text does not reach is ``[]`` and
  reported); names are kept exactly as written (the .mad match is case-insensitive, done elsewhere).
- **Dock count swap.** The game stores the first two Dock groups with their counts exchanged:
  it uses the first ``count(close)`` names of the open list and the first ``count(open)`` names
  of the close list. ``AnimGroups.effective`` applies that (and holds only the names that exist:
  where a swapped count is larger than the list, the game reads past it, which is an error
  finding). For the other kinds ``effective == groups``.
- **MadStartInfo** is C ``sscanf(value, "%d , %s , %d , %s", ...)``, emulated exactly: ``%d``
  skips whitespace and reads an integer, a blank in the format skips any whitespace, ``,`` must
  match a literal comma, ``%s`` skips whitespace and reads up to the next whitespace (commas
  included). Flags that are not read stay 0; names not read are None. ``placed``/``built`` are
  ``flag == 1`` (FORMATS.md: "f1 = 1", "f2 = 1").
- **Thresholds** are C ``atof`` stored in a ``float`` (no number reads as 0.0); default 0.0.
- Every group and MadStartInfo is parsed even without ``BindAnimations``; the game then ignores
  them (``bind_animations`` is False and ``SHP_NO_BIND`` says so).

``ShpFile.findings`` holds the tokenizer's findings (``script.findings``) followed by the .shp
findings: report ``ShpFile.findings`` alone, not both lists.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field

from madview.findings import Finding, codes_in
from madview.formats._binary import load_bytes
from madview.formats.script import (
    C_SPACE,
    ScriptEntry,
    ScriptFile,
    c_atoi,
    c_strtod,
    c_strtol,
    is_c_int,
    to_float32,
    tokenize_bytes,
)

KINDS = ("gun", "dock", "special", "door")

#: kind -> .shp key (the one table: anim.states and importer.build use it)
KIND_KEYS: dict[str, str] = {
    "gun": "MadGunAnims",
    "dock": "MadDockAnims",
    "special": "MadSpecialCaseAnims",
    "door": "MadMothershipDockingAnims",
}
GROUP_COUNTS: dict[str, int] = {"gun": 4, "dock": 4, "special": 4, "door": 2}
GROUP_LABELS: dict[str, tuple[str, ...]] = {
    "gun": ("open", "close", "damaged open", "damaged close"),
    "special": ("open", "close", "damaged open", "damaged close"),
    "dock": ("wings-open", "wings-close", "damaged wings-open", "damaged wings-close"),
    "door": ("door open", "door close"),
}

KEY_LODFILE = "LODFile"
KEY_BIND = "BindAnimations"
KEY_START = "MadStartInfo"
KEY_GUN_THRESHOLD = "madGunOpenDamagedHealthThreshold"
KEY_WING_THRESHOLD = "madWingOpenDamagedHealthThreshold"
#: the keys that need BindAnimations
MAD_KEYS = (KEY_START, *KIND_KEYS.values())
KNOWN_KEYS = (KEY_LODFILE, KEY_BIND, *MAD_KEYS, KEY_GUN_THRESHOLD, KEY_WING_THRESHOLD)


def _close_keys(word: str, keys, cutoff: float = 0.85) -> list[str]:
    """``difflib.get_close_matches(word, keys, n=1, cutoff=cutoff)``, with difflib (and its
    matching) used only when a key is within reach: difflib's own upper bounds on the ratio,
    from the lengths and from the letters two words share, are checked first (every stat key
    of a real ship, ``maxhealth``, ``buildCost``..., is unknown here and fails them)."""
    from collections import Counter

    letters = Counter(word)

    def bound(matches: int, total: int) -> float:  # difflib's _calculate_ratio
        return 2.0 * matches / total if total else 1.0

    def in_reach(key: str) -> bool:
        total = len(word) + len(key)
        return (
            bound(min(len(word), len(key)), total) >= cutoff
            and bound(sum((letters & Counter(key)).values()), total) >= cutoff
        )

    if not any(in_reach(k) for k in keys):
        return []
    import difflib

    return difflib.get_close_matches(word, list(keys), n=1, cutoff=cutoff)


CODES = codes_in("shp")  # defined in madview.findings.REGISTRY, the one table of codes

#: hostile-input cap: tokens of one animation list that are read (a real list has a handful)
MAX_TOKENS = 65_536
#: findings of one code per file before the rest are summarised in one finding
MAX_SAME_FINDINGS = 1000


def _q(x, limit: int = 120) -> str:
    """``repr(x)``, cut to about ``limit`` characters (a hostile value can be a megabyte)."""
    if isinstance(x, str) and len(x) > limit:
        return repr(x[:limit]) + f"... ({len(x):,} characters)"
    r = repr(x)
    if len(r) > limit:
        return r[:limit] + f"... ({len(r):,} characters)"
    return r


@dataclass
class AnimGroups:
    kind: str
    key: str
    line: int
    groups: list[list[str]]  # as the game reads them from the text: 4 groups (2 for door)
    effective: list[list[str]]  # what the game uses (Dock count swap applied)
    counts: list[int | None] = field(
        default_factory=list
    )  # each group's count as read (atoi); None: not reached

    def _g(self, i: int) -> list[str]:
        return self.effective[i] if i < len(self.effective) else []

    @property
    def open(self) -> list[str]:
        return self._g(0)

    @property
    def close(self) -> list[str]:
        return self._g(1)

    @property
    def damaged_open(self) -> list[str]:
        return self._g(2)

    @property
    def damaged_close(self) -> list[str]:
        return self._g(3)


@dataclass
class MadStartInfo:
    placed: bool  # flag 1 == 1: ships placed at level start begin paused at placed_name's start
    placed_name: str | None  # the name scanf read (None: not read), whatever the flag
    built: bool  # flag 2 == 1: factory-built ships begin paused at built_name's start
    built_name: str | None
    line: int
    placed_flag: int = 0  # the integers as read (0 when scanf did not reach them)
    built_flag: int = 0
    fields_read: int = 0  # scanf's return value, 0..4


@dataclass
class ShpFile:
    path: str | None
    script: ScriptFile
    lod_file: str | None
    bind_animations: bool
    start_info: MadStartInfo | None
    anims: dict[str, AnimGroups]  # by kind, only the kinds whose key is present
    gun_threshold: float = 0.0
    wing_threshold: float = 0.0
    findings: list[Finding] = field(default_factory=list)  # script.findings + the .shp's own


# --- scanf ----------------------------------------------------------------------

_STARTINFO_FORMAT = ("%d", " ", ",", " ", "%s", " ", ",", " ", "%d", " ", ",", " ", "%s")


def scanf(text: str, fmt=_STARTINFO_FORMAT) -> list:
    """C ``sscanf`` for formats made of ``%d``, ``%s``, blanks and literal characters.

    ``fmt`` is a sequence of directives. Returns the converted values, in order, up to the first
    matching or input failure (so ``len(result)`` is what sscanf returns, EOF counted as 0).
    """
    pos = 0
    n = len(text)
    out: list = []
    for d in fmt:
        if d == " ":
            while pos < n and text[pos] in C_SPACE:
                pos += 1
        elif d == "%d":
            v, used = c_strtol(text[pos:])
            if v is None:
                break
            out.append(v)
            pos += used
        elif d == "%s":
            while pos < n and text[pos] in C_SPACE:
                pos += 1
            start = pos
            while pos < n and text[pos] not in C_SPACE:
                pos += 1
            if pos == start:
                break
            out.append(text[start:pos])
        else:
            if pos < n and text[pos] == d:
                pos += 1
            else:
                break
    return out


# --- the reader -------------------------------------------------------------------


def read(source) -> ShpFile:
    """Read a .shp from a path, bytes, or a resource (``read_bytes()`` + ``display``)."""
    data, path = load_bytes(source, "shp")
    return parse(tokenize_bytes(data, path))


def parse(script: ScriptFile) -> ShpFile:
    """Interpret an already tokenized .shp."""
    r = _Reader(script)
    return r.run()


class _Reader:
    def __init__(self, script: ScriptFile):
        self.script = script
        self.path = script.path
        self.findings: list[Finding] = list(script.findings)
        self.broken: set[str] = set()  # kinds whose list does not line up
        self.counts: dict[str, int] = {}

    def add(self, code: str, message: str, line: int | None, animation: str | None = None) -> None:
        n = self.counts[code] = self.counts.get(code, 0) + 1
        if n > MAX_SAME_FINDINGS:
            return
        self.findings.append(
            Finding(
                code=code,
                severity=CODES[code][0],
                message=message,
                file=self.path,
                line=line,
                animation=animation,
            )
        )

    def run(self) -> ShpFile:
        s = self.script
        self._check_keys()

        lod = s.get(KEY_LODFILE)
        lod_file = lod.value if lod is not None and lod.value else None
        if lod_file is None:
            self.add(
                "SHP_NO_LODFILE",
                (
                    f"LODFile has no value: write the .lod file name, e.g. 'LODFile {_ship_lod_hint(self.path)}'"
                    if lod is not None
                    else f"no LODFile key: add a line 'LODFile {_ship_lod_hint(self.path)}' naming the ship's "
                    ".lod (relative to the race folder)"
                ),
                lod.line if lod is not None else None,
            )

        bind_e = s.get(KEY_BIND)
        bind = bind_e is not None
        if bind_e is not None and bind_e.value.strip(C_SPACE).lower() in ("0", "false", "no", "off"):
            self.add(
                "SHP_BIND_VALUE",
                f"BindAnimations {_q(bind_e.value)} still binds: the game ignores the value; remove the line to "
                "turn animations off",
                bind_e.line,
            )

        anims: dict[str, AnimGroups] = {}
        for kind in KINDS:
            e = s.get(KIND_KEYS[kind])
            if e is not None:
                anims[kind] = self._groups(kind, e)

        start_entry = s.get(KEY_START)
        start_info = self._start_info(start_entry) if start_entry is not None else None

        gun_t = self._threshold(KEY_GUN_THRESHOLD)
        wing_t = self._threshold(KEY_WING_THRESHOLD)

        mad_entries = [e for e in s.entries if e.key in MAD_KEYS]
        if mad_entries and not bind:
            first = min(mad_entries, key=lambda e: e.line)
            keys = ", ".join(dict.fromkeys(e.key for e in sorted(mad_entries, key=lambda e: e.line)))
            self.add(
                "SHP_NO_BIND",
                f"{keys} without BindAnimations: the game loads no .mad and ignores these keys; "
                "add a line 'BindAnimations TRUE' (any value)",
                first.line,
            )
        if bind and not mad_entries:
            b = s.get(KEY_BIND)
            self.add(
                "SHP_BIND_UNUSED",
                "BindAnimations is set but no MadGunAnims/MadDockAnims/MadSpecialCaseAnims/"
                "MadMothershipDockingAnims/MadStartInfo key: the .mad is loaded and never played; "
                "add the animation lists or remove BindAnimations",
                b.line if b else None,
            )

        for kind, thr, tkey in (
            ("gun", gun_t, KEY_GUN_THRESHOLD),
            ("special", gun_t, KEY_GUN_THRESHOLD),
            ("dock", wing_t, KEY_WING_THRESHOLD),
        ):
            g = anims.get(kind)
            if g is None or thr > 0.0 or kind in self.broken:
                continue
            if g.damaged_open or g.damaged_close:
                self.add(
                    "SHP_DAMAGED_UNUSED",
                    f"{g.key} lists damaged animations but {tkey} is "
                    f"{'not set (0)' if s.get(tkey) is None else format(thr, 'g')}: the game never chooses them; set {tkey} to the health fraction (0..1) below which "
                    "they play",
                    g.line,
                )

        for code, n in self.counts.items():
            if n > MAX_SAME_FINDINGS:
                self.findings.append(
                    Finding(
                        code=code,
                        severity=CODES[code][0],
                        file=self.path,
                        line=None,
                        message=f"... and {n - MAX_SAME_FINDINGS:,} more like this",
                    )
                )
        return ShpFile(
            path=self.path,
            script=s,
            lod_file=lod_file,
            bind_animations=bind,
            start_info=start_info,
            anims=anims,
            gun_threshold=gun_t,
            wing_threshold=wing_t,
            findings=self.findings,
        )

    # --- keys ---

    def _check_keys(self) -> None:
        s = self.script
        lower = {k.lower(): k for k in KNOWN_KEYS}
        for e in s.entries:
            if e.key in KNOWN_KEYS:
                continue
            right = lower.get(e.key.lower())
            if right is not None:
                self.add(
                    "SHP_KEY_CASE",
                    f"key {_q(e.key)} is not {right!r}: keys are case-sensitive and the game ignores this line; "
                    f"write {right!r}",
                    e.line,
                )
                continue
            close = _close_keys(e.key.lower(), lower) if len(e.key) <= 64 else []
            if e.key.lower().startswith("mad") or close:
                hint = (
                    f"did you mean {lower[close[0]]!r}?"
                    if close
                    else f"known Mad* keys: {', '.join(MAD_KEYS)}"
                )
                self.add("SHP_UNKNOWN_KEY", f"unknown key {_q(e.key)}: the game ignores it; {hint}", e.line)
        for k in KNOWN_KEYS:
            all_e = s.get_all(k)
            if len(all_e) > 1:
                lines = ", ".join(str(e.line) for e in all_e[:10]) + (", ..." if len(all_e) > 10 else "")
                self.add(
                    "SHP_DUPLICATE_KEY",
                    f"{k} appears {len(all_e)} times (lines {lines}): the game uses the last one (line "
                    f"{all_e[-1].line}); delete the others",
                    all_e[-1].line,
                )

    # --- thresholds ---

    def _threshold(self, key: str) -> float:
        e = self.script.get(key)
        if e is None:
            return 0.0
        v, used = c_strtod(e.value)
        rest = e.value[used:].strip(C_SPACE) if v is not None else e.value
        if v is None:
            self.add(
                "SHP_THRESHOLD_PARSE",
                f"{key} {_q(e.value)} is not a number: the game reads 0.0 (damaged variants never chosen); "
                "write a decimal number between 0 and 1, e.g. 0.5",
                e.line,
            )
            return 0.0
        f = to_float32(v)
        if rest:
            self.add(
                "SHP_THRESHOLD_PARSE",
                f"{key} {_q(e.value)}: the game reads the leading number {f:g} and ignores {_q(rest)}; "
                "write a plain decimal number between 0 and 1 (a '.' as decimal point)",
                e.line,
            )
        if not (0.0 <= f <= 1.0):
            self.add(
                "SHP_THRESHOLD_RANGE",
                f"{key} is {f:g}: it is compared with the health fraction (0..1), so "
                + ("damaged variants are always chosen" if f > 1.0 else "damaged variants are never chosen")
                + "; use a value between 0 and 1",
                e.line,
            )
        return f

    # --- MadStartInfo ---

    def _start_info(self, e: ScriptEntry) -> MadStartInfo:
        got = scanf(e.value)
        f1 = got[0] if len(got) > 0 else 0
        n1 = got[1] if len(got) > 1 else None
        f2 = got[2] if len(got) > 2 else 0
        n2 = got[3] if len(got) > 3 else None
        info = MadStartInfo(
            placed=f1 == 1,
            placed_name=n1,
            built=f2 == 1,
            built_name=n2,
            line=e.line,
            placed_flag=f1,
            built_flag=f2,
            fields_read=len(got),
        )

        toks = [t for t in re.split("[," + re.escape(C_SPACE) + "]+", e.value) if t]
        intended = None
        if len(toks) >= 4 and is_c_int(toks[0]) and is_c_int(toks[2]):
            intended = (c_atoi(toks[0]), toks[1], c_atoi(toks[2]), toks[3])
        # with more than four tokens a name may hold a space (`Mech _OPEN`): a fix written from the
        # first four would keep the broken name (madview check suggests the .mad's name instead)
        canon = (
            f"'{intended[0]} , {intended[1]} , {intended[2]} , {intended[3]}'"
            if intended and len(toks) == 4
            else None
        )
        reads = (
            f'the game reads it like C scanf "%d , %s , %d , %s" ({len(got)} of 4 fields: '
            f"flag1={f1}, name1={_q(n1)}, flag2={f2}, name2={_q(n2)})"
        )
        fix = (
            f"write {canon} (spaces around the commas, names without spaces)"
            if canon
            else "write it as 'flag1 , name1 , flag2 , name2' (spaces around the commas, names without spaces)"
        )

        bad = []
        for flag, name, idx, what in ((f1, n1, 1, "placed"), (f2, n2, 3, "built")):
            if flag != 1:
                continue
            if name is None:
                bad.append(f"the {what} flag is 1 but its name is not read (the game uses garbage)")
            elif "," in name or (intended is not None and name != intended[idx]):
                bad.append(
                    f"the {what} flag is 1 and its name is read as {_q(name)}, which no animation is called"
                )
        lost = []
        if intended is not None:
            if intended[0] == 1 and f1 != 1:
                lost.append("the placed flag 1 is not read (placed ships start in the rest pose)")
            if intended[2] == 1 and f2 != 1:
                lost.append("the built flag 1 is not read (built ships start in the rest pose)")
        elif len(toks) > len(got):
            lost.append(
                f"it does not have the form 'flag1 , name1 , flag2 , name2': {_q(' '.join(toks[len(got) :]))} is not read"
            )

        v = e.value
        if bad:
            self.add(
                "SHP_STARTINFO_SCANF",
                f"MadStartInfo {_q(v)}: {reads}: {'; '.join(bad + lost)}; {fix}",
                e.line,
            )
        elif lost:
            self.add("SHP_STARTINFO_LOST", f"MadStartInfo {_q(v)}: {reads}: {'; '.join(lost)}; {fix}", e.line)
        elif len(got) < 4 or len(toks) > 4 or (intended is not None and (f1, n1, f2, n2) != intended):
            if len(got) == 4:
                note = f"text after the 4th field is ignored: {_q(' '.join(toks[4:]))}"
            elif len(toks) <= len(got):
                note = f"only {len(got)} of 4 fields are written; the game uses 0 / no name for the rest"
            elif intended is not None:
                note = f"scanf stops after {len(got)} field(s); the rest reads as 0, which changes nothing this time"
            else:
                note = "it reads as meant this time"
            self.add("SHP_STARTINFO_FORMAT", f"MadStartInfo {_q(v)}: {reads}; {note}; {fix}", e.line)
        for flag, i in ((f1, 1), (f2, 2)):
            if len(got) > (0 if i == 1 else 2) and flag not in (0, 1):
                self.add(
                    "SHP_STARTINFO_FLAG",
                    f"MadStartInfo flag{i} is {flag}: only 1 turns the start pose on (0 = off); write 0 or 1",
                    e.line,
                )
        return info

    # --- animation groups ---

    def _groups(self, kind: str, e: ScriptEntry) -> AnimGroups:
        ng = GROUP_COUNTS[kind]
        labels = GROUP_LABELS[kind]
        key = e.key
        value = e.value
        tokens = _split_game(value)
        if len(tokens) > MAX_TOKENS:
            self.add(
                "SHP_TOO_MANY_TOKENS",
                f"{key} has more than {MAX_TOKENS:,} tokens: madview reads only the first {MAX_TOKENS:,} "
                "(a real list has a few names); is the line broken?",
                e.line,
            )
            tokens = tokens[:MAX_TOKENS]
        res = _parse_groups(tokens, ng)
        groups, counts = res.groups, res.counts

        def lab(i: int) -> str:
            return f"group {i + 1} ({labels[i]})"

        # structural problems, as the game meets them
        for gi, tok, val in res.bad_counts:
            prev = ""
            if gi > 0 and counts[gi - 1] is not None:
                prev = f"; {lab(gi - 1)} has count {counts[gi - 1]}: if {_q(tok)} is one of its names, raise that count"
            if is_c_int(tok.strip(C_SPACE)) and val < 0:
                self.add(
                    "SHP_GROUP_COUNT",
                    f"{key} {lab(gi)}: count {tok} is negative; write the number of names that follow (0 or more)",
                    e.line,
                )
            else:
                self.add(
                    "SHP_GROUP_COUNT",
                    f"{key} {lab(gi)}: expected a count, found {_q(tok)} (the game reads it as {val}){prev}; "
                    "each group is 'count, name, name...'",
                    e.line,
                    animation=tok,
                )
        if res.short is not None:
            gi, want, have = res.short
            later = ""
            if gi + 1 < ng:
                later = f"; {', '.join(lab(j) for j in range(gi + 1, ng))} not reached"
            self.add(
                "SHP_GROUP_SHORT",
                f"{key} {lab(gi)}: count {want} but the list ends after {have} name(s): the game reads past "
                f"the end and crashes{later}; lower the count to {have} or add the missing names",
                e.line,
            )
        elif res.missing_from is not None:
            gi = res.missing_from
            miss = ", ".join(lab(j) for j in range(gi, ng))
            self.add(
                "SHP_GROUP_MISSING",
                f"{key} has {gi} of {ng} groups; missing: {miss}. The game crashes on a missing group: "
                f"write '0' for each empty group (e.g. {_example(kind)})",
                e.line,
            )
        if res.leftover:
            self.add(
                "SHP_GROUP_EXTRA",
                f"{key}: {len(res.leftover)} token(s) after the last group are ignored by the game: "
                f"{_q(' '.join(res.leftover))}; a group's count is too small or a name has a space",
                e.line,
            )

        # diagnoses: names with spaces, tabs
        if not res.clean:
            self.broken.add(kind)
            alt = _name_space_candidate(value, ng)
            if alt is not None:
                for gi, g in enumerate(alt.groups):
                    for name in g:
                        if " " in name:
                            self.add(
                                "SHP_NAME_SPACE",
                                f"{key} {lab(gi)}: the name {_q(name)} contains a space; the game splits names at "
                                f"spaces and reads {_q(name.split(' '))}; rename the animation without spaces "
                                f"(e.g. {_q(name.replace(' ', '_'))}) here and in the .mad",
                                e.line,
                                animation=name,
                            )
        if "\t" in value:
            tabbed = [t for t in tokens if "\t" in t]
            alt_msg = ""
            if not res.clean:
                alt_t = _parse_groups(_split_tabs(value), ng)
                if alt_t.clean:
                    alt_msg = " (with tabs as separators the list would read correctly)"
            self.add(
                "SHP_TAB_SEPARATOR",
                f"{key}: tabs are not separators, they stay inside tokens: {_q(tabbed)}{alt_msg}; a name "
                "with a tab in it matches no animation: separate counts and names with commas or spaces",
                e.line,
            )

        effective = [list(g) for g in groups]
        if kind == "dock" and counts[0] is not None and counts[1] is not None:
            c0 = max(counts[0], 0)
            c1 = max(counts[1], 0)
            g0, g1 = groups[0], groups[1]
            effective[0] = g0[:c1]
            effective[1] = g1[:c0]
            if c0 != c1:
                self.add(
                    "SHP_DOCK_COUNT_SWAP",
                    f"{key}: the wings-open group has {c0} name(s) and wings-close {c1}; the game swaps the two "
                    f"counts, so it uses {c1} wings-open and {c0} wings-close name(s); give both groups the same "
                    "number of names (repeat a name in the shorter one)",
                    e.line,
                )
            for gi, want, g in ((0, c1, g0), (1, c0, g1)):
                if want > len(g):
                    self.add(
                        "SHP_DOCK_SWAP_OVERRUN",
                        f"{key} {lab(gi)}: after the count swap the game reads {want} name(s) from a group of "
                        f"{len(g)}: it reads past the list (garbage, a crash or an abort); give the wings-open "
                        "and wings-close groups the same number of names",
                        e.line,
                    )
        return AnimGroups(kind=kind, key=key, line=e.line, groups=groups, effective=effective, counts=counts)


def _example(kind: str) -> str:
    if kind == "door":
        return "'1, Door_Open, 1, Door_Close'"
    return "'1, Open, 1, Close, 0, 0'"


def _ship_lod_hint(path: str | None) -> str:
    if not path:
        return "<ShipName>.lod"
    base = re.split(r"[\\/:]", path)[-1]
    stem = base.rsplit(".", 1)[0] if "." in base else base
    return f"{stem}.lod" if stem else "<ShipName>.lod"


# --- group tokenising and reading ---------------------------------------------------------


def _split_game(value: str) -> list[str]:
    """The game's split: commas and spaces only; empty tokens dropped."""
    # at most MAX_TOKENS + 1 (one more says the list is over the cap)
    return [m.group(0) for m in itertools.islice(_TOKEN_RE.finditer(value), MAX_TOKENS + 1)]


_TOKEN_RE = re.compile("[^, ]+")


def _split_tabs(value: str) -> list[str]:
    return [t for t in re.split("[, \t]", value) if t]


@dataclass
class _GroupRead:
    groups: list[list[str]]
    counts: list[int | None]  # None: not reached
    bad_counts: list[tuple[int, str, int]]  # (group, token, atoi value)
    short: tuple[int, int, int] | None  # (group, count, names available)
    missing_from: int | None  # first group whose count token is missing
    leftover: list[str]

    @property
    def clean(self) -> bool:
        return not self.bad_counts and self.short is None and self.missing_from is None and not self.leftover


def _parse_groups(tokens: list[str], ng: int) -> _GroupRead:
    groups: list[list[str]] = [[] for _ in range(ng)]
    counts: list[int | None] = [None] * ng
    bad: list[tuple[int, str, int]] = []
    short = None
    missing = None
    pos = 0
    n = len(tokens)
    for gi in range(ng):
        if pos >= n:
            missing = gi
            break
        tok = tokens[pos]
        pos += 1
        c = c_atoi(tok)
        if not is_c_int(tok.strip(C_SPACE)) or c < 0:
            bad.append((gi, tok, c))
        counts[gi] = c
        want = max(c, 0)
        names = tokens[pos : pos + want]
        pos += len(names)
        groups[gi] = names
        if len(names) < want:
            short = (gi, c, len(names))
            break
    leftover = tokens[pos:] if short is None and missing is None else []
    return _GroupRead(groups, counts, bad, short, missing, leftover)


def _name_space_candidate(value: str, ng: int) -> _GroupRead | None:
    """A reading that lines up if some names contain spaces, or None.

    Tries (1) commas only as separators, (2) adjacent non-integer tokens separated only by
    spaces joined into one name. Returns the first clean reading that has a name with a space.
    """
    cands: list[list[str]] = []
    cands.append([t.strip(" ") for t in value.split(",") if t.strip(" ")])
    # one pass: a run of names separated only by spaces becomes one name (parts joined at the end;
    # re-splitting the growing name per token made this quadratic)
    merged: list[list[str]] = []
    prev_end = None
    for m in re.finditer("[^, ]+", value):
        start, tok = m.start(), m.group(0)
        if (
            merged
            and prev_end is not None
            and value.find(",", prev_end, start) < 0
            and not is_c_int(tok)
            and not is_c_int(merged[-1][-1])
        ):
            merged[-1].append(tok)
        else:
            merged.append([tok])
        prev_end = m.end()
    cands.append([" ".join(parts) for parts in merged])
    for toks in cands:
        r = _parse_groups(toks, ng)
        if r.clean and any(" " in name for g in r.groups for name in g):
            return r
    return None
