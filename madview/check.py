"""``madview check``: what the game will do wrong with a ship, before you start the game.

The rules are PLAYBACK.md §6 and the facts of FORMATS.md. Each finding has a
stable code (listed in :data:`CODES` and the README), a severity — *error*:
the game crashes, aborts or reads garbage; *warning*: it plays wrongly;
*info* — the file and line or byte offset, and a message saying what to change.

The parsers contribute their own codes (``SHP_*``, ``LOD_*``, ``SCRIPT_*``,
``MAD_*`` read errors); this module adds the cross-file rules.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from madview.errors import FormatError, MadviewError
from madview.findings import ERROR, INFO, WARNING, Finding

# code -> (severity, what it means)
CODES: dict[str, tuple[str, str]] = {
    "FILE_UNREADABLE": (
        ERROR,
        "a file is there but cannot be read (an I/O or permission error, or a read error without a code of its own)",
    ),
    "FILE_MISSING": (ERROR, "a file the ship needs is not found"),
    "MAD_NO_START_KEY": (
        ERROR,
        "a participating track has no key exactly (float-equal) at the animation's start: the game reads past its arrays",
    ),
    "MAD_NO_END_KEY": (WARNING, "a participating track has no key exactly at the animation's end"),
    "MAD_WINDOW_OVERLAP": (WARNING, "two animation windows overlap on the timeline: no stationary frame between them"),
    "MAD_WINDOW_GAP": (INFO, "two animation windows are closer than one frame (no stationary frame between them)"),
    "MAD_PADDING_MISSING": (
        ERROR,
        "a track lacks a padding key (the leading one at -1 s, or the trailing one at the table's last end + 1 s): "
        "its first or last segment reads a key outside the array",
    ),
    "MAD_PADDING": (WARNING, "a padding key has the wrong time or does not repeat its neighbouring real key"),
    "MAD_TCB_RANGE": (WARNING, "a key's tension, continuity or bias is outside -1..+1"),
    "MAD_ANIM_NAME_EMPTY": (WARNING, "an animation has an empty name"),
    "MAD_ANIM_NAME_DUP": (WARNING, "two animations have the same name (case-insensitive): the game finds the first"),
    "MAD_TRACK_NAME_DUP": (WARNING, "two tracks have the same name: only the first binds"),
    "MAD_BITS_RANGE": (INFO, "a track's animationBits name animations the file does not have"),
    "MAD_TRACK_UNUSED": (INFO, "a track takes part in no animation"),
    "MAD_EMPTY_WINDOW": (WARNING, "an animation's start and end times are equal"),
    "TRACK_UNBOUND": (
        WARNING,
        "a track binds to no mesh object (names are case-sensitive); info when it takes part in no animation",
    ),
    "OBJECT_NOT_ANIMATED": (INFO, "mesh objects that no animation moves"),
    "SHP_ANIM_MISSING": (ERROR, "a .shp directive names an animation the .mad lacks: the game aborts"),
    "SHP_STARTINFO_ANIM_MISSING": (ERROR, "MadStartInfo names an animation the .mad lacks: the game aborts"),
    "SHP_ANIMS_WITHOUT_MAD": (ERROR, "the .shp lists Mad* animations but no .mad is loaded"),
    "REST_POSE_JUMP": (
        WARNING,
        "an open clip does not end (or a close clip does not start) on the rest pose: visible jump in the game",
    ),
    "MAD_NOT_BOUND": (WARNING, "a .mad exists beside the .shp but BindAnimations is missing: the game ignores it"),
    "MAD_MISSING": (ERROR, "BindAnimations is set but the .mad is not found"),
    "PATH_NOT_RACE_RELATIVE": (
        WARNING,
        "a LODFile or pMeshFile path is found only from the data root, not relative to the race directory "
        "where the game looks",
    ),
    "MESH_MISSING": (ERROR, "a level of detail names a mesh file that is not found"),
    "TEXTURE_MISSING": (WARNING, "a material names a texture whose .lif is not found"),
    "CHECK_INTERNAL": (ERROR, "madview failed while checking this ship (a bug in madview: please report it)"),
}

# A .big named on the command line (ARCHIVE.big or ARCHIVE.big:PATH): reported once per archive.
# BIG_NOT_SORTED / BIG_CRC_* come from a replay of the game's own lookup (BIG.md §4), the others
# from madview.formats.big's findings, with the severities below.
BIG_CODES: dict[str, tuple[str, str]] = {
    "BIG_UNREADABLE": (
        ERROR,
        "the archive cannot be read (bad magic, a short header or TOC, an entry past the end of the file, "
        "a bad name length, duplicate names): the game reads garbage or fails on it",
    ),
    "BIG_UNSAFE_NAME": (
        WARNING,
        "a stored name has '..', is absolute, names a drive or holds ':' or control characters: "
        "madview never serves or extracts it, and an extractor may write it outside its folder",
    ),
    "BIG_NAME_TERMINATOR": (INFO, "a stored name is not followed by its 0 byte: the game skips that byte unread"),
    "BIG_COMPRESSION_TYPE": (
        INFO,
        "an entry's compressionType is neither 0 nor 1: the game reads any non-zero type as LZSS "
        "(so does madview); some extractors treat it as stored",
    ),
    "BIG_NOT_SORTED": (
        ERROR,
        "the TOC is flagged sorted but is not in (CRC1, CRC2) order, and the game's binary search misses "
        "entries: it cannot find those files (warning when it still finds every entry whose CRCs are right)",
    ),
    "BIG_CRC_MISMATCH": (
        ERROR,
        "an entry's stored name CRCs are not those of its name (either variant): the game cannot find the file",
    ),
    "BIG_CRC_SDL_ONLY": (
        WARNING,
        "an entry's name CRCs are HomeworldSDL's variant (odd-length names): Relic's game cannot find the file, "
        "HomeworldSDL can",
    ),
    "BIG_DUPLICATE_NAME": (
        WARNING,
        "two entries whose names differ only in letter case or slashes: the game's lookup reads one of them "
        "(the finding says which and why), the other is never used",
    ),
    "BIG_CRC_COLLISION": (
        ERROR,
        "the game's lookup (name CRCs only when sorted; length and CRCs when not) cannot tell two entries apart: "
        "asked for one, it can read the other",
    ),
}
CODES.update(BIG_CODES)

# The binary readers (madview/formats/mad.py, geo.py, lif.py) raise FormatError with these codes
# (always an error: the game aborts or reads garbage) or add findings with them.
_UNREADABLE = "the game aborts or reads garbage"
READER_CODES: dict[str, tuple[str, str]] = {
    "MAD_TRUNCATED": (ERROR, f"the .mad is shorter than its 40-byte header: {_UNREADABLE}"),
    "MAD_IDENT": (ERROR, "the .mad does not start with 'Mellonn': not a MAD file"),
    "MAD_VERSION": (ERROR, "the .mad version is not 0.91"),
    "MAD_ANIM_COUNT": (ERROR, "nAnimations is outside 0..32 (more than 32 animations) or the table runs past the file"),
    "MAD_OBJ_COUNT": (ERROR, "nObjects is negative or the track records cannot fit in the file"),
    "MAD_OBJ_PATH": (ERROR, "objPath points into the header/animation table or past the end of the file"),
    "MAD_STRING_BLOCK": (ERROR, "stringBlockLength is negative or larger than the file"),
    "MAD_STRING_BLOCK_OFFSET": (
        WARNING,
        "the header's stringBlock offset differs from where the game reads the strings (the last bytes)",
    ),
    "MAD_FPS": (WARNING, "framesPerSecond is not a positive number"),
    "MAD_STRING": (ERROR, "a name offset is past the string block, or a name has no NUL"),
    "MAD_ANIM_TIMES": (ERROR, "an animation's start or end time is not finite, or it starts after it ends"),
    "MAD_KEY_COUNT": (ERROR, "a track has fewer than 2 keys, or more than the file can hold"),
    "MAD_KEY_OFFSET": (ERROR, "a track's times/parameters/channel offset runs past the end of the file"),
    "MAD_KEY_ORDER": (ERROR, "a track's key times are not strictly increasing"),
    "MAD_NOT_FINITE": (ERROR, "a key time, TCB value or channel value is NaN or infinite"),
    "MAD_NAME_CRC": (INFO, "a track's stored nameCRC is not the CRC of its name (the game recomputes it)"),
    "MAD_INTERNAL": (ERROR, "the .mad could not be read for a reason the reader did not foresee (a madview bug)"),
    "GEO_TRUNCATED": (ERROR, f"the mesh is shorter than its 68-byte header: {_UNREADABLE}"),
    "GEO_IDENT": (ERROR, "the mesh does not start with 'RMF97ba' (.geo) or 'RMF99ba' (.peo)"),
    "GEO_VERSION": (ERROR, "the mesh version is not 0x402"),
    "GEO_OBJ_COUNT": (ERROR, "nPolygonObjects records cannot fit in the file"),
    "GEO_MAT_COUNT": (ERROR, "the material counts cannot fit in the file"),
    "GEO_MAT_OFFSET": (ERROR, "the material list overlaps the header or runs past the end of the file"),
    "GEO_STRING": (ERROR, "a name offset in the mesh is outside the file or its name has no NUL"),
    "GEO_NO_NAME": (ERROR, "a mesh object has no name (pName 0): no track can bind to it"),
    "GEO_COUNT": (ERROR, "an object's vertex/normal/polygon count is negative or cannot fit in the file"),
    "GEO_LIST_OFFSET": (ERROR, "an object's vertex/normal/polygon list overlaps the header or runs past the file"),
    "GEO_BAD_LINK": (ERROR, "a pMother/pDaughter/pSister link is not 0 or the offset of an object record"),
    "GEO_BAD_MATRIX": (ERROR, "an object's localMatrix holds NaN or infinity"),
    "GEO_HIERARCHY": (ERROR, "the object hierarchy visits an object twice or forms a cycle"),
    "GEO_VERTEX_INDEX": (ERROR, "polygons use vertex indices >= nVertices (the renderer skips them)"),
    "GEO_MATERIAL_INDEX": (ERROR, "polygons use a material index past the material list"),
    "GEO_NORMAL_INDEX": (WARNING, "a face or vertex normal index is out of range (shading is wrong)"),
    "GEO_NONFINITE_VERTEX": (WARNING, "vertices have a NaN or infinite position"),
    "GEO_MOTHER_MISMATCH": (WARNING, "an object's pMother disagrees with the daughter/sister links"),
    "GEO_UNREACHABLE_OBJECT": (WARNING, "objects not reached from object 0 and its sisters: never drawn"),
    "GEO_INTERNAL": (ERROR, "the mesh could not be read for a reason the reader did not foresee (a madview bug)"),
    "LIF_TRUNCATED": (ERROR, f"the texture is shorter than its 48-byte header: {_UNREADABLE}"),
    "LIF_IDENT": (ERROR, "the texture does not start with 'Willy 7': not a LIF file"),
    "LIF_VERSION": (ERROR, "the texture version is not 0x104"),
    "LIF_SIZE": (ERROR, "the texture's width or height is outside 1..16384"),
    "LIF_OFFSET": (ERROR, "the image, palette or a flagged team-effect table runs past the end of the file"),
    "LIF_LAYOUT": (
        INFO,
        "the texture's tables are not in the canonical order, or bytes follow them (warning when tables overlap)",
    ),
    "LIF_TEAM_OFFSET": (
        WARNING,
        "a team-colour flag is set but its table offset is 0 (info: an unflagged table runs past the file)",
    ),
    "LIF_TEAM_UNUSED": (INFO, "a team-effect table is present but its flag is unset: the game ignores it"),
    "LIF_INTERNAL": (ERROR, "the texture could not be read for a reason the reader did not foresee (a madview bug)"),
}
for _code, _val in READER_CODES.items():
    CODES.setdefault(_code, _val)

REST_TOLERANCE = 1e-3  # translation units / radians-ish: beyond it, a jump is visible


def _merge_parser_codes() -> None:
    from madview.formats import lod, script, shp

    for mod in (script, shp, lod):
        for code, val in getattr(mod, "CODES", {}).items():
            if isinstance(val, tuple):
                CODES.setdefault(code, (val[0], val[1] if len(val) > 1 else ""))
            else:
                CODES.setdefault(code, (str(val), ""))


def all_codes() -> dict[str, tuple[str, str]]:
    _merge_parser_codes()
    return dict(sorted(CODES.items()))


def _f(code: str, message: str, **kw) -> Finding:
    return Finding(code, CODES[code][0], message, **kw)


# --------------------------------------------------------------------------- MAD rules


def check_mad(mad, file: str | None) -> list[Finding]:
    out: list[Finding] = []
    anims = mad.animations
    fps = float(mad.fps) if mad.fps and np.isfinite(mad.fps) and mad.fps > 0 else 30.0
    frame = 1.0 / fps

    seen: dict[str, str] = {}
    for i, a in enumerate(anims):
        if not a.name.strip():
            out.append(_f("MAD_ANIM_NAME_EMPTY", f"animation {i} has an empty name; give it one", file=file))
        key = a.name.casefold()
        if key in seen and a.name.strip():
            out.append(
                _f(
                    "MAD_ANIM_NAME_DUP",
                    f"animation {i} {a.name!r} has the same name as {seen[key]!r}: the game always finds the first; rename one",
                    file=file,
                    animation=a.name,
                )
            )
        seen.setdefault(key, a.name)
        if a.end == a.start:
            out.append(
                _f("MAD_EMPTY_WINDOW", f"animation {a.name!r} starts and ends at {a.start:g} s", file=file, animation=a.name)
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
                _f("MAD_TRACK_NAME_DUP", f"{label}: another track has this name; only the first binds", file=file, objects=[t.name])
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
                )
            )
        if not bits & ((1 << n_anims) - 1) and n_anims:
            out.append(_f("MAD_TRACK_UNUSED", f"{label} takes part in no animation", file=file, objects=[t.name]))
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
                    )
                )
            else:
                out.append(
                    _f(
                        "MAD_PADDING",
                        f"{label}: the leading padding key is at {float(times[0]):g} s, expected -1",
                        file=file,
                        objects=[t.name],
                    )
                )
        elif n >= 3 and not np.array_equal(t.values[0], t.values[1]):
            out.append(
                _f("MAD_PADDING", f"{label}: padding key 0 does not repeat key 1's values", file=file, objects=[t.name])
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
                    )
                )
            elif not np.array_equal(t.values[-1], t.values[-2]):
                out.append(
                    _f(
                        "MAD_PADDING",
                        f"{label}: the trailing padding key does not repeat key {n - 2}'s values",
                        file=file,
                        objects=[t.name],
                    )
                )
        # start / end keys (float-equal), per participating animation
        for i, a in enumerate(anims):
            if not bits >> i & 1:
                continue
            if not np.any(times == np.float32(a.start)):
                out.append(
                    _f(
                        "MAD_NO_START_KEY",
                        f"{label} takes part in {a.name!r} but has no key at its start {a.start:.6g} s "
                        f"(frame {a.start * fps:.3f}); add a key at exactly that frame",
                        file=file,
                        objects=[t.name],
                        animation=a.name,
                    )
                )
            if not np.any(times == np.float32(a.end)):
                out.append(
                    _f(
                        "MAD_NO_END_KEY",
                        f"{label} takes part in {a.name!r} but has no key at its end {a.end:.6g} s "
                        f"(frame {a.end * fps:.3f}); add a key at exactly that frame",
                        file=file,
                        objects=[t.name],
                        animation=a.name,
                    )
                )
    return out


# --------------------------------------------------------------------------- cross-file rules


def _rest_jump(ship, rig, anim_index: int, at_start: bool) -> list[tuple[str, float, float]]:
    """Objects whose local matrix at the clip's start/end differs from the rest pose: (name, dpos, dangle)."""
    mad = ship.mad
    a = mad.animations[anim_index]
    pose = rig.pose(anim_index, float(a.start if at_start else a.end))  # absolute timeline time
    jumps = []
    for oi in np.flatnonzero(pose.animated):
        m = pose.local[oi].astype(np.float64)
        r = ship.rest[oi].astype(np.float64)
        dpos = float(np.linalg.norm(m[:3, 3] - r[:3, 3]))
        rel = m[:3, :3].T @ r[:3, :3]
        dang = float(np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1))))
        scale = max(1.0, float(np.linalg.norm(r[:3, 3])))
        if dpos > REST_TOLERANCE * scale or dang > 0.1:
            jumps.append((ship.objects[oi], dpos, dang))
    return jumps


def _check_rest_pose(ship) -> list[Finding]:
    out = []
    shp, mad = ship.shp, ship.mad
    if shp is None or mad is None or ship.markers_only or not shp.bind_animations:
        return out
    from madview.anim.pose import Rig

    rig = Rig.from_ship(ship)  # once per ship, shared by every clip checked
    names = {a.name.casefold(): i for i, a in reversed(list(enumerate(mad.animations)))}
    for kind, groups in shp.anims.items():
        door = kind == "door"
        # (list of names, at_start, description)
        rules = [(groups.open, door, "open"), (groups.close, not door, "close")]
        if not door:
            rules += [(groups.damaged_open, False, "damaged open"), (groups.damaged_close, True, "damaged close")]
        for clip_names, at_start, what in rules:
            for nm in clip_names:
                i = names.get(nm.casefold())
                if i is None:
                    continue
                try:
                    jumps = _rest_jump(ship, rig, i, at_start)
                except MadviewError:
                    continue
                if jumps:
                    worst = max(jumps, key=lambda j: (j[1], j[2]))
                    edge = "starts" if at_start else "ends"
                    out.append(
                        _f(
                            "REST_POSE_JUMP",
                            f"{kind} {what} clip {mad.animations[i].name!r} {edge} away from the rest pose on "
                            f"{len(jumps)} object(s), worst {worst[0]!r} by {worst[1]:.4g} units / {worst[2]:.3g} deg; "
                            f"make its {'first' if at_start else 'last'} key match the mesh's rest matrix",
                            file=ship.files.get("mad"),
                            objects=[j[0] for j in jumps],
                            animation=mad.animations[i].name,
                        )
                    )
    return out


def _check_shp_names(ship) -> list[Finding]:
    out = []
    shp, mad = ship.shp, ship.mad
    if shp is None or not shp.bind_animations:
        return out
    listed = any(any(g) for grp in shp.anims.values() for g in grp.effective)
    if mad is None:
        if listed:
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
    have = {a.name.casefold() for a in mad.animations}
    names = ", ".join(a.name for a in mad.animations) or "none"
    for grp in shp.anims.values():
        for gi, g in enumerate(grp.effective):
            for nm in g:
                if nm.casefold() not in have:
                    out.append(
                        _f(
                            "SHP_ANIM_MISSING",
                            f"{grp.key} group {gi + 1} names {nm!r}, which {ship.files.get('mad')} lacks "
                            f"(it has {names}); the game aborts",
                            file=shp.path,
                            line=grp.line,
                            animation=nm,
                        )
                    )
    si = shp.start_info
    if si is not None:
        for flag, nm, what in ((si.placed, si.placed_name, "placed"), (si.built, si.built_name, "built")):
            if flag and nm and nm.casefold() not in have:
                out.append(
                    _f(
                        "SHP_STARTINFO_ANIM_MISSING",
                        f"MadStartInfo ({what}) names {nm!r}, which the .mad lacks (it has {names})",
                        file=shp.path,
                        line=si.line,
                        animation=nm,
                    )
                )
    return out


def _load_failure(e: MadviewError, shown: str) -> Finding:
    given = getattr(e, "finding", None)  # the loader knows the code, file and line (MESH_MISSING ...)
    if isinstance(given, Finding):
        return given
    if isinstance(e, FormatError):
        return Finding(
            e.code or "FILE_UNREADABLE", ERROR, str(e), file=str(e.path or shown), line=e.line, offset=e.offset
        )
    return Finding("FILE_MISSING", ERROR, str(e), file=shown)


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
    from madview.ship import load_ship

    shown = str(arg)
    try:
        ship = load_ship(arg, data=data)
    except MadviewError as e:
        first = _load_failure(e, shown)
        out = [first]
        _run(out, shown, "reading the files it could", _salvage, arg, data, first)
        return out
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
        _run(out, shown, "checking the .mad", check_mad, ship.mad, ship.files.get("mad"))
    _run(out, shown, "checking the .shp's animation names", _check_shp_names, ship)
    _run(out, shown, "checking clips against the rest pose", _check_rest_pose, ship)
    return out


def _salvage(arg, data, failed: Finding) -> list[Finding]:
    """A ship that cannot be loaded whole (a missing or broken file): the findings of its .shp, its
    .lod and its .mad that can still be read, so that one missing mesh does not hide them."""
    from madview import datasource
    from madview.formats import geo as geo_fmt
    from madview.formats import lod as lod_fmt
    from madview.formats import mad as mad_fmt
    from madview.formats import shp as shp_fmt
    from madview.ship import Ship, mesh_missing

    try:
        search, rel = datasource.parse_ship_arg(str(arg), list(data or []))
    except MadviewError:
        return []
    parts = rel.replace("/", "\\").rsplit("\\", 1)
    race, base = (parts[0], parts[1]) if len(parts) == 2 else ("", parts[0])
    if not base.lower().endswith(".shp"):
        return []

    def join(name: str) -> str:
        name = name.replace("/", "\\").strip("\\")
        return f"{race}\\{name}" if race else name

    def read(path: str, reader):
        res = search.find(path)
        if res is None:
            return None, None
        try:
            return reader(res), res
        except MadviewError as e:
            out.append(_load_failure(e, res.display))
            return None, None

    out: list[Finding] = []
    shp, _ = read(rel, shp_fmt.read)
    if shp is None:
        return [f for f in out if f.message != failed.message]
    out += shp.findings
    if shp.lod_file:
        lod, lres = read(join(shp.lod_file), lod_fmt.read)
        if lod is not None:
            out += lod.findings
            for level in lod.levels:
                if not level.mesh_file:
                    continue
                mesh_rel = join(level.mesh_file)
                if search.find(mesh_rel) is None:
                    out.append(mesh_missing(lod, level, mesh_rel, search, lres.display))
                    continue
                geo, _ = read(mesh_rel, geo_fmt.read)
                if geo is not None:
                    out += getattr(geo, "findings", [])
    if shp.bind_animations:
        mad, mres = read(join(base[:-4] + ".mad"), mad_fmt.read)
        if mad is not None:
            out += mad.findings
            out += check_mad(mad, mres.display)
            out += _check_shp_names(Ship(name=base[:-4], shp=shp, mad=mad, files={"mad": mres.display}))
    return [f for f in out if f.message != failed.message]


# --------------------------------------------------------------------------- archives


def _toc_at(arc, index: int) -> int:
    from madview.formats import big

    return big.HEADER_SIZE + index * int(getattr(arc, "entry_size", big.CLASSIC_ENTRY_SIZE))


def _names(entries, n: int = 5) -> str:
    shown = ", ".join(repr(e.name) for e in entries[:n])
    return shown + (f" and {len(entries) - n} more" if len(entries) > n else "")


def _binary_search(pairs: list[tuple[int, int]], target: tuple[int, int]) -> int | None:
    """The game's search of a sorted TOC: low/high/(low+high)//2 on (CRC1, CRC2), unsigned."""
    low, high = 0, len(pairs) - 1
    while low <= high:
        mid = (low + high) // 2
        if pairs[mid] == target:
            return mid
        if target > pairs[mid]:
            low = mid + 1
        else:
            high = mid - 1
    return None


def _lookup_findings(arc, shown: str) -> list[Finding]:
    """Replay the game's lookup of every entry's own name (BIG.md §4): which it cannot find,
    which only HomeworldSDL finds, which it confuses with another entry."""
    from madview.formats import big

    entries = list(arc.entries)
    if not entries:
        return []
    pairs = [(e.crc1, e.crc2) for e in entries]
    by_len_pair: dict[tuple[int, int, int], list[int]] = {}
    for i, e in enumerate(entries):
        by_len_pair.setdefault((len(e.key), e.crc1, e.crc2), []).append(i)

    def lookup(key: bytes, variant: str) -> list[int]:
        """Entries the game may return for ``key`` (sorted: the one its search lands on)."""
        target = big.name_crcs(key, variant)
        if arc.sorted:
            j = _binary_search(pairs, target)
            return [] if j is None else [j]
        return by_len_pair.get((len(key), *target), [])

    missed, mismatch, sdl_only, confused = [], [], [], []
    for i, e in enumerate(entries):
        hits = lookup(e.key, big.CRC_SHIPPED)
        if hits:
            others = [j for j in hits if j != i and entries[j].key != e.key]  # same name: BIG_DUPLICATE_NAME
            if others:
                confused.append((e, entries[others[0]]))
            continue
        if i in lookup(e.key, big.CRC_SDL):
            sdl_only.append(e)
        elif pairs[i] in (big.name_crcs(e.key, v) for v in big.CRC_VARIANTS):
            missed.append(e)  # right CRCs, but the binary search of a badly sorted TOC passes it by
        else:
            mismatch.append(e)

    out: list[Finding] = []
    if arc.sorted and any(pairs[k + 1] < pairs[k] for k in range(len(pairs) - 1)):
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
    if mismatch:
        out.append(
            _f(
                "BIG_CRC_MISMATCH",
                f"{len(mismatch)} entr(ies) whose name CRCs are not those of their names, {_names(mismatch)}: "
                "the game cannot find them; rebuild the archive (biggie computes the CRCs)",
                file=shown,
                offset=_toc_at(arc, mismatch[0].index),
            )
        )
    if sdl_only:
        out.append(
            _f(
                "BIG_CRC_SDL_ONLY",
                f"{len(sdl_only)} entr(ies) with HomeworldSDL's name CRCs, {_names(sdl_only)}: Relic's game "
                "cannot find them (HomeworldSDL can); build with Relic's biggie for the original game",
                file=shown,
                offset=_toc_at(arc, sdl_only[0].index),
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
                Finding(f.code, sev, f.message, file=shown, line=f.line, offset=f.offset, objects=list(f.objects))
            )
    except Exception as e:
        out.append(_internal(e, shown, "reading the archive's findings"))
    _run(out, shown, "replaying the game's lookup of the archive's names", _lookup_findings, arc, shown)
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
        else:
            out.append(s)
    return _unique(out)


def _unique(ships: list[str]) -> list[str]:
    """Each ship once, in first-seen order (``check R1 R1/Kestrel.shp`` names Kestrel twice)."""
    seen: set[str] = set()
    out = []
    for s in ships:
        key = s.lower().replace("/", "\\") if ".big:" in s.lower() else str(Path(s).resolve())
        if key not in seen:
            seen.add(key)
            out.append(s)
    return out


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


def check_paths(paths, data=None, jobs: int | None = None, progress: bool | None = None) -> list[Finding]:
    """Findings for every ship the paths name; each archive named (``X.big``, ``X.big:PATH``)
    adds its own findings once, before those of its ships."""
    archives: dict[str, str] = {}
    for p in paths:
        a = _archive_named(p)
        if a is not None:
            archives.setdefault(os.path.realpath(a), a)
    arc_found = [f for a in archives.values() for f in check_archive(a)]
    ships = find_ships(paths)
    unreadable = {f.message for f in arc_found if f.code == "BIG_UNREADABLE"}
    if progress is None:
        progress = sys.stderr.isatty()
    jobs = jobs or max(1, min(len(ships), os.cpu_count() or 1))
    results: list[list[Finding]] = []
    work = [(s, data) for s in ships]
    bar = None
    if progress and len(ships) > 1:
        from tqdm import tqdm

        bar = tqdm(total=len(ships), unit="ship", file=sys.stderr, leave=False)
    if jobs > 1 and len(ships) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            for r in ex.map(_check_one, work):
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
    return arc_found + [f for r in results for f in r if f.message not in unreadable]


def exit_code(findings: list[Finding]) -> int:
    return 1 if any(f.severity == ERROR for f in findings) else 0
