"""``madview check``: what the game will do wrong with a ship, before you start the game.

The rules are PLAYBACK.md §6 and the facts of FORMATS.md. Each finding has a
stable code (listed in :data:`CODES` and docs/check-codes.md), a severity — *error*:
the game crashes, aborts or reads garbage; *warning*: it plays wrongly;
*info* — the file and line or byte offset, and a message saying what to change.

The parsers contribute their own codes (``SHP_*``, ``LOD_*``, ``SCRIPT_*``,
``MAD_*`` read errors); this module adds the cross-file rules.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from madview.errors import FormatError, MadviewError
from madview.findings import (
    ERROR,
    INFO,
    RANK,
    REGISTRY,
    VISIBLE_PX,
    WARNING,
    Finding,
    codes_in,
    make,
    px_severity,
)
from madview.findings import all_codes as _all_codes
from madview.formats import mad as mad_fmt

# Every code is defined once, in madview.findings.REGISTRY; these are views of it.
CODES = REGISTRY
BIG_CODES = codes_in("big")  # a .big named on the command line: reported once per archive
READER_CODES = codes_in("mad", "geo", "lif")  # the binary readers: FormatError or findings, with offsets


def all_codes() -> dict:
    """Every code any part of madview reports (the registry), sorted."""
    return _all_codes()


def _f(code: str, message: str, severity: str | None = None, **kw) -> Finding:
    return make(code, message, severity, **kw)


# --------------------------------------------------------------------------- MAD rules


def check_mad(mad, file: str | None) -> list[Finding]:
    out: list[Finding] = []
    anims = mad.animations
    table = getattr(mad, "track_table", None)  # None: not read from a file, no offsets

    def at_anim(i: int) -> int | None:
        return None if table is None else mad_fmt.HEADER_SIZE + 16 * i  # the animation's record

    def at_track(ti: int) -> int | None:
        return None if table is None else table + 48 * ti  # the track's record

    fps = float(mad.fps) if mad.fps and np.isfinite(mad.fps) and mad.fps > 0 else 30.0
    frame = 1.0 / fps

    seen: dict[str, str] = {}
    for i, a in enumerate(anims):
        if not a.name.strip():
            out.append(
                _f(
                    "MAD_ANIM_NAME_EMPTY",
                    f"animation {i} has an empty name; give it one",
                    file=file,
                    offset=at_anim(i),
                )
            )
        key = a.name.casefold()
        if key in seen and a.name.strip():
            out.append(
                _f(
                    "MAD_ANIM_NAME_DUP",
                    f"animation {i} {a.name!r} has the same name as {seen[key]!r}: the game always finds the first; rename one",
                    file=file,
                    animation=a.name,
                    offset=at_anim(i),
                )
            )
        seen.setdefault(key, a.name)
        if a.end == a.start:
            out.append(
                _f(
                    "MAD_EMPTY_WINDOW",
                    f"animation {a.name!r} starts and ends at {a.start:g} s",
                    file=file,
                    animation=a.name,
                    offset=at_anim(i),
                )
            )

    # windows on the one timeline, sorted by start time (the table is not in time order); each is
    # compared with the window that ends last among those starting before it
    order = sorted(range(len(anims)), key=lambda i: (anims[i].start, anims[i].end))
    latest = None
    for y in order:
        b = anims[y]
        if latest is not None:
            a = anims[latest]
            a_end, b_start = np.float32(a.end), np.float32(b.start)
            gap = float(b_start - a_end)
            # frame times are float32: late on a long timeline one frame measures up to an ulp short
            slack = 2.0 * float(np.spacing(max(abs(a_end), abs(b_start))))
            if gap < 0:
                out.append(
                    _f(
                        "MAD_WINDOW_OVERLAP",
                        f"animations {a.name!r} ({a.start:g}..{a.end:g} s) and {b.name!r} ({b.start:g}..{b.end:g} s) "
                        "overlap; move one so a stationary frame separates them",
                        file=file,
                        animation=b.name,
                        offset=at_anim(y),
                    )
                )
            elif gap < frame * (1 - 1e-4) - slack:
                out.append(
                    _f(
                        "MAD_WINDOW_GAP",
                        f"animations {a.name!r} and {b.name!r} are {gap * fps:.2f} frames apart "
                        "(Relic's files leave one stationary frame)",
                        file=file,
                        animation=b.name,
                        offset=at_anim(y),
                    )
                )
        if latest is None or np.float32(b.end) >= np.float32(anims[latest].end):
            latest = y

    names_seen: set[str] = set()
    last_end = float(np.float32(anims[-1].end) + np.float32(1.0)) if anims else None
    n_anims = len(anims)
    for ti, t in enumerate(mad.tracks):
        times = np.asarray(t.times, np.float32)
        label = f"track {ti} {t.name!r}"
        if t.name in names_seen:
            out.append(
                _f(
                    "MAD_TRACK_NAME_DUP",
                    f"{label}: another track has this name; only the first binds",
                    file=file,
                    objects=[t.name],
                    offset=at_track(ti),
                )
            )
        names_seen.add(t.name)
        bits = int(t.animation_bits)
        if bits >> n_anims:
            extra = [i for i in range(n_anims, 32) if bits >> i & 1]
            out.append(
                _f(
                    "MAD_BITS_RANGE",
                    f"{label}: animationBits has bits {extra} but the file has {n_anims} animations",
                    file=file,
                    objects=[t.name],
                    offset=at_track(ti),
                )
            )
        if not bits & ((1 << n_anims) - 1) and n_anims:
            out.append(
                _f(
                    "MAD_TRACK_UNUSED",
                    f"{label} takes part in no animation",
                    file=file,
                    objects=[t.name],
                    offset=at_track(ti),
                )
            )
        # TCB range
        bad = np.argwhere(np.abs(np.asarray(t.tcb, np.float32)) > 1.0)
        if len(bad):
            k, c = (int(v) for v in bad[0])
            what = ("tension", "continuity", "bias")[c]
            out.append(
                _f(
                    "MAD_TCB_RANGE",
                    f"{label} key {k}: {what} {float(t.tcb[k, c]):g} is outside -1..+1"
                    + (f" ({len(bad)} values in all)" if len(bad) > 1 else ""),
                    file=file,
                    objects=[t.name],
                    offset=at_track(ti),
                )
            )
        # padding keys
        n = len(times)
        starts = {np.float32(a.start) for i, a in enumerate(anims) if bits >> i & 1}
        if n and (times[0] != np.float32(-1.0)):
            if times[0] in starts or n < 3:
                out.append(
                    _f(
                        "MAD_PADDING_MISSING",
                        f"{label}: key 0 is at {float(times[0]):g} s, an animation's start; add a padding key at -1 s "
                        "that repeats the first real key",
                        file=file,
                        objects=[t.name],
                        offset=at_track(ti),
                    )
                )
            else:
                out.append(
                    _f(
                        "MAD_PADDING",
                        f"{label}: the leading padding key is at {float(times[0]):g} s, expected -1",
                        file=file,
                        objects=[t.name],
                        offset=at_track(ti),
                    )
                )
        elif n >= 3 and not np.array_equal(t.values[0], t.values[1]):
            out.append(
                _f(
                    "MAD_PADDING",
                    f"{label}: padding key 0 does not repeat key 1's values",
                    file=file,
                    objects=[t.name],
                    offset=at_track(ti),
                )
            )
        ends = {np.float32(a.end) for i, a in enumerate(anims) if bits >> i & 1}
        if n >= 3 and last_end is not None:
            if times[-1] != np.float32(last_end) and times[-1] in ends:
                out.append(
                    _f(
                        "MAD_PADDING_MISSING",
                        f"{label}: key {n - 1} is at {float(times[-1]):g} s, an animation's end; add a trailing "
                        f"padding key at {last_end:g} s (the table's last animation {anims[-1].name!r} ends at "
                        f"{anims[-1].end:g} s, + 1) that repeats the last real key",
                        file=file,
                        objects=[t.name],
                        offset=at_track(ti),
                    )
                )
            elif times[-1] != np.float32(last_end):
                out.append(
                    _f(
                        "MAD_PADDING",
                        f"{label}: the trailing padding key is at {float(times[-1]):g} s, expected {last_end:g} "
                        f"(the table's last animation {anims[-1].name!r} ends at {anims[-1].end:g} s, + 1)",
                        file=file,
                        objects=[t.name],
                        offset=at_track(ti),
                    )
                )
            elif not np.array_equal(t.values[-1], t.values[-2]):
                out.append(
                    _f(
                        "MAD_PADDING",
                        f"{label}: the trailing padding key does not repeat key {n - 2}'s values",
                        file=file,
                        objects=[t.name],
                        offset=at_track(ti),
                    )
                )
        # start / end keys (float-equal), per participating animation
        for i, a in enumerate(anims):
            if not bits >> i & 1:
                continue
            for code, edge, at in (("MAD_NO_START_KEY", "start", a.start), ("MAD_NO_END_KEY", "end", a.end)):
                if not np.any(times == np.float32(at)):
                    out.append(
                        _f(
                            code,
                            f"{label} takes part in {a.name!r} but has no key at its {edge} {at:.6g} s "
                            f"(frame {at * fps:.3f}); add a key at exactly that frame",
                            file=file,
                            objects=[t.name],
                            offset=at_track(ti),
                            animation=a.name,
                        )
                    )
    return out


# --------------------------------------------------------------------------- cross-file rules


#: below this many pixels (at the 1000-px framing) a difference of poses is not reported at all
NOISE_PX = 0.05


def _motion(ship):
    """A :class:`~madview.qa.motion.Motion` for a ship with a mesh and a bound .mad, else None."""
    if ship.mad is None or ship.markers_only or ship.geo is None:
        return None
    cached = getattr(ship, "_qa_motion", None)
    if cached is None:
        from madview.anim.pose import Rig
        from madview.qa.motion import Motion

        cached = Motion(ship, Rig.from_ship(ship))  # once per ship, shared by every rule
        ship._qa_motion = cached
    return cached


def _bound_motion(ship):
    """:func:`_motion` for a ship whose .shp binds its animations (what the game plays), else None."""
    return _motion(ship) if ship.shp is not None and ship.shp.bind_animations else None


def _anim_at(mad, i: int) -> int | None:
    """The file offset of animation ``i``'s record (None for a .mad not read from a file)."""
    return None if getattr(mad, "track_table", None) is None else mad_fmt.HEADER_SIZE + 16 * i


def _jump_fields(j) -> dict:
    return {"jump_units": round(j.units, 6), "jump_deg": round(j.deg, 6), "jump_px": round(j.px, 4)}


def _clips(ship):
    """(kind, what, at_start, anim index) of every clip the .shp lists that the .mad has: at_start
    says which end of the clip meets the rest pose (rest = open; the door's rest = closed)."""
    shp, mad = ship.shp, ship.mad
    names = {a.name.casefold(): i for i, a in reversed(list(enumerate(mad.animations)))}
    for kind, groups in shp.anims.items():
        door = kind == "door"
        rules = [(groups.open, door, "open"), (groups.close, not door, "close")]
        if not door:
            rules += [
                (groups.damaged_open, False, "damaged open"),
                (groups.damaged_close, True, "damaged close"),
            ]
        for clip_names, at_start, what in rules:
            for nm in clip_names:
                i = names.get(nm.casefold())
                if i is not None:
                    yield kind, what, at_start, i


def _check_rest_pose(ship) -> list[Finding]:
    """REST_POSE_JUMP: an open clip that does not end (a close clip that does not start) on the
    rest pose, sized by what the player sees."""
    out: list[Finding] = []
    motion = _bound_motion(ship)
    if motion is None:
        return out
    mad = ship.mad
    rest = motion.pose(None)
    for kind, what, at_start, i in _clips(ship):
        a = mad.animations[i]
        try:
            j = motion.jump(rest, motion.pose(i, a.start if at_start else a.end), i)
        except MadviewError:
            continue
        if not j.objects or j.px < NOISE_PX:
            continue
        edge = "starts" if at_start else "ends"
        out.append(
            _f(
                "REST_POSE_JUMP",
                f"{kind} {what} clip {a.name!r} {edge} away from the rest pose on {len(j.objects)} object(s) "
                f"({', '.join(j.objects[:6])}{' ...' if len(j.objects) > 6 else ''}): a jump of "
                f"{j.units:.4g} units / {j.deg:.3g} deg = {j.px:.3g} px at a 1000-px framing of the ship"
                + ("" if j.px >= VISIBLE_PX else " (below 1 px: nobody sees it)")
                + f"; make its {'first' if at_start else 'last'} key match the mesh's rest matrix",
                severity=px_severity(j.px),
                file=ship.files.get("mad"),
                offset=_anim_at(mad, i),
                objects=j.objects,
                animation=a.name,
                **_jump_fields(j),
            )
        )
    return out


def _check_clock(ship) -> list[Finding]:
    """CLIP_END_NOT_SHOWN: the game's 16 Hz clock stops a clip at its last tick before the end."""
    from madview.qa.motion import GAME_HZ, last_shown_time

    out: list[Finding] = []
    motion = _bound_motion(ship)
    if motion is None:
        return out
    mad = ship.mad
    done: set[int] = set()
    for _kind, _what, _at_start, i in _clips(ship):
        a = mad.animations[i]
        if i in done or a.loop or a.end <= a.start:
            continue
        done.add(i)
        last = last_shown_time(mad, i, GAME_HZ)
        if last == np.float32(a.end):
            continue
        try:
            j = motion.jump(motion.pose(i, a.end), motion.pose(i, last), i)
        except MadviewError:
            continue
        if j.px < VISIBLE_PX:
            continue
        dur = float(np.float32(a.end) - np.float32(a.start))
        out.append(
            _f(
                "CLIP_END_NOT_SHOWN",
                f"clip {a.name!r} lasts {dur:.6g} s, not a multiple of 1/{GAME_HZ} s: the game's {GAME_HZ} Hz "
                f"clock shows it last at {float(last - np.float32(a.start)):.6g} s and never shows its end pose, "
                f"{j.units:.4g} units / {j.deg:.3g} deg = {j.px:.3g} px away at a 1000-px framing "
                f"({', '.join(j.objects[:6])})",
                file=ship.files.get("mad"),
                offset=_anim_at(mad, i),
                objects=j.objects,
                animation=a.name,
                **_jump_fields(j),
            )
        )
    return out


def _resize_padding(ship, found: list[Finding]) -> list[Finding]:
    """The reader's MAD_PADDING for a trailing padding key that is not after the track's last
    real key. FORMATS.md puts it at the *table's* last window's end + 1 and shipped tables are
    not in time order, so shipped files have it; the game plays them smoothly (the curve is
    continuous, only its ease into the last key differs). So it is info, with the numbers: the
    last real segment evaluated with that key against with a key one second after the last real
    key; nothing under the noise."""
    mad, motion = ship.mad, _motion(ship)
    file = ship.files.get("mad")
    if mad is None or motion is None:
        return found
    late = {}
    for ti, t in enumerate(mad.tracks):
        times = np.asarray(t.times, np.float32)
        if len(times) >= 4 and times[-1] <= times[-2]:
            late[t.name] = ti
    targets = [
        f for f in found if f.code == "MAD_PADDING" and f.file == file and f.objects and f.objects[0] in late
    ]
    if not targets:
        return found
    import dataclasses

    from madview.anim.pose import Rig

    tracks = list(mad.tracks)
    for ti in late.values():
        t = tracks[ti]
        times = np.array(t.times, np.float32)
        times[-1] = np.float32(times[-2] + np.float32(1.0))
        tracks[ti] = dataclasses.replace(t, times=times)
    fixed = Rig(dataclasses.replace(mad, tracks=tracks, findings=[]), ship.objects, ship.parents, ship.rest)
    out = [f for f in found if f not in targets]
    for f in targets:
        t = mad.tracks[late[f.objects[0]]]
        seg0, seg1 = float(t.times[-3]), float(t.times[-2])  # the last real segment
        worst = None
        for ai, a in enumerate(mad.animations):
            if not t.takes_part(ai) or not (a.start <= seg0 and seg1 <= a.end):
                continue
            for tau in np.linspace(seg0, seg1, 17, dtype=np.float32):
                try:
                    j = motion.jump(fixed.pose(ai, float(tau)), motion.pose(ai, float(tau)), ai)
                except MadviewError:
                    continue
                if worst is None or j.px > worst.px:
                    worst = j
        if worst is None:
            out.append(f)
            continue
        if worst.px < NOISE_PX:
            continue
        out.append(
            dataclasses.replace(
                f,
                severity=INFO,
                message=f"{f.message}; as FORMATS.md places it (the table's last window's end + 1) the game "
                f"plays it smoothly: over that segment the pose is {worst.units:.4g} units / {worst.deg:.3g} deg "
                f"= {worst.px:.3g} px from what a padding key after the last real key gives",
                **_jump_fields(worst),
            )
        )
    return out


def _check_start_pose(ship) -> list[Finding]:
    """START_POSE_AT_NONE: MadStartInfo shows a closed-looking pose while the status stays none."""
    out: list[Finding] = []
    motion = _bound_motion(ship)
    shp, mad = ship.shp, ship.mad
    if motion is None or shp.start_info is None:
        return out
    si = shp.start_info
    from madview.anim.states import START_STATUS  # the three ship types that get a status

    special = START_STATUS.get(((ship.race or "").casefold(), ship.name.casefold()), {})
    index = {a.name.casefold(): i for i, a in reversed(list(enumerate(mad.animations)))}
    rest = motion.pose(None)
    for flag, nm, mode in ((si.placed, si.placed_name, "placed"), (si.built, si.built_name, "built")):
        if not flag or not nm or nm.casefold() not in index or mode in special:
            continue
        i = index[nm.casefold()]
        a = mad.animations[i]
        try:
            j = motion.jump(rest, motion.pose(i, a.start), i)
        except MadviewError:
            continue
        if j.px < VISIBLE_PX:
            continue
        out.append(
            _f(
                "START_POSE_AT_NONE",
                f"MadStartInfo starts the ship ({mode}) paused at the start of {a.name!r}, "
                f"{j.units:.4g} units / {j.deg:.3g} deg = {j.px:.3g} px from the rest (open) pose, but the game "
                f"keeps every kind's status at none for {ship.name}: a close request then plays its clip from "
                "the rest pose (the ship jumps open first), and an open request plays too",
                file=shp.path,
                line=si.line,
                objects=j.objects,
                animation=a.name,
                **_jump_fields(j),
            )
        )
    return out


def _did_you_mean(name: str, names: list[str], after: Sequence[str] = ()) -> tuple[str | None, bool]:
    """The .mad name ``name`` most likely means, and whether a space broke it: ``name`` joined with
    the tokens that follow it (``after``) when that is a .mad name, else the closest spelling
    (None when nothing is close)."""
    import difflib

    by_key = {n.casefold(): n for n in reversed(names)}
    joined = [name]
    for tok in after:
        joined = [j + sep + tok for j in joined for sep in ("", "_", " ")]
        for j in joined:
            if j.casefold() in by_key:
                return by_key[j.casefold()], True
    close = difflib.get_close_matches(name.casefold(), list(by_key), n=1, cutoff=0.6)
    return (by_key[close[0]] if close else None), False


def _meant(guess: str | None, broken: bool, name: str) -> str:
    """'; did you mean X?' (saying why when a space broke the name), or ''."""
    if guess is None:
        return ""
    if broken:
        return f"; did you mean {guess!r}? (a space after {name!r} broke it in two)"
    return f"; did you mean {guess!r}?"


def _check_shp_names(ship) -> list[Finding]:
    """SHP_ANIMS_WITHOUT_MAD, SHP_ANIM_MISSING (each name, each group), SHP_STARTINFO_ANIM_MISSING:
    every missing name on its own, with the .mad name it most likely means."""
    out: list[Finding] = []
    shp, mad = ship.shp, ship.mad
    if shp is None or not shp.bind_animations:
        return out
    listed = any(any(g) for grp in shp.anims.values() for g in grp.effective)
    if mad is None:
        if listed and not ship.files.get("mad"):  # (a .mad that is there but unreadable has its own finding)
            first = min(shp.anims.values(), key=lambda g: g.line)
            out.append(
                _f(
                    "SHP_ANIMS_WITHOUT_MAD",
                    f"{', '.join(g.key for g in shp.anims.values())} list animations but no {ship.name}.mad "
                    "was loaded; put it beside the .shp or remove the lists",
                    file=shp.path,
                    line=first.line,
                )
            )
        return out
    all_names = [a.name for a in mad.animations]
    have = {n.casefold() for n in all_names}
    names = ", ".join(all_names) or "none"
    for grp in shp.anims.values():
        for gi, g in enumerate(grp.effective):
            for nm in g:
                if nm.casefold() not in have:
                    out.append(
                        _f(
                            "SHP_ANIM_MISSING",
                            f"{grp.key} group {gi + 1} names {nm!r}, which {ship.files.get('mad')} lacks"
                            f"{_meant(*_did_you_mean(nm, all_names), nm)} (it has {names}); the game aborts",
                            file=shp.path,
                            line=grp.line,
                            animation=nm,
                        )
                    )
    si = shp.start_info
    if si is not None:
        entry = shp.script.get("MadStartInfo")
        toks = _start_tokens(entry.value if entry is not None else "")
        for idx, flag, nm, what in (
            (1, si.placed, si.placed_name, "placed"),
            (3, si.built, si.built_name, "built"),
        ):
            if flag and nm and nm.casefold() not in have:
                after = _tokens_after(toks, idx, nm)
                guess, broken = _did_you_mean(nm, all_names, after)
                hint = _meant(guess, broken, nm)
                fix = _start_fix(toks, idx, after, guess) if guess is not None and broken else ""
                out.append(
                    _f(
                        "SHP_STARTINFO_ANIM_MISSING",
                        f"MadStartInfo ({what}) names {nm!r}, which the .mad lacks{hint} (it has {names}){fix}",
                        file=shp.path,
                        line=si.line,
                        animation=nm,
                    )
                )
    return out


def _start_tokens(value: str) -> list[str]:
    """A MadStartInfo value's tokens, split at commas and spaces as the .shp reader splits them."""
    import re

    from madview.formats.script import C_SPACE

    return [t for t in re.split("[," + re.escape(C_SPACE) + "]+", value) if t]


def _tokens_after(toks: list[str], idx: int, name: str) -> list[str]:
    """The tokens after the name at ``idx`` up to the next flag (an integer) or the end: what a space
    in the name split off."""
    from madview.formats.script import is_c_int

    if idx >= len(toks) or toks[idx] != name:
        return []
    after = []
    for t in toks[idx + 1 :]:
        if is_c_int(t) and idx == 1:
            break
        after.append(t)
    return after


def _start_fix(toks: list[str], idx: int, after: list[str], guess: str) -> str:
    """'; write ...' with the broken name mended, when the rest of the line has the four fields."""
    from madview.formats.script import is_c_int

    fixed = toks[:idx] + [guess] + toks[idx + 1 + len(after) :]
    if len(fixed) != 4 or not (is_c_int(fixed[0]) and is_c_int(fixed[2])):
        return ""
    return f"; write 'MadStartInfo {fixed[0]} , {fixed[1]} , {fixed[2]} , {fixed[3]}'"


def _check_damaged_only(ship) -> list[Finding]:
    """SHP_DAMAGED_ONLY: a normal group empty while its damaged variant lists clips."""
    out: list[Finding] = []
    shp = ship.shp
    if shp is None or not shp.bind_animations:
        return out
    for kind, grp in shp.anims.items():
        if kind == "door":
            continue
        for action in ("open", "close"):
            normal, damaged = getattr(grp, action), getattr(grp, "damaged_" + action)
            if normal or not damaged:
                continue
            out.append(
                _f(
                    "SHP_DAMAGED_ONLY",
                    f"{grp.key}: the {action} group is empty but the damaged {action} group lists "
                    f"{', '.join(map(repr, damaged))}: a healthy ship (health at or above the threshold) plays "
                    f"nothing on {action}; list the clip in the {action} group too",
                    file=shp.path,
                    line=grp.line,
                )
            )
    return out


# --------------------------------------------------------------------------- levels of detail

#: the closest the game's camera comes to the ship it looks at (Camera.c CAMERA_MIN_ZOOMOUT_DISTANCE,
#: the camera's closestZoom; a ship's own minimumZoomDistance can only keep the camera further off)
CAMERA_CLOSEST = 10.0


def _lod_line(ship, key: str, level) -> int | None:
    lod = ship.lod
    entry = lod.script.get(key) if lod is not None and lod.script is not None else None
    return entry.line if entry is not None else level.line


def _units(x: float) -> str:
    return "infinity" if x == float("inf") else f"{x:.4g} units"


def _check_lod_switches(ship) -> list[Finding]:
    """The switch values as the game uses them (PLAYBACK.md §7): unset keys, no hysteresis,
    distances that do not grow, a level the ship never comes back from."""
    from madview import lod as lod_model
    from madview.ship import lod_table

    out: list[Finding] = []
    if ship.lod is None:
        return out
    table = lod_table(ship)
    lv = table.levels
    last = table.n - 1
    s = lod_model.DEFAULT_SCALE
    file = ship.files.get("lod")

    def add(code: str, message: str, key: str, level) -> None:
        out.append(_f(code, message, file=file, line=_lod_line(ship, key, level)))

    for n in range(last):  # every level that has a next level
        for key, is_set in ((f"bOn{n}", lv[n].b_on_set), (f"bOff{n}", lv[n].b_off_set)):
            if not is_set:
                add(
                    "LOD_SWITCH_UNSET",
                    f"{key} is not set: the game keeps whatever the previous .lod it read left there (0 when "
                    f"none did{', which shows level 1 at any distance' if key == 'bOff0' else ''}), so when level "
                    f"{n + 1 if key.startswith('bOff') else n} shows depends on which ship loaded before; write {key}",
                    f"type{n}",
                    lv[n],
                )
        if lv[n].b_on_set and lv[n].b_off_set and lv[n].b_on >= lv[n].b_off:
            add(
                "LOD_NO_HYSTERESIS",
                f"bOn{n} {lv[n].b_on:g} is not below bOff{n} {lv[n].b_off:g}: no hysteresis; around "
                f"{_units(table.out_distance(n, s))} (at scale {s:g}) the ship flickers between levels {n} and "
                f"{n + 1}; Relic's tuning writes bOn{n} = 0.9 x bOff{n} = {0.9 * lv[n].b_off:g}",
                f"bOn{n}",
                lv[n],
            )
        if lv[n].b_on_set and table.in_distance(n, s) < CAMERA_CLOSEST:
            add(
                "LOD_NO_WAY_BACK",
                f"bOn{n} {lv[n].b_on:g}: the game steps back in to level {n} only inside "
                f"{_units(table.in_distance(n, s))} (at scale {s:g}), nearer than the camera ever comes "
                f"({CAMERA_CLOSEST:g} units): once level {n + 1} shows, level {n} never comes back; write bOn{n} "
                f"= 0.9 x bOff{n}",
                f"bOn{n}",
                lv[n],
            )
        if n + 1 < last:
            for key, vals, sets, way in (
                ("bOff", (lv[n].b_off, lv[n + 1].b_off), (lv[n].b_off_set, lv[n + 1].b_off_set), "out"),
                ("bOn", (lv[n].b_on, lv[n + 1].b_on), (lv[n].b_on_set, lv[n + 1].b_on_set), "in"),
            ):
                if all(sets) and vals[1] <= vals[0]:
                    add(
                        "LOD_SWITCH_ORDER",
                        f"{key}{n + 1} {vals[1]:g} is not above {key}{n} {vals[0]:g}: on the way {way} the game "
                        f"steps past level {n + 1} in the same frame, so it is never shown going {way}; make "
                        f"{key}{n} < {key}{n + 1}",
                        f"{key}{n + 1}",
                        lv[n + 1],
                    )
    if last > 0:
        end = lv[last]
        back = table.out_distance(last, s)  # the game steps in from the last level only inside this
        key = f"bOff{last}"
        if not end.b_off_set or back < CAMERA_CLOSEST:
            what = (
                f"{key} is not set (the game uses what another .lod left, 0 when none did)"
                if not end.b_off_set
                else (
                    f"{key} {end.b_off:g} is {_units(back)} (at scale {s:g}), nearer than the camera ever comes "
                    f"({CAMERA_CLOSEST:g} units)"
                )
            )
            unless = "" if end.b_off_set else " (unless an earlier .lod left a large value there)"
            add(
                "LOD_NO_WAY_BACK",
                f"{what}: the game tests the last level's bOff too, so once the ship drops to level {last} "
                f"({end.type}) it never comes back as the camera closes in{unless}; write {key} 10e20 (Relic's "
                "REALlyBig)",
                key,
                end,
            )
        elif back < table.in_distance(last - 1, s):
            add(
                "LOD_NO_WAY_BACK",
                f"{key} {end.b_off:g} is {_units(back)} (at scale {s:g}), less than the "
                f"{_units(table.in_distance(last - 1, s))} at which bOn{last - 1} brings level {last - 1} back: "
                f"the game tests the last level's bOff too, so the ship stays at level {last} ({end.type}) until "
                f"the camera is within {_units(back)}; write {key} 10e20 (Relic's REALlyBig)",
                key,
                end,
            )
    return out


def _check_lod_binding(ship) -> list[Finding]:
    """LOD_PART_STILL and LOD_HIERARCHY_DIFFERS: each mesh level binds the tracks on its own."""
    from madview import lod as lod_model
    from madview.ship import level_geo, level_objects, lod_table

    out: list[Finding] = []
    mad = ship.mad
    if (
        mad is None
        or ship.lod is None
        or ship.markers_only
        or (ship.shp is not None and not ship.shp.bind_animations)
    ):
        return out
    objects: dict[int, Sequence[str]] = dict(level_objects(ship))
    if len(objects) < 2:
        return out
    table = lod_table(ship)
    s = lod_model.DEFAULT_SCALE
    anims = [a.name for a in mad.animations]
    tracks = [(t.name, [a for i, a in enumerate(anims) if t.animation_bits >> i & 1]) for t in mad.tracks]
    levels = sorted(objects)
    base = levels[0]
    lod_file = ship.files.get("lod")
    by_index = {lv.index: lv for lv in table.levels}
    for part in lod_model.still_parts(table, tracks, objects, s):
        lv = by_index[part.level]
        mesh = level_geo(ship, part.level)
        shown = getattr(mesh, "path", None) or lv.mesh_file
        near = (
            f"; the level has {part.near!r} instead (names are exact and case-sensitive, the (n) suffix counts)"
            if part.near
            else "; the level has no object of that name"
        )
        clips = ", ".join(part.animations[:6]) + (" ..." if len(part.animations) > 6 else "")
        out.append(
            _f(
                "LOD_PART_STILL",
                f"track {part.track!r} moves object {part.track!r} at LOD {base} but binds to no object at LOD "
                f"{part.level} ({shown}){near}: from {_units(part.distance)} on (where LOD {part.level} appears, at "
                f"scale {s:g}) the part stands still at its rest pose in {clips}",
                file=lod_file,
                line=_lod_line(ship, f"pMeshFile{part.level}", lv),
                objects=[part.track],
            )
        )
    moving = {t for t, a in tracks if a} & set(objects[base])

    def parents(level: int) -> dict[str, str | None]:
        g = level_geo(ship, level)
        if g is None:
            return {}
        out_p: dict[str, str | None] = {}
        for o in g.objects:
            p = g.objects[o.parent].name if 0 <= o.parent < len(g.objects) else None
            out_p.setdefault(o.name, p)
        return out_p

    p0 = parents(base)
    for level in levels[1:]:
        pn = parents(level)
        differ = [
            (o, p0.get(o), pn[o]) for o in objects[base] if o in moving and o in pn and pn[o] != p0.get(o)
        ]
        if not differ:
            continue
        o, a, b = differ[0]
        more = (
            f" ({len(differ)} animated objects in all: {', '.join(d[0] for d in differ[:6])})"
            if len(differ) > 1
            else ""
        )
        out.append(
            _f(
                "LOD_HIERARCHY_DIFFERS",
                f"at LOD {level} the animated object {o!r} hangs under {b or 'no parent'!r}, at LOD {base} under "
                f"{a or 'no parent'!r}{more}: its track moves it relative to another parent there",
                file=lod_file,
                line=_lod_line(ship, f"pMeshFile{level}", by_index[level]),
                objects=[d[0] for d in differ],
            )
        )
    return out


# --------------------------------------------------------------------------- the rules, per file kind
#: file kind -> (rule, what it does); a "mad" rule takes (MadFile, shown path), a "ship" rule a
#: loaded Ship, a "big" rule (BigArchive, shown path). A new rule is a function and a line here.
RULES: dict[str, list[tuple]] = {
    "mad": [(check_mad, "checking the .mad")],
    "ship": [
        (_check_shp_names, "checking the .shp's animation names"),
        (_check_rest_pose, "checking clips against the rest pose"),
        (_check_clock, "checking clips against the game's 16 Hz clock"),
        (_check_start_pose, "checking the MadStartInfo start pose"),
        (_check_damaged_only, "checking the damaged groups"),
        (_check_lod_switches, "checking the .lod's switch distances"),
        (_check_lod_binding, "checking the binding at each level of detail"),
    ],
    "big": [],  # filled below (_lookup_findings)
}


def _internal(e: Exception, shown: str, what: str) -> Finding:
    return _f(
        "CHECK_INTERNAL",
        f"madview failed while {what} ({type(e).__name__}: {e}); the other checks of this ship still ran; "
        "please report this with the file",
        file=shown,
    )


def _run(out: list[Finding], shown: str, what: str, fn, *args) -> None:
    """``out += fn(*args)``; a bug in one rule becomes a CHECK_INTERNAL finding, not a lost ship."""
    try:
        out += fn(*args)
    except Exception as e:
        out.append(_internal(e, shown, what))


def check_ship(arg, data=None) -> list[Finding]:
    """All findings for one ship (a .shp, .mad or .geo path, or ARCHIVE.big:PATH). Never raises."""
    from madview.ship import finding_of, load_ship

    shown = str(arg)
    try:
        # tolerant: a missing or broken LOD, mesh, texture or .mad is a finding, and the other
        # files are still loaded and checked (ship.py owns finding files, here as everywhere)
        ship = load_ship(arg, data=data, tolerant=True)
    except MadviewError as e:
        return [finding_of(e, shown)]
    except Exception as e:
        return [_internal(e, shown, "loading the ship")]
    out = list(ship.findings)
    seen_tex: set[int] = set()
    for textures, _files in ship.lod_textures or [(ship.textures, ship.texture_files)]:
        for tex in textures.values():
            if tex is not None and id(tex) not in seen_tex:
                seen_tex.add(id(tex))
                out += getattr(tex, "findings", [])
    if ship.mad is not None:
        for fn, what in RULES["mad"]:
            _run(out, shown, what, fn, ship.mad, ship.files.get("mad"))
    for fn, what in RULES["ship"]:
        _run(out, shown, what, fn, ship)
    try:
        out = _resize_padding(ship, out)
    except Exception as e:
        out.append(_internal(e, shown, "sizing the padding keys' effect"))
    return out


# --------------------------------------------------------------------------- archives


def _toc_at(arc, index: int) -> int:
    from madview.formats import big

    return big.HEADER_SIZE + index * int(getattr(arc, "entry_size", big.CLASSIC_ENTRY_SIZE))


def _names(entries, n: int = 5) -> str:
    shown = ", ".join(repr(e.name) for e in entries[:n])
    return shown + (f" and {len(entries) - n} more" if len(entries) > n else "")


def _lookup_findings(arc, shown: str) -> list[Finding]:
    """Replay the game's lookup of every entry's own name (BIG.md §4): which it cannot find,
    which only HomeworldSDL finds, which it confuses with another entry."""
    from madview.formats import big

    entries = arc.entries
    if not entries:
        return []
    # every entry at once, in arrays (a TOC of 300,000 entries: no dict or tuple per entry)
    pairs = arc.pair_array
    first, other = arc.lookup(big.CRC_SHIPPED)
    lost = first < 0
    by_sdl = lost & arc.finds_itself(big.CRC_SDL)
    right = (pairs == arc.key_crcs(big.CRC_SHIPPED)) | (pairs == arc.key_crcs(big.CRC_SDL))
    mixed = np.flatnonzero(~lost & (other >= 0)).tolist()
    confused = [(entries[i], entries[int(other[i])]) for i in mixed]
    sdl_only = [entries[i] for i in np.flatnonzero(by_sdl).tolist()]
    # right CRCs, but the binary search of a badly sorted TOC passes it by
    missed = [entries[i] for i in np.flatnonzero(lost & ~by_sdl & right).tolist()]
    mismatch = [entries[i] for i in np.flatnonzero(lost & ~by_sdl & ~right).tolist()]

    out: list[Finding] = []
    if arc.sorted and bool(np.any(pairs[1:] < pairs[:-1])):
        if missed:
            out.append(
                _f(
                    "BIG_NOT_SORTED",
                    f"flags say the TOC is sorted but it is not in (CRC1, CRC2) order: the game's binary search "
                    f"misses {len(missed)} entr(ies), {_names(missed)}, and cannot find those files; "
                    "sort the TOC (rebuild the archive with biggie) or clear flags bit 0",
                    file=shown,
                    offset=_toc_at(arc, missed[0].index),
                )
            )
        else:
            out.append(
                Finding(
                    "BIG_NOT_SORTED",
                    WARNING,
                    "flags say the TOC is sorted but it is not in (CRC1, CRC2) order; the game's binary search "
                    "still finds every entry whose CRCs are right (only entries it could not find anyway are out "
                    "of place): sort the TOC (rebuild with biggie) or clear flags bit 0",
                    file=shown,
                    offset=11,
                )
            )
    for code, entries, what, why in (
        (
            "BIG_CRC_MISMATCH",
            mismatch,
            "whose name CRCs are not those of their names",
            "the game cannot find them; rebuild the archive (biggie computes the CRCs)",
        ),
        (
            "BIG_CRC_SDL_ONLY",
            sdl_only,
            "with HomeworldSDL's name CRCs",
            "Relic's game cannot find them (HomeworldSDL can); build with Relic's biggie for the original game",
        ),
    ):
        if entries:
            out.append(
                _f(
                    code,
                    f"{len(entries)} entr(ies) {what}, {_names(entries)}: {why}",
                    file=shown,
                    offset=_toc_at(arc, entries[0].index),
                )
            )
    if confused:
        e, other = confused[0]
        more = f" ({len(confused)} entries in all)" if len(confused) > 1 else ""
        out.append(
            _f(
                "BIG_CRC_COLLISION",
                f"asked for {e.name!r} the game can read {other.name!r} instead: their name CRCs "
                f"({e.crc1:#010x}, {e.crc2:#010x}) are the same{'' if arc.sorted else ' and so is their length'}"
                f"{more}; rename one of them",
                file=shown,
                offset=_toc_at(arc, e.index),
            )
        )
    return out


_REPLAYED = {"BIG_NOT_SORTED", "BIG_CRC_MISMATCH", "BIG_CRC_COLLISION"}  # _lookup_findings has these
RULES["big"].append((_lookup_findings, "replaying the game's lookup of the archive's names"))


def check_archive(path) -> list[Finding]:
    """The findings of a ``.big`` itself (not of the ships in it). Never raises."""
    from madview.formats import big

    shown = str(path)
    try:
        arc = big.BigArchive(path)
    except FormatError as e:
        return [_f("BIG_UNREADABLE", str(e), file=shown, offset=e.offset)]
    except MadviewError as e:
        return [_f("BIG_UNREADABLE", str(e), file=shown)]
    except Exception as e:
        return [_internal(e, shown, "opening the archive")]
    out: list[Finding] = []
    try:
        for f in arc.findings:
            if f.code in _REPLAYED:
                continue
            sev = CODES[f.code][0] if f.code in CODES else f.severity
            out.append(
                Finding(
                    f.code, sev, f.message, file=shown, line=f.line, offset=f.offset, objects=list(f.objects)
                )
            )
    except Exception as e:
        out.append(_internal(e, shown, "reading the archive's findings"))
    for fn, what in RULES["big"]:
        _run(out, shown, what, fn, arc, shown)
    return out


def _archive_named(arg) -> str | None:
    """The archive a command-line path names (``X.big`` or ``X.big:PATH``), as found on disk."""
    from madview import datasource

    s = str(arg)
    if ".big:" in s.lower() and not os.path.isfile(s):
        split = datasource.split_archive_arg(s)
        return split[0] if split is not None and os.path.isfile(split[0]) else None
    if s.lower().endswith(".big") and not os.path.isdir(s):
        return datasource.resolve_archive(s)  # any letter case, like ARCHIVE.big:PATH
    return None


def find_ships(paths: Iterable[str]) -> list[str]:
    """Expand folders to every .shp below them (sorted); keep files and archive members as given."""
    out = []
    for p in paths:
        s = str(p)
        if ".big:" in s.lower():
            out.append(s)
            continue
        pp = Path(s)
        arc = _archive_named(s) if pp.suffix.lower() == ".big" else None
        if arc is not None:
            out += _ships_in_archive(Path(arc))
        elif pp.is_dir():
            found = sorted(str(f) for f in pp.rglob("*") if f.suffix.lower() == ".shp" and f.is_file())
            if not found:
                raise MadviewError(f"{s}: no .shp files in this folder")
            out += found
        elif not pp.exists() and _archive_named(s) is None:
            raise MadviewError(f"{s}: no such file or folder")
        else:
            out.append(s)
    return _unique(out)


def _unique(ships: list[str]) -> list[str]:
    """Each ship once, in first-seen order (``check R1 R1/Kestrel.shp`` names Kestrel twice)."""
    seen: set[str] = set()
    out = []
    for s in ships:
        key = _ship_key(s)
        if key not in seen:
            seen.add(key)
            out.append(s)
    return out


def _ship_key(s: str) -> str:
    return s.lower().replace("/", "\\") if ".big:" in s.lower() else str(Path(s).resolve())


def _ships_in_archive(path: Path) -> list[str]:
    from madview.formats import big

    try:
        arc = big.BigArchive(path)
    except FormatError:
        return []  # check_archive reports it (BIG_UNREADABLE)
    # entries with unsafe names are never served (BIG_UNSAFE_NAME says so once)
    return [f"{path}:{e.name}" for e in arc.entries if e.name.lower().endswith(".shp") and not e.unsafe]


def _check_one(args):
    arg, data = args
    return check_ship(arg, data)


@dataclass
class Checked:
    """What ``madview check`` found for one ship (or one archive named on the command line)."""

    pack: str  # the command-line PATH it was found under
    name: str  # the ship as found (a path, or ARCHIVE.big:PATH), or the archive
    kind: str  # "ship" or "archive"
    findings: list[Finding]
    min_severity: str = "info"  # what a report shows of it (the findings are all there)


def check_report(
    paths, data=None, jobs: int | None = None, progress: bool | None = None, configs=None
) -> list[Checked]:
    """Findings per ship for every ship the paths name, grouped by the PATH (the pack) they were
    found under; each archive named (``X.big``, ``X.big:PATH``) comes first with its own
    findings, once. ``configs`` (a :class:`madview.qa.config.Configs`) applies each pack's
    ``madview.toml``."""
    paths = [str(p) for p in paths]
    archives: dict[str, tuple[str, str]] = {}
    for p in paths:
        a = _archive_named(p)
        if a is not None:
            archives.setdefault(os.path.realpath(a), (p, a))
    out = [Checked(p, a, "archive", check_archive(a)) for p, a in archives.values()]
    unreadable = {f.message for c in out for f in c.findings if f.code == "BIG_UNREADABLE"}
    ships: list[tuple[str, str]] = []
    seen: set[str] = set()
    for p in paths:
        for s in find_ships([p]):
            if _ship_key(s) not in seen:
                seen.add(_ship_key(s))
                ships.append((p, s))
    if progress is None:
        progress = sys.stderr.isatty()
    jobs = jobs or max(1, min(len(ships), os.cpu_count() or 1))
    results: list[list[Finding]] = []
    work = [(s, data) for _, s in ships]
    bar = None
    if progress and len(ships) > 1:
        from tqdm import tqdm

        bar = tqdm(total=len(ships), unit="ship", file=sys.stderr, leave=False)
    if jobs > 1 and len(ships) > 1:
        # a few ships per task: one round trip per ship would cost as much as a small ship's check
        chunk = max(1, min(16, len(work) // (jobs * 4)))
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            for r in ex.map(_check_one, work, chunksize=chunk):
                results.append(r)
                if bar:
                    bar.update()
    else:
        for w in work:
            results.append(_check_one(w))
            if bar:
                bar.update()
    if bar:
        bar.close()
    for (p, s), r in zip(ships, results):
        out.append(Checked(p, s, "ship", [f for f in r if f.message not in unreadable]))
    if configs is not None:
        for c in out:
            c.findings = configs.for_ship(c.name).apply(c.findings)
    return out


def check_paths(paths, data=None, jobs: int | None = None, progress: bool | None = None) -> list[Finding]:
    """Findings for every ship the paths name; each archive named (``X.big``, ``X.big:PATH``)
    adds its own findings once, before those of its ships."""
    return [f for c in check_report(paths, data, jobs, progress) for f in c.findings]


def exit_code(findings: list[Finding], fail_on: str = ERROR) -> int:
    """1 when any finding is ``fail_on`` or worse (an error, by default), else 0."""
    return 1 if any(RANK[f.severity] >= RANK[fail_on] for f in findings) else 0
