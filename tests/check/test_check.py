"""``madview check``: every code it can report, each with a small file that triggers it and one
that does not (PLAYBACK.md §5-6, FORMATS.md), then the command line.

The ship comes from ``shipfactory.py`` beside this file: a minimal valid ship that checks clean,
with knobs to break each rule.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np
import pytest

from madview.findings import ERROR, INFO, WARNING  # noqa: E402
from madview.formats import mad as mad_fmt  # noqa: E402
from madview.qa import check  # noqa: E402
from tests import support
from tests.check.shipfactory import CLIPS, FOLDED, REST, ShipFactory, default_keys, put, toc_index  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "assets" / "ships" / "R1"
F32 = np.float32

#: codes whose severity depends on the case (the table gives the usual one)
VARIES = {
    "TRACK_UNBOUND": {WARNING, INFO},  # info when the track takes part in no animation
    "LIF_LAYOUT": {INFO, WARNING},  # warning when tables overlap
    "LIF_TEAM_OFFSET": {WARNING, INFO},  # info when the flag is unset
    "BIG_NOT_SORTED": {ERROR, WARNING},  # warning when the search still finds every entry with right CRCs
}

#: areas whose codes madview check does not report (tests/anim and tests/ui trigger them)
NOT_CHECKS = {"anim", "viewer"}

#: codes no file can produce, and why (each still has a test that reaches its code path)
UNREACHABLE_BY_FILE = {
    "MAD_INTERNAL": "the MAD reader's catch-all for its own bugs",
    "GEO_INTERNAL": "the GEO reader's catch-all for its own bugs",
    "LIF_INTERNAL": "the LIF reader's catch-all for its own bugs",
    "FILE_UNREADABLE": "an I/O error on a file that exists (tests run as root: no permission errors)",
    "CHECK_INTERNAL": "the checker's catch-all for its own bugs",
}


def run_check(tmp_path, fac: ShipFactory, **kw):
    """What ``madview check SHIP`` reports (for a ship in an archive: the archive's findings too)."""
    return check.check_paths([str(fac.write(tmp_path))], jobs=1, progress=False, **kw)


def codes(findings) -> set[str]:
    return {f.code for f in findings}


def nextafter32(x, direction=np.inf) -> float:
    return float(np.nextafter(F32(x), F32(direction)))


# --------------------------------------------------------------------------- the clean ship


def test_factory_ship_is_clean(tmp_path):
    assert run_check(tmp_path, ShipFactory()) == []


def test_demo_fleet_is_clean():
    ships = check.find_ships([str(DEMO)])
    assert len(ships) >= 4
    found = check.check_paths([str(DEMO)], jobs=1, progress=False)
    bad = [str(f) for f in found if f.severity != INFO]
    assert bad == []


# --------------------------------------------------------------------------- mutators


def shp(key, value):
    def m(f):
        f.set_shp(key, value)

    return m


def shp_line(line):
    def m(f):
        f.shp_lines.append(line)

    return m


def shp_bytes(fn):
    """fn(text bytes of the clean .shp) -> bytes"""

    def m(f):
        f.shp_bytes = fn(("\n".join(f.shp_lines) + "\n").encode("latin-1"))

    return m


def lod_lines(*lines):
    def m(f):
        f.lod_lines = list(lines)

    return m


def lod_add(*lines):
    def m(f):
        f.lod_lines = [*f.lod_lines, *lines]

    return m


def mad_edit(fn):
    def m(f):
        f.mad_edits.append(fn)

    return m


def mad_patch(fn):
    def m(f):
        f.patches["mad"].append(fn)

    return m


def geo_patch(fn):
    def m(f):
        f.patches["geo"].append(fn)

    return m


def lif_patch(fn):
    def m(f):
        f.patches["lif"].append(fn)

    return m


def omit(*roles):
    def m(f):
        f.omit |= set(roles)

    return m


def both(*ms):
    def m(f):
        for x in ms:
            x(f)

    return m


def nothing(f):
    pass


def arc(**opts):
    """Put the ship in ``Moth.big`` and check ``Moth.big:R1\\Moth.shp`` (see ShipFactory.archive)."""

    def m(f):
        f.archive = {**(f.archive or {}), **opts}

    return m


def toc_set(name, field, value):
    def fn(toc):
        toc[field][toc_index(toc, name)] = value

    return fn


def toc_reverse(toc):
    toc[:] = toc[::-1].copy()


def unterminate_first_name(b):
    from madview.formats import big

    e = big.BigArchive.from_bytes(bytes(b)).entries[0]
    b[e.name_offset + e.name_length] = 0x41


# ---- levels of detail


def lod_levels(*levels, geos=None):
    """The .lod's levels as (type, bOn, bOff) (None: the key is not written); every Mesh level past
    0 gets the factory's mesh, or ``geos[n](mesh)`` (a function that changes a copy of it)."""

    def m(f):
        lines = []
        for n, (typ, on, off) in enumerate(levels):
            lines.append(f"type{n} {typ}")
            if typ == "Mesh":
                lines.append(f"pMeshFile{n} {f.name}\\Rl0\\LOD{n}\\{f.name}.geo")
                if n:
                    g = f.build_geo()
                    (geos or {}).get(n, lambda g: None)(g)
                    f.level_geos[n] = g
            if on is not None:
                lines.append(f"bOn{n} {on}")
            if off is not None:
                lines.append(f"bOff{n} {off}")
        f.lod_lines = lines

    return m


#: as Relic's tuning key writes them: bOff = d^2 / 0.6 (LOD 1 beyond 100 units, SubPixel beyond
#: 300), bOn = 0.9 x bOff, the last level's bOff REALlyBig
GOOD_LEVELS = (("Mesh", 15000, 16667), ("Mesh", 135000, 150000), ("SubPixel", None, "10e20"))


def good_lod(**geos):
    return lod_levels(*GOOD_LEVELS, geos={int(k[1:]): v for k, v in geos.items()})


def level(**switch):
    """GOOD_LEVELS with some values replaced: level(bOn0=..., bOff2=None, ...)."""
    rows = [list(r) for r in GOOD_LEVELS]
    for k, v in switch.items():
        key, n = k[:-1], int(k[-1])
        rows[n][1 if key == "bOn" else 2] = v
    return lod_levels(*map(tuple, rows))


def rename_object(old, new):
    def fn(g):
        next(o for o in g.objects if o.name == old).name = new

    return fn


def reparent_wing_r(g):
    """Wing_R under Wing_L instead of under Body."""
    g.objects[0].child = 1
    g.objects[1].sibling, g.objects[1].child = -1, 2
    g.objects[2].parent = 1


# ---- .mad edits on the MadFile


def anim(i, **kw):
    def e(m):
        for k, v in kw.items():
            setattr(m.animations[i], k, v)

    return e


def track(name):
    return lambda m: next(t for t in m.tracks if t.name == name)


def edit_track(name, fn):
    def e(m):
        fn(track(name)(m))

    return e


def set_time(name, k, value):
    def fn(t):
        t.times[k] = value

    return edit_track(name, fn)


def drop_key(name, k):
    def fn(t):
        keep = np.arange(len(t.times)) != (k % len(t.times))
        t.times, t.tcb, t.values = t.times[keep], t.tcb[keep], t.values[keep]

    return edit_track(name, fn)


def set_value(name, k, channel, value):
    def fn(t):
        t.values[k, channel] = value

    return edit_track(name, fn)


def set_tcb(name, k, c, value):
    def fn(t):
        t.tcb[k, c] = value

    return edit_track(name, fn)


def set_bits(name, bits):
    def fn(t):
        t.animation_bits = bits

    return edit_track(name, fn)


def rename_track(old, new):
    def fn(t):
        t.name = new

    return edit_track(old, fn)


def dup_track(name):
    def e(m):
        t = track(name)(m)
        m.tracks.append(
            mad_fmt.MadTrack(t.name, t.animation_bits, t.times.copy(), t.tcb.copy(), t.values.copy())
        )

    return e


def clips(cl, fps=30.0, keys=None, mad=None):
    """Other animation windows, with the factory's keys for them."""

    def m(f):
        f.clips = list(cl)
        f.fps = fps
        f.keys = keys if keys is not None else default_keys(f.clips)
        if mad is not None:
            f.mad_edits.append(mad)

    return m


def hold_last_tick():
    """Keys for clips 0..16 (held still from frame 15, its last 16 Hz tick) and 16..31 (0.5 s)."""
    mid = {o: (REST[o] + FOLDED[o]) / 2 for o in REST}
    return keys_at([(0, REST), (7, mid), (15, FOLDED), (16, FOLDED), (23, mid), (31, REST)])


def keys_at(frames_values):
    """The same keys on every track: [(frame, {obj: values})...]"""
    return {obj: [(fr, vals[obj]) for fr, vals in frames_values] for obj in REST}


# ---- byte patches


def u32_at(b, off):
    return struct.unpack_from("<I", b, off)[0]


def mad_track_rec(b, i=0):
    return u32_at(b, 32) + 48 * i


def mad_put(off, fmt, *v):
    return mad_patch(lambda b: put(b, off, fmt, *v))


def mad_track_put(field_off, fmt, *v, i=0):
    return mad_patch(lambda b: put(b, mad_track_rec(b, i) + field_off, fmt, *v))


def mad_first_value(fmt, v, i=0, key=1, channel=None):
    """Patch a track's key time (channel None), or a channel value."""

    def p(b):
        rec = mad_track_rec(b, i)
        off = u32_at(b, rec + 16) if channel is None else u32_at(b, rec + 24 + 4 * channel)
        put(b, off + 4 * key, fmt, v)

    return mad_patch(p)


def geo_obj(i):
    return 68 + 112 * i


def geo_put(off, fmt, *v):
    return geo_patch(lambda b: put(b, off, fmt, *v))


def geo_poly_put(field_off, fmt, *v, i=0):
    return geo_patch(lambda b: put(b, u32_at(b, geo_obj(i) + 32) + field_off, fmt, *v))


def geo_vertex_put(field_off, fmt, *v, i=0):
    return geo_patch(lambda b: put(b, u32_at(b, geo_obj(i) + 24) + field_off, fmt, *v))


def lif_put(off, fmt, *v):
    return lif_patch(lambda b: put(b, off, fmt, *v))


NAN = float("nan")
START_OPEN = float(mad_fmt.frame_time(CLIPS[1][1], 30.0))
END_CLOSE = float(mad_fmt.frame_time(CLIPS[0][2], 30.0))


def many_anims(n):
    def m(f):
        cl = [("Wings_Close", 0, 6), ("Wings_Open", 7, 13)] + [
            (f"Extra_{i:02d}", 16 + 4 * i, 18 + 4 * i) for i in range(n - 2)
        ]
        f.clips = cl
        f.keys = default_keys(cl)
        f.bits = dict.fromkeys(REST, 3)

    return m


def write_33(f):
    many_anims(32)(f)
    m = f.build_mad()
    m.animations.append(mad_fmt.MadAnimation("Extra_30", m.animations[-1].end, m.animations[-1].end))
    old = mad_fmt.MAX_ANIMATIONS
    mad_fmt.MAX_ANIMATIONS = 64
    try:
        f.mad_bytes = mad_fmt.write(m)
    finally:
        mad_fmt.MAX_ANIMATIONS = old


def overlap_keys():
    # Wings_Close 0..6, Wings_Open 5..13: keys 0 3 5 6 9 13 (rest at 0 and 13)
    mid = {o: (REST[o] + FOLDED[o]) / 2 for o in REST}
    return keys_at([(0, REST), (3, mid), (5, FOLDED), (6, FOLDED), (9, mid), (13, REST)])


def shared_key_clips():
    return clips(
        [("Wings_Close", 0, 15), ("Wings_Open", 15, 30)],  # 0.5 s each: the 16 Hz clock shows both ends
        keys=keys_at(
            [
                (0, REST),
                (7, {o: (REST[o] + FOLDED[o]) / 2 for o in REST}),
                (15, FOLDED),
                (22, {o: (REST[o] + FOLDED[o]) / 2 for o in REST}),
                (30, REST),
            ]
        ),
    )


def lif_team_unused(b):
    # a team-effect table after the palette, flag 0x10 unset
    b += bytes(256)
    put(b, 40, "<I", len(b) - 256)


def lif_overlap(b):
    put(b, 36, "<I", 48)  # palette over the image data


GEO_FN = 0  # polygon fields
GEO_V = 4
GEO_MAT = 10


def case(code, mutate, present=True, id=None):
    return pytest.param(code, mutate, present, id=f"{code}-{id or ('yes' if present else 'no')}")


CASES = [
    # ---- start / end keys (float-equal)
    case("MAD_NO_START_KEY", mad_edit(anim(1, start=nextafter32(START_OPEN))), id="start-one-ulp-late"),
    case(
        "MAD_NO_START_KEY",
        mad_edit(anim(1, start=nextafter32(START_OPEN, -np.inf))),
        id="start-one-ulp-early",
    ),
    case("MAD_NO_START_KEY", mad_edit(set_time("Wing_L", 4, nextafter32(START_OPEN))), id="key-one-ulp-off"),
    case("MAD_NO_START_KEY", nothing, False, id="exact"),
    case(
        "MAD_NO_START_KEY",
        both(mad_edit(set_time("Wing_L", 4, nextafter32(START_OPEN))), lambda f: f.bits.update(Wing_L=1)),
        False,
        id="not-participating",
    ),
    case("MAD_NO_END_KEY", mad_edit(anim(0, end=nextafter32(END_CLOSE, -np.inf))), id="end-one-ulp-early"),
    case(
        "MAD_NO_END_KEY",
        mad_edit(set_time("Wing_R", 3, nextafter32(END_CLOSE, -np.inf))),
        id="key-one-ulp-off",
    ),
    case("MAD_NO_END_KEY", nothing, False),
    # ---- windows on the timeline
    case("MAD_WINDOW_OVERLAP", clips([("Wings_Close", 0, 6), ("Wings_Open", 5, 13)], keys=overlap_keys())),
    case("MAD_WINDOW_OVERLAP", nothing, False, id="one-frame"),
    case("MAD_WINDOW_OVERLAP", shared_key_clips(), False, id="shared-key"),
    case(
        "MAD_WINDOW_GAP",
        clips(
            [("Wings_Close", 0, 12), ("Wings_Open", 13, 26)], fps=60.0, mad=lambda m: setattr(m, "fps", 30.0)
        ),
        id="half-frame",
    ),
    case("MAD_WINDOW_GAP", shared_key_clips(), id="shared-key"),
    case("MAD_WINDOW_GAP", nothing, False, id="exactly-one-frame"),
    case(
        "MAD_WINDOW_GAP",
        clips(
            [("Wings_Close", 0, 12), ("Wings_Open", 14, 26)], fps=60.0, mad=lambda m: setattr(m, "fps", 30.0)
        ),
        False,
        id="one-frame-at-30",
    ),
    case(
        "MAD_WINDOW_GAP",
        clips([("Wings_Close", 2994, 3000), ("Wings_Open", 3001, 3007)]),
        False,
        id="one-frame-late-in-a-long-timeline",
    ),
    case(
        "MAD_WINDOW_GAP",
        clips([("Wings_Close", 29994, 30000), ("Wings_Open", 30001, 30007)]),
        False,
        id="one-frame-at-1000s",
    ),
    case(
        "MAD_EMPTY_WINDOW",
        mad_edit(
            lambda m: m.animations.append(
                mad_fmt.MadAnimation("Blink", m.animations[-1].end, m.animations[-1].end)
            )
        ),
    ),
    case("MAD_EMPTY_WINDOW", nothing, False),
    # ---- padding keys
    case("MAD_PADDING_MISSING", mad_edit(drop_key("Wing_L", 0)), id="leading"),
    case("MAD_PADDING_MISSING", mad_edit(drop_key("Wing_L", -1)), id="trailing"),
    case("MAD_PADDING_MISSING", nothing, False),
    case("MAD_PADDING", mad_edit(set_time("Wing_L", 0, -0.5)), id="leading-time"),
    case("MAD_PADDING", mad_edit(set_value("Wing_L", 0, 2, 9.0)), id="leading-value"),
    case("MAD_PADDING", mad_edit(set_time("Wing_L", -1, 5.0)), id="trailing-time"),
    case("MAD_PADDING", mad_edit(set_value("Wing_L", -1, 5, 0.5)), id="trailing-value"),
    case("MAD_PADDING", nothing, False),
    case(
        "MAD_PADDING",
        clips([("Wings_Open", 7, 13), ("Wings_Close", 0, 6)]),
        False,
        id="table-not-in-time-order",
    ),
    case(
        "MAD_PADDING",
        clips(
            [("Wings_Open", 7, 13), ("Wings_Close", 0, 6)],
            mad=edit_track("Body", lambda t: t.times.__setitem__(-1, F32(13 / 30) + F32(1))),
        ),
        id="trailing-after-the-latest-window-not-the-tables-last",
    ),
    # ---- key order (the reader refuses the file)
    case(
        "MAD_KEY_ORDER",
        mad_edit(edit_track("Wing_R", lambda t: t.times.__setitem__(slice(2, 4), t.times[[3, 2]]))),
        id="swapped",
    ),
    case("MAD_KEY_ORDER", mad_edit(set_time("Wing_R", 2, START_OPEN)), id="equal"),
    case("MAD_KEY_ORDER", nothing, False),
    # ---- TCB
    case("MAD_TCB_RANGE", lambda f: f.tcb.update(Wing_L=np.tile([1.5, 0, 0], (6, 1))), id="tension"),
    case(
        "MAD_TCB_RANGE", mad_edit(set_tcb("Body", 3, 2, nextafter32(-1.0, -np.inf))), id="bias-one-ulp-below"
    ),
    case(
        "MAD_TCB_RANGE", lambda f: f.tcb.update(Wing_L=np.tile([1.0, -1.0, 1.0], (6, 1))), False, id="limits"
    ),
    # ---- counts and names
    case("MAD_ANIM_COUNT", write_33, id="33"),
    case("MAD_ANIM_COUNT", mad_put(36, "<i", -1), id="negative"),
    case("MAD_ANIM_COUNT", many_anims(32), False, id="32"),
    case("MAD_ANIM_NAME_EMPTY", clips([("Wings_Close", 0, 6), ("Wings_Open", 7, 13), ("", 15, 17)])),
    case(
        "MAD_ANIM_NAME_EMPTY",
        clips([("Wings_Close", 0, 6), ("Wings_Open", 7, 13), ("  ", 15, 17)]),
        id="blank",
    ),
    case("MAD_ANIM_NAME_EMPTY", nothing, False),
    case("MAD_ANIM_NAME_DUP", clips([("Wings_Close", 0, 6), ("Wings_Open", 7, 13), ("WINGS_open", 15, 17)])),
    case(
        "MAD_ANIM_NAME_DUP",
        clips([("Wings_Close", 0, 6), ("Wings_Open", 7, 13), ("Wings_Open2", 15, 17)]),
        False,
    ),
    case("MAD_TRACK_NAME_DUP", mad_edit(dup_track("Wing_L"))),
    case("MAD_TRACK_NAME_DUP", mad_edit(rename_track("Body", "body")), False, id="case-differs"),
    case("MAD_BITS_RANGE", lambda f: f.bits.update(Body=0b100011)),
    case("MAD_BITS_RANGE", lambda f: f.bits.update(Body=0b11), False),
    case("MAD_TRACK_UNUSED", lambda f: f.bits.update(Body=0)),
    case("MAD_TRACK_UNUSED", lambda f: f.bits.update(Body=1), False),
    # ---- binding
    case("TRACK_UNBOUND", mad_edit(rename_track("Wing_L", "wing_l")), id="case"),
    case("TRACK_UNBOUND", mad_edit(rename_track("Wing_L", "Wing_L(1)")), id="instance-suffix"),
    case("TRACK_UNBOUND", nothing, False),
    case("MAD_TRACK_UNUSED", lambda f: f.bits.update(Body=1 << 5), id="bits-past-the-table"),
    case("MAD_TRACK_UNUSED", lambda f: f.keys.pop("Body"), False, id="hull-without-a-track"),
    # ---- levels of detail (PLAYBACK.md §7)
    case("LOD_PART_STILL", good_lod(L1=rename_object("Wing_L", "wing_l")), id="case"),
    case("LOD_PART_STILL", good_lod(L1=rename_object("Wing_L", "Wing_L(1)")), id="instance-suffix"),
    case("LOD_PART_STILL", good_lod(), False),
    case("LOD_PART_STILL", both(good_lod(), lambda f: f.bits.update(Wing_L=0)), False, id="track-in-no-clip"),
    case("LOD_SWITCH_UNSET", level(bOn0=None)),
    case("LOD_SWITCH_UNSET", level(bOff1=None), id="bOff"),
    case("LOD_SWITCH_UNSET", good_lod(), False, id="last-bOn-unset"),
    case("LOD_NO_HYSTERESIS", level(bOn0=16667)),
    case("LOD_NO_HYSTERESIS", level(bOn1=200000), id="above"),
    case("LOD_NO_HYSTERESIS", good_lod(), False),
    case("LOD_SWITCH_ORDER", level(bOff1=16000, bOn1=14000)),
    case("LOD_SWITCH_ORDER", level(bOn1=15000), id="bOn"),
    case("LOD_SWITCH_ORDER", good_lod(), False),
    case("LOD_NO_WAY_BACK", level(bOff2=0)),
    case("LOD_NO_WAY_BACK", level(bOff2=None), id="unset"),
    case("LOD_NO_WAY_BACK", level(bOn0=0), id="bOn0"),
    case("LOD_NO_WAY_BACK", level(bOff2=100000), id="below-bOn1"),
    case("LOD_NO_WAY_BACK", good_lod(), False),
    case("LOD_NO_WAY_BACK", level(bOff2=1174487), False, id="relic-mesh-last"),
    case("LOD_HIERARCHY_DIFFERS", good_lod(L1=reparent_wing_r)),
    case("LOD_HIERARCHY_DIFFERS", good_lod(), False),
    case("SHP_DAMAGED_ONLY", shp("MadGunAnims", "0, 1, Wings_Close, 1, Wings_Open, 0")),
    case("SHP_DAMAGED_ONLY", shp("MadGunAnims", "1, Wings_Open, 1, Wings_Close, 1, Wings_Open, 0"), False),
    # ---- .shp names against the .mad
    case("SHP_ANIM_MISSING", shp("MadDockAnims", "1, Wings_Opn, 1, Wings_Close, 0, 0")),
    case(
        "SHP_ANIM_MISSING",
        shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 1, Wings_Close_Damaged, 0"),
        id="damaged-group",
    ),
    case("SHP_ANIM_MISSING", shp("MadDockAnims", "1, WINGS_OPEN, 1, wings_close, 0, 0"), False, id="case"),
    case("SHP_ANIM_MISSING", shp("MadGunAnims", "1, wings_open, 1, WINGS_Close, 0, 0"), False, id="gun-case"),
    case("SHP_STARTINFO_ANIM_MISSING", shp("MadStartInfo", "1 , Wings_Opn , 0 , Wings_Open")),
    case("SHP_STARTINFO_ANIM_MISSING", shp("MadStartInfo", "0 , Wings_Open , 1 , Wing_Open"), id="built"),
    case(
        "SHP_STARTINFO_ANIM_MISSING",
        shp("MadStartInfo", "1 , wings_OPEN , 1 , WINGS_CLOSE"),
        False,
        id="case",
    ),
    case(
        "SHP_STARTINFO_ANIM_MISSING", shp("MadStartInfo", "0 , Nothing , 0 , Nothing"), False, id="flags-off"
    ),
    case("SHP_ANIMS_WITHOUT_MAD", omit("mad")),
    case("SHP_ANIMS_WITHOUT_MAD", both(omit("mad"), shp("MadDockAnims", None)), False, id="no-lists"),
    case("MAD_MISSING", omit("mad")),
    case("MAD_MISSING", nothing, False),
    case("MAD_NOT_BOUND", both(shp("BindAnimations", None), shp("MadDockAnims", None))),
    case("MAD_NOT_BOUND", nothing, False),
    case(
        "MAD_NOT_BOUND",
        both(shp("BindAnimations", None), shp("MadDockAnims", None), omit("mad")),
        False,
        id="no-mad",
    ),
    # ---- rest pose = open
    case("REST_POSE_JUMP", mad_edit(set_value("Wing_L", -2, 2, -4.5)), id="open-ends-away"),
    case("REST_POSE_JUMP", mad_edit(set_value("Wing_R", 1, 5, 0.3)), id="close-starts-away"),
    case(
        "REST_POSE_JUMP",
        both(
            shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 1, Wings_Close, 0"),
            shp("madWingOpenDamagedHealthThreshold", "0.5"),
        ),
        id="damaged-open-is-a-close",
    ),
    case(
        "REST_POSE_JUMP",
        both(shp("MadDockAnims", None), shp("MadMothershipDockingAnims", "1, Wings_Open, 1, Wings_Close")),
        id="door-is-the-other-way-round",
    ),
    case(
        "REST_POSE_JUMP",
        both(shp("MadDockAnims", None), shp("MadMothershipDockingAnims", "1, Wings_Close, 1, Wings_Open")),
        False,
        id="door",
    ),
    case("REST_POSE_JUMP", mad_edit(set_value("Wing_L", -2, 2, -4.0 + 1e-5)), False, id="within-tolerance"),
    case("REST_POSE_JUMP", mad_edit(set_value("Wing_L", -3, 2, -9.0)), False, id="moves-inside-the-clip"),
    case("REST_POSE_JUMP", nothing, False),
    # ---- files that do not resolve
    case("MESH_MISSING", lod_add("type1 Mesh", "pMeshFile1 Moth\\Rl0\\LOD1\\Moth.geo")),
    case(
        "MESH_MISSING",
        lod_add("type1 Mesh", "pMeshFile1 moth\\rl0\\lod0\\MOTH.GEO"),
        False,
        id="case-insensitive",
    ),
    case(
        "MESH_MISSING", lod_lines("type0 Mesh", "pMeshFile0 Moth\\Rl0\\LOD0\\Missing.geo"), id="mesh-level-0"
    ),
    case(
        "PATH_NOT_RACE_RELATIVE",
        lod_lines("type0 Mesh", "pMeshFile0 R1\\Moth\\Rl0\\LOD0\\Moth.geo"),
        id="mesh-from-data-root",
    ),
    case("PATH_NOT_RACE_RELATIVE", shp("LODFile", "R1\\Moth.lod"), id="lod-from-data-root"),
    case("PATH_NOT_RACE_RELATIVE", nothing, False),
    case("FILE_MISSING", shp("LODFile", "Missing.lod"), id="lod"),
    case("FILE_MISSING", nothing, False),
    # ---- the archive the ship is in (reported once per archive)
    case("BIG_UNREADABLE", arc(raw=lambda b: b.__setitem__(slice(0, 7), b"RBF1.22"))),
    case("BIG_UNREADABLE", arc(), False),
    case("BIG_UNSAFE_NAME", arc(extra={"..\\Evil.txt": b"x"})),
    case("BIG_UNSAFE_NAME", arc(extra={"R1\\C:\\Evil.txt": b"x"}), id="drive"),
    case("BIG_UNSAFE_NAME", arc(extra={"R1\\Notes..txt": b"x"}), False, id="dots-in-a-name"),
    case("BIG_NAME_TERMINATOR", arc(raw=unterminate_first_name)),
    case("BIG_NAME_TERMINATOR", arc(), False),
    case("BIG_COMPRESSION_TYPE", arc(toc=toc_set("R1\\Moth.lod", "compression", 2))),
    case("BIG_COMPRESSION_TYPE", arc(compress=False), False, id="stored"),
    case("BIG_COMPRESSION_TYPE", arc(), False, id="lzss"),
    case("BIG_NOT_SORTED", arc(toc=toc_reverse)),
    case("BIG_NOT_SORTED", arc(sort=False, toc=toc_reverse), False, id="flagged-unsorted"),
    case("BIG_NOT_SORTED", arc(), False, id="sorted"),
    case("BIG_CRC_MISMATCH", arc(sort=False, toc=toc_set("R1\\Moth.lod", "crc1", 12345))),
    case("BIG_CRC_MISMATCH", arc(crc_variant="sdl"), False, id="sdl-variant"),
    case("BIG_CRC_MISMATCH", arc(), False),
    case("BIG_CRC_SDL_ONLY", arc(crc_variant="sdl")),
    case("BIG_CRC_SDL_ONLY", arc(), False, id="shipped-variant"),
    case("BIG_CRC_COLLISION", arc(extra={"R1\\Note.txt": b"a", "R1\\Note.txu": b"b"}), id="odd-length"),
    case(
        "BIG_CRC_COLLISION",
        arc(sort=False, extra={"R1\\Note.txt": b"a", "R1\\Note.txu": b"b"}),
        id="odd-length-unsorted",
    ),
    case(
        "BIG_CRC_COLLISION",
        arc(extra={"R1\\Notes.txt": b"a", "R1\\Notes.txu": b"b"}),
        False,
        id="even-length",
    ),
    case(
        "BIG_CRC_COLLISION",
        arc(crc_variant="sdl", extra={"R1\\Note.txt": b"a", "R1\\Note.txu": b"b"}),
        False,
        id="sdl-covers-the-last-byte",
    ),
    case("BIG_DUPLICATE_NAME", arc(extra={"r1/moth.LOD": b"type0 Mesh\n"}), id="case-and-slash"),
    case("BIG_DUPLICATE_NAME", arc(sort=False, extra={"R1/Moth.lod": b"type0 Mesh\n"}), id="unsorted"),
    case("BIG_DUPLICATE_NAME", arc(), False),
    case("TEXTURE_MISSING", omit("lif")),
    case("TEXTURE_MISSING", lambda f: setattr(f, "material_texture", "Hull"), False, id="case-insensitive"),
    case("TEXTURE_MISSING", nothing, False),
    # ---- .shp: groups
    case("SHP_GROUP_MISSING", shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close")),
    case("SHP_GROUP_MISSING", shp("MadMothershipDockingAnims", "1, Wings_Close"), id="door"),
    case(
        "SHP_GROUP_MISSING",
        shp("MadMothershipDockingAnims", "1, Wings_Close, 1, Wings_Open"),
        False,
        id="door",
    ),
    case("SHP_GROUP_MISSING", nothing, False),
    case("SHP_GROUP_COUNT", shp("MadDockAnims", "1, Wings_Open, Wings_Close, 0, 0"), id="name-for-count"),
    case("SHP_GROUP_COUNT", shp("MadDockAnims", "1, Wings_Open, -1, 0, 0, 0"), id="negative"),
    case("SHP_GROUP_COUNT", shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 0, 0"), False),
    case("SHP_GROUP_SHORT", shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 0, 2, Wings_Close")),
    case("SHP_GROUP_SHORT", shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 0, 1, Wings_Close"), False),
    case("SHP_GROUP_EXTRA", shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 0, 0, Wings_Open")),
    case("SHP_GROUP_EXTRA", nothing, False),
    case("SHP_NAME_SPACE", shp("MadDockAnims", "1, Wings Open, 1, Wings_Close, 0, 0")),
    case(
        "SHP_NAME_SPACE", shp("MadDockAnims", "1,Wings_Open,1,Wings_Close,0,0"), False, id="no-spaces-at-all"
    ),
    case(
        "SHP_TAB_SEPARATOR",
        shp("MadDockAnims", "1,\tWings_Open,\t1,\tWings_Close,\t0,\t0"),
        id="after-commas",
    ),
    case("SHP_TAB_SEPARATOR", shp("MadDockAnims", "1\tWings_Open 1\tWings_Close 0 0"), id="as-separator"),
    case("SHP_TAB_SEPARATOR", shp("MadDockAnims", "1 Wings_Open 1 Wings_Close 0 0"), False, id="spaces"),
    case("SHP_DOCK_COUNT_SWAP", shp("MadDockAnims", "2, Wings_Open, Wings_Open, 1, Wings_Close, 0, 0")),
    case(
        "SHP_DOCK_COUNT_SWAP",
        shp("MadDockAnims", "2, Wings_Open, Wings_Open, 2, Wings_Close, Wings_Close, 0, 0"),
        False,
        id="equal",
    ),
    case(
        "SHP_DOCK_COUNT_SWAP",
        both(
            shp("MadDockAnims", None), shp("MadGunAnims", "2, Wings_Open, Wings_Open, 1, Wings_Close, 0, 0")
        ),
        False,
        id="gun",
    ),
    case("SHP_DOCK_SWAP_OVERRUN", shp("MadDockAnims", "1, Wings_Open, 2, Wings_Close, Wings_Close, 0, 0")),
    case("SHP_DOCK_SWAP_OVERRUN", nothing, False),
    # ---- .shp: keys
    case("SHP_NO_LODFILE", shp("LODFile", None)),
    case("SHP_NO_LODFILE", shp("LODFile", ""), id="empty"),
    case("SHP_NO_LODFILE", nothing, False),
    case("SHP_NO_BIND", shp("BindAnimations", None)),
    case(
        "SHP_NO_BIND",
        both(
            shp("BindAnimations", None),
            shp("MadDockAnims", None),
            shp("MadStartInfo", "1 , Wings_Open , 0 , Wings_Open"),
        ),
        id="startinfo",
    ),
    case("SHP_NO_BIND", nothing, False),
    case("SHP_BIND_VALUE", shp("BindAnimations", "FALSE")),
    case("SHP_BIND_VALUE", shp("BindAnimations", "1"), False),
    case("SHP_BIND_UNUSED", shp("MadDockAnims", None)),
    case("SHP_BIND_UNUSED", nothing, False),
    case("SHP_THRESHOLD_PARSE", shp("madWingOpenDamagedHealthThreshold", "0,5"), id="comma"),
    case("SHP_THRESHOLD_PARSE", shp("madGunOpenDamagedHealthThreshold", "half"), id="word"),
    case("SHP_THRESHOLD_PARSE", shp("madGunOpenDamagedHealthThreshold", "0.5"), False),
    case("SHP_THRESHOLD_RANGE", shp("madWingOpenDamagedHealthThreshold", "1.5")),
    case("SHP_THRESHOLD_RANGE", shp("madGunOpenDamagedHealthThreshold", "-0.1"), id="negative"),
    case("SHP_THRESHOLD_RANGE", shp("madWingOpenDamagedHealthThreshold", "1.0"), False, id="one"),
    case("SHP_THRESHOLD_RANGE", shp("madGunOpenDamagedHealthThreshold", "0"), False, id="zero"),
    case(
        "SHP_DAMAGED_UNUSED",
        shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 1, Wings_Open, 1, Wings_Close"),
    ),
    case(
        "SHP_DAMAGED_UNUSED",
        both(
            shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 1, Wings_Open, 1, Wings_Close"),
            shp("madWingOpenDamagedHealthThreshold", "0.25"),
        ),
        False,
    ),
    # ---- .shp: MadStartInfo as scanf reads it
    case("SHP_STARTINFO_SCANF", shp("MadStartInfo", "1, Wings_Open, 0, Wings_Close"), id="comma-glued"),
    case("SHP_STARTINFO_SCANF", shp("MadStartInfo", "1 , Wings_Open"), False, id="short-but-read"),
    case("SHP_STARTINFO_SCANF", shp("MadStartInfo", "1 , Wings_Open , 0 , Wings_Close"), False),
    case("SHP_STARTINFO_SCANF", shp("MadStartInfo", "1 ,Wings_Open ,1 ,Wings_Close"), False, id="tight"),
    case("SHP_STARTINFO_LOST", shp("MadStartInfo", "0 , Wings_Open, 1 , Wings_Close")),
    case("SHP_STARTINFO_LOST", shp("MadStartInfo", "0 , Wings_Open , 1 , Wings_Close"), False),
    case("SHP_STARTINFO_FORMAT", shp("MadStartInfo", "0 , Wings_Open")),
    case("SHP_STARTINFO_FORMAT", shp("MadStartInfo", "0 , Wings_Open , 0 , Wings_Close"), False),
    case("SHP_STARTINFO_FLAG", shp("MadStartInfo", "2 , Wings_Open , 0 , Wings_Close")),
    case("SHP_STARTINFO_FLAG", shp("MadStartInfo", "1 , Wings_Open , 0 , Wings_Close"), False),
    case("SHP_KEY_CASE", shp_line("bindanimations TRUE")),
    case("SHP_KEY_CASE", nothing, False),
    case("SHP_UNKNOWN_KEY", shp_line("MadGunAnim 1, Wings_Open, 1, Wings_Close, 0, 0")),
    case("SHP_UNKNOWN_KEY", shp_line("maxvelocity 300"), False, id="other-stats"),
    case("SHP_DUPLICATE_KEY", shp_line("LODFile Moth.lod")),
    case("SHP_DUPLICATE_KEY", nothing, False),
    # ---- the script tokenizer
    case("SCRIPT_NON_ASCII", shp_line("; caf\xe9")),
    case("SCRIPT_NON_ASCII", nothing, False),
    case("SCRIPT_TRAILING_COMMENT", shp("LODFile", "Moth.lod ; the levels")),
    case("SCRIPT_TRAILING_COMMENT", nothing, False),
    case("SCRIPT_NUL_BYTE", shp_line("maxvelocity 300\0junk")),
    case("SCRIPT_NUL_BYTE", nothing, False),
    case(
        "SCRIPT_CR_LINE_ENDS",
        shp_bytes(lambda b: b.replace(b"maxhealth 100\n", b"maxhealth 100\rarmour 3\n")),
    ),
    case("SCRIPT_CR_LINE_ENDS", shp_bytes(lambda b: b.replace(b"\n", b"\r\n")), False, id="crlf"),
    case("SCRIPT_BOM", shp_bytes(lambda b: b"\xef\xbb\xbf" + b)),
    case("SCRIPT_BOM", nothing, False),
    case("SCRIPT_NO_KEY", shp_line("= 5")),
    case("SCRIPT_NO_KEY", nothing, False),
    case("SCRIPT_LONG_LINE", shp_line("maxhealth " + "9" * (1 << 20))),
    case("SCRIPT_LONG_LINE", nothing, False),
    case("SCRIPT_TOO_MANY_LINES", shp_bytes(lambda b: b + b"armour 3\n" * 100_000)),
    case("SCRIPT_TOO_MANY_LINES", nothing, False),
    case("SHP_TOO_MANY_TOKENS", shp("MadGunAnims", "65533" + ", x" * 65_533 + ", 0, 0, 0")),  # 65,537 tokens
    case("SHP_TOO_MANY_TOKENS", nothing, False),
    # ---- the .lod
    case("LOD_NO_LEVELS", lod_lines("baseScalar 1")),
    case("LOD_NO_LEVELS", nothing, False),
    case("LOD_LEVEL_GAP", lod_add("type2 Mesh", "pMeshFile2 Moth\\Rl0\\LOD0\\Moth.geo")),
    case("LOD_LEVEL_GAP", lod_add("type1 SubPixel"), False),
    case("LOD_TYPE_UNKNOWN", lod_add("type1 Mush")),
    case("LOD_TYPE_UNKNOWN", lod_add("type1 TINYSPRITE"), False, id="case"),
    case("LOD_NO_MESHFILE", lod_add("type1 Mesh")),
    case("LOD_NO_MESHFILE", lod_add("type1 Mesh", "pMeshFile1 Moth\\Rl0\\LOD0\\Moth.geo"), False),
    case(
        "LOD_LEVEL0_NOT_MESH",
        lod_lines("type0 SubPixel", "type1 Mesh", "pMeshFile1 Moth\\Rl0\\LOD0\\Moth.geo"),
    ),
    case("LOD_LEVEL0_NOT_MESH", nothing, False),
    case("LOD_EXTRA_LEVEL", lod_add(*(f"type{i} NULL" for i in range(1, 7)))),
    case("LOD_EXTRA_LEVEL", lod_add(*(f"type{i} NULL" for i in range(1, 6))), False),
    case("LOD_NUMBER", lod_add("mOn0 1O")),
    case("LOD_NUMBER", lod_add("mOn0 10"), False),
    case("LOD_SCALAR_RANGE", lod_add("baseScalar -1")),
    case("LOD_SCALAR_RANGE", lod_add("baseScalar 0"), False),
    case("LOD_KEY_CASE", lod_add("basescalar 1")),
    case("LOD_KEY_CASE", lod_add("baseScalar 1"), False),
    case("LOD_DUPLICATE_KEY", lod_add("stripeScalar 1", "stripeScalar 0.5")),
    case("LOD_DUPLICATE_KEY", lod_add("stripeScalar 1", "baseScalar 0.5"), False),
    # ---- the MAD reader
    case("MAD_TRUNCATED", mad_patch(lambda b: b[:20])),
    case("MAD_IDENT", mad_patch(lambda b: b.__setitem__(slice(0, 8), b"Mellonx\0"))),
    case("MAD_VERSION", mad_put(8, "<f", 0.9)),
    case("MAD_OBJ_COUNT", mad_put(28, "<i", -1)),
    case("MAD_OBJ_PATH", mad_put(32, "<I", 8)),
    case("MAD_STRING_BLOCK", mad_put(12, "<i", -5)),
    case("MAD_STRING_BLOCK_OFFSET", mad_put(16, "<I", 0)),
    case("MAD_FPS", mad_put(24, "<f", 0.0)),
    case("MAD_STRING", mad_put(40, "<I", 100000)),
    case("MAD_ANIM_TIMES", mad_put(44, "<f", 5.0), id="start-after-end"),
    case("MAD_ANIM_TIMES", mad_put(48, "<f", NAN), id="nan"),
    case("MAD_KEY_COUNT", mad_track_put(12, "<i", 1)),
    case("MAD_KEY_OFFSET", mad_track_put(16, "<I", 10**6)),
    case("MAD_NAME_CRC", mad_track_put(4, "<H", 0x1234)),
    case("MAD_NAME_CRC", mad_track_put(4, "<H", 0), False, id="zero-is-fine"),
    case("MAD_NOT_FINITE", mad_first_value("<f", NAN, channel=3)),
    # ---- a .mad that does not agree with its header (the game reads on; check says it is corrupt)
    case("MAD_STRING_BLOCK_OFFSET", mad_patch(lambda b: b[:-3]), id="cut-short"),
    case("MAD_STRING_BLOCK_OFFSET", nothing, False),
    case("MAD_DATA_OVERLAP", mad_patch(lambda b: b[:-3]), id="cut-short"),
    case("MAD_DATA_OVERLAP", nothing, False),
    case("MAD_NAME_NOT_PRINTABLE", mad_patch(lambda b: b.__setitem__(len(b) - u32_at(b, 12), 1))),
    case(
        "MAD_NAME_NOT_PRINTABLE",
        mad_patch(lambda b: b.__setitem__(len(b) - u32_at(b, 12), 0xE9)),
        False,
        id="latin-1-letter",
    ),
    # ---- what the game's clock and start statuses do (PLAYBACK.md §4-5)
    case("CLIP_END_NOT_SHOWN", clips([("Wings_Close", 0, 6), ("Wings_Open", 7, 13)])),
    case("CLIP_END_NOT_SHOWN", nothing, False, id="half-second-clips"),
    case(
        "CLIP_END_NOT_SHOWN",
        clips([("Wings_Close", 0, 16), ("Wings_Open", 16, 31)], keys=hold_last_tick()),
        False,
        id="still-over-the-last-tick",
    ),
    case("START_POSE_AT_NONE", shp("MadStartInfo", "1 , Wings_Open , 1 , Wings_Open")),
    case(
        "START_POSE_AT_NONE",
        shp("MadStartInfo", "1 , Wings_Close , 1 , Wings_Close"),
        False,
        id="starts-at-rest",
    ),
    # ---- the GEO reader
    case("GEO_TRUNCATED", geo_patch(lambda b: b[:30])),
    case("GEO_IDENT", geo_patch(lambda b: b.__setitem__(slice(0, 8), b"RMF98ba\0"))),
    case("GEO_VERSION", geo_put(8, "<I", 0x401)),
    case("GEO_OBJ_COUNT", geo_put(40, "<I", 10**6)),
    case("GEO_NO_OBJECTS", geo_put(40, "<I", 0)),
    case("GEO_MAT_COUNT", geo_put(24, "<I", 10**6)),
    case("GEO_MAT_OFFSET", geo_put(36, "<I", 4)),
    case("GEO_STRING", geo_put(geo_obj(0), "<I", 10**6)),
    case("GEO_NO_NAME", geo_put(geo_obj(1), "<I", 0)),
    case("GEO_COUNT", geo_put(geo_obj(0) + 8, "<i", -1)),
    case("GEO_LIST_OFFSET", geo_put(geo_obj(0) + 24, "<I", 4)),
    case("GEO_BAD_LINK", geo_put(geo_obj(0) + 40, "<I", 69)),
    case("GEO_BAD_MATRIX", geo_put(geo_obj(1) + 48 + 4 * 12, "<f", NAN)),
    case("GEO_HIERARCHY", geo_put(geo_obj(1) + 44, "<I", geo_obj(1))),
    case("GEO_VERTEX_INDEX", geo_poly_put(GEO_V, "<H", 99)),
    case("GEO_MATERIAL_INDEX", geo_poly_put(GEO_MAT, "<H", 5)),
    case("GEO_NORMAL_INDEX", geo_poly_put(GEO_FN, "<i", 99)),
    case("GEO_NONFINITE_VERTEX", geo_vertex_put(0, "<f", NAN, i=2)),
    case("GEO_MOTHER_MISMATCH", geo_put(geo_obj(2) + 36, "<I", geo_obj(1))),
    case(
        "GEO_UNREACHABLE_OBJECT",
        both(
            geo_put(geo_obj(0) + 40, "<I", 0),
            geo_put(geo_obj(1) + 36, "<I", 0),
            geo_put(geo_obj(2) + 36, "<I", 0),
        ),
    ),
    # ---- the LIF reader
    case("LIF_TRUNCATED", lif_patch(lambda b: b[:10])),
    case("LIF_IDENT", lif_patch(lambda b: b.__setitem__(slice(0, 8), b"Willy 8\0"))),
    case("LIF_VERSION", lif_put(8, "<i", 0x103)),
    case("LIF_SIZE", lif_put(16, "<i", 0)),
    case("LIF_OFFSET", lif_put(32, "<I", 10**6)),
    case(
        "LIF_OFFSET", lif_patch(lambda b: (put(b, 12, "<i", 0x10), put(b, 40, "<I", 10**6))), id="team-table"
    ),
    case("LIF_LAYOUT", lif_patch(lambda b: b + b"\0" * 8), id="trailing-bytes"),
    case("LIF_LAYOUT", lif_patch(lif_overlap), id="overlap"),
    case("LIF_TEAM_OFFSET", lif_put(12, "<i", 0x10)),
    case("LIF_TEAM_UNUSED", lif_patch(lif_team_unused)),
    case(
        "LIF_TEAM_UNUSED",
        lif_patch(lambda b: (lif_team_unused(b), put(b, 12, "<i", 0x10))),
        False,
        id="flag-set",
    ),
]


# every code that has a triggering file and no near miss above: the clean ship is its file that does not
_NEAR_MISS = {p.values[0] for p in CASES if not p.values[2]}
CASES += [
    case(c, nothing, False, id="clean-ship")
    for c in dict.fromkeys(p.values[0] for p in CASES)
    if c not in _NEAR_MISS
]

#: findings that point at a line (text files) or a byte offset (binary files)
BY_LINE = ("SHP_", "SCRIPT_", "LOD_")
NO_LINE = {"SHP_NO_LODFILE", "LOD_NO_LEVELS"}  # about a key that is not there
BY_OFFSET = tuple(check.READER_CODES)
NO_OFFSET = {"LIF_LAYOUT"}  # bytes after the last table: about the file's end


@pytest.mark.parametrize("code, mutate, present", CASES)
def test_code(tmp_path, code, mutate, present):
    fac = ShipFactory()
    mutate(fac)
    found = run_check(tmp_path, fac)
    hits = [f for f in found if f.code == code]
    shown = "\n".join(map(str, found))
    if not present:
        assert not hits, shown
        return
    assert hits, f"no {code} in:\n{shown}"
    table = check.all_codes()
    for f in hits:
        assert f.severity in VARIES.get(code, set(table[code].severities)), str(f)
        assert f.file, str(f)
        assert f.message.strip()
        if code.startswith(BY_LINE) and code not in NO_LINE:
            assert f.line is not None, str(f)
        if code in BY_OFFSET and code not in NO_OFFSET:
            assert f.offset is not None, str(f)


def test_every_code_is_documented_and_known():
    table = check.all_codes()
    for code, v in table.items():
        assert set(v.severities) <= {ERROR, WARNING, INFO}, code
        assert v.text.strip() and v.fix.strip(), code
    assert set(UNREACHABLE_BY_FILE) <= set(table)


def test_every_code_has_a_file_that_triggers_it_and_one_that_does_not():
    table = {c for c, v in check.all_codes().items() if v.area not in NOT_CHECKS}
    yes = {p.values[0] for p in CASES if p.values[2]}
    no = {p.values[0] for p in CASES if not p.values[2]}
    missing = table - yes - set(UNREACHABLE_BY_FILE)
    assert not missing, f"codes without a triggering file: {sorted(missing)}"
    assert yes <= no
    assert yes | no <= table, sorted((yes | no) - table)


# --------------------------------------------------------------------------- edges of the rules


def test_shared_key_between_windows_is_info_only(tmp_path):
    fac = ShipFactory()
    shared_key_clips()(fac)
    found = run_check(tmp_path, fac)
    assert [(f.code, f.severity) for f in found] == [("MAD_WINDOW_GAP", INFO)]


def windows_mad(windows, fps=30.0):
    """A .mad with these (name, start, end) windows and no tracks (integers are frames)."""
    return mad_fmt.build(windows, [], fps=fps)


@pytest.mark.parametrize("fps", [24.0, 25.0, 30.0, 60.0])
def test_one_frame_gap_is_never_flagged_anywhere_on_the_timeline(fps):
    for f0 in (0, 1, 7, 59, 299, 1799, 8999, 29999, 107999):
        m = windows_mad([("A", f0, f0 + 5), ("B", f0 + 6, f0 + 12)], fps)
        assert codes(check.check_mad(m, "x.mad")) == set(), (fps, f0)
        half = float(F32((f0 + 5.5) / fps))
        m = windows_mad([("A", f0, f0 + 5), ("B", half, float(mad_fmt.frame_time(f0 + 12, fps)))], fps)
        assert codes(check.check_mad(m, "x.mad")) == {"MAD_WINDOW_GAP"}, (fps, f0)


def test_overlap_is_found_against_the_longest_earlier_window():
    m = windows_mad([("Long", 0, 100), ("B", 10, 20), ("C", 30, 40)])
    found = [f for f in check.check_mad(m, "x.mad") if f.code == "MAD_WINDOW_OVERLAP"]
    assert [f.animation for f in found] == ["B", "C"]
    assert all("'Long'" in f.message for f in found)


def test_window_rules_sort_by_time_not_table_order():
    m = windows_mad([("Open", 7, 13), ("Close", 0, 6)])
    assert check.check_mad(m, "x.mad") == []


def test_unbound_track_in_no_animation_is_info(tmp_path):
    fac = ShipFactory()
    mad_edit(rename_track("Wing_L", "wing_l"))(fac)
    mad_edit(set_bits("wing_l", 0))(fac)
    hits = [f for f in run_check(tmp_path, fac) if f.code == "TRACK_UNBOUND"]
    assert [f.severity for f in hits] == [INFO]
    assert "'Wing_L'" in hits[0].message  # names the object it probably means


def test_unbound_track_hint_and_objects(tmp_path):
    fac = ShipFactory()
    mad_edit(rename_track("Wing_L", "wing_l"))(fac)
    found = run_check(tmp_path, fac)
    unbound = [f for f in found if f.code == "TRACK_UNBOUND"]
    assert unbound[0].severity == WARNING and unbound[0].objects == ["wing_l"]
    assert "case-sensitive" in unbound[0].message
    assert "OBJECT_NOT_ANIMATED" not in codes(found)  # the object without a track is not news


def test_lif_team_offset_past_the_file_with_its_flag_unset_is_info(tmp_path):
    fac = ShipFactory()
    lif_put(40, "<I", 10**6)(fac)
    hits = [f for f in run_check(tmp_path, fac) if f.code == "LIF_TEAM_OFFSET"]
    assert [f.severity for f in hits] == [INFO]


def test_rest_pose_jump_names_objects_and_size(tmp_path):
    fac = ShipFactory()
    mad_edit(set_value("Wing_L", -2, 2, -4.5))(fac)
    (f,) = [f for f in run_check(tmp_path, fac) if f.code == "REST_POSE_JUMP"]
    assert f.objects == ["Wing_L"] and f.animation == "Wings_Open"
    assert "0.5" in f.message and "ends" in f.message


# --------------------------------------------------------------------------- where findings point


def shp_line_of(fac, key):
    return next(i for i, line in enumerate(fac.shp_lines, 1) if line.split(" ", 1)[0] == key)


@pytest.mark.parametrize(
    "code, mutate, key",
    [
        ("SHP_ANIM_MISSING", shp("MadDockAnims", "1, Wings_Opn, 1, Wings_Close, 0, 0"), "MadDockAnims"),
        ("SHP_GROUP_MISSING", shp("MadDockAnims", "1, Wings_Open"), "MadDockAnims"),
        ("SHP_STARTINFO_SCANF", shp("MadStartInfo", "1, Wings_Open, 0, Wings_Close"), "MadStartInfo"),
        ("SHP_STARTINFO_ANIM_MISSING", shp("MadStartInfo", "1 , Nope , 0 , Nope"), "MadStartInfo"),
        (
            "SHP_THRESHOLD_RANGE",
            shp("madGunOpenDamagedHealthThreshold", "2"),
            "madGunOpenDamagedHealthThreshold",
        ),
        ("MAD_MISSING", omit("mad"), "BindAnimations"),
    ],
)
def test_shp_findings_give_the_line(tmp_path, code, mutate, key):
    fac = ShipFactory()
    mutate(fac)
    hits = [f for f in run_check(tmp_path, fac) if f.code == code]
    assert hits and all(f.line == shp_line_of(fac, key) for f in hits), hits
    assert all(f.file.endswith("Moth.shp") for f in hits)


def test_lod_findings_give_the_line(tmp_path):
    fac = ShipFactory()
    lod_add("baseScalar -2")(fac)
    (f,) = [f for f in run_check(tmp_path, fac) if f.code == "LOD_SCALAR_RANGE"]
    assert f.file.endswith("Moth.lod") and f.line == 3


def test_key_order_gives_the_byte_offset(tmp_path):
    fac = ShipFactory()
    mad_edit(set_time("Wing_R", 2, START_OPEN))(fac)
    shp_path = fac.write(tmp_path)
    data = fac.paths(tmp_path)["mad"].read_bytes()
    rec = u32_at(data, 32) + 48 * 2
    (f,) = check.check_ship(shp_path)
    assert (f.code, f.severity) == ("MAD_KEY_ORDER", ERROR)
    assert f.offset == u32_at(data, rec + 16) + 4 * 3
    assert f.file.endswith("Moth.mad") and "strictly increasing" in f.message


def test_geo_findings_give_the_byte_offset(tmp_path):
    fac = ShipFactory()
    geo_poly_put(GEO_V, "<H", 99)(fac)
    shp_path = fac.write(tmp_path)
    data = fac.paths(tmp_path)["geo"].read_bytes()
    (f,) = [f for f in check.check_ship(shp_path) if f.code == "GEO_VERTEX_INDEX"]
    assert f.offset == u32_at(data, geo_obj(0) + 32) and f.objects == ["Body"]


# --------------------------------------------------------------------------- failures of the checker itself


def test_a_missing_mesh_does_not_hide_the_other_files_findings(tmp_path):
    fac = ShipFactory()
    lod_lines("type0 Mesh", "pMeshFile0 Moth\\Rl0\\LOD0\\Missing.geo", "baseScalar -1")(fac)
    shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close")(fac)
    mad_edit(anim(1, start=nextafter32(START_OPEN)))(fac)
    found = run_check(tmp_path, fac)
    (mesh,) = [f for f in found if f.code == "MESH_MISSING"]
    assert "Missing.geo" in mesh.message
    assert mesh.severity == ERROR and mesh.file.endswith("Moth.lod") and mesh.line == 2
    assert {"SHP_GROUP_MISSING", "LOD_SCALAR_RANGE", "MAD_NO_START_KEY"} <= codes(found)
    assert len([f for f in found if f.code == "MESH_MISSING"]) == 1
    assert "FILE_MISSING" not in codes(found)


def test_a_broken_mad_is_reported_once(tmp_path):
    fac = ShipFactory()
    lod_lines("type0 Mesh", "pMeshFile0 Nowhere.geo")(fac)
    mad_patch(lambda b: b[:20])(fac)
    found = run_check(tmp_path, fac)
    assert sorted(f.code for f in found) == ["MAD_TRUNCATED", "MESH_MISSING"]


def test_no_lodfile_reports_the_shp_finding(tmp_path):
    fac = ShipFactory()
    shp("LODFile", None)(fac)
    omit("mad")(fac)
    found = run_check(tmp_path, fac)
    assert "SHP_NO_LODFILE" in codes(found) and check.exit_code(found) == 1


def test_file_unreadable(tmp_path, monkeypatch):
    import errno

    shp_path = ShipFactory().write(tmp_path)
    real = Path.read_bytes

    def read_bytes(self):
        if self.suffix == ".lod":
            raise OSError(errno.EIO, os.strerror(errno.EIO), str(self))
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", read_bytes)
    found = check.check_ship(shp_path)
    assert [(f.code, f.severity) for f in found] == [("FILE_UNREADABLE", ERROR)]
    assert "Moth.lod" in found[0].file and "Input/output error" in found[0].message


@pytest.mark.parametrize(
    "module, code", [("mad", "MAD_INTERNAL"), ("geo", "GEO_INTERNAL"), ("lif", "LIF_INTERNAL")]
)
def test_reader_bugs_become_their_internal_code(tmp_path, module, code):
    import importlib

    mod = importlib.import_module(f"madview.formats.{module}")

    def broken(*a, **k):
        raise ZeroDivisionError("simulated reader bug")

    # _read is wrapped by formats._binary.only_format_errors: break the function it guards
    cell = next(c for c in mod._read.__closure__ if callable(c.cell_contents))
    original = cell.cell_contents
    cell.cell_contents = broken
    try:
        found = run_check(tmp_path, ShipFactory())
    finally:
        cell.cell_contents = original
    assert code in codes(found), found
    assert all(f.severity == ERROR for f in found if f.code == code)


def test_checker_bugs_become_check_internal_and_the_rest_still_runs(tmp_path, monkeypatch):
    def broken(ship):
        raise ZeroDivisionError("simulated rule bug")

    monkeypatch.setitem(check.RULES, "ship", [(broken, "a broken rule")] + check.RULES["ship"])
    fac = ShipFactory()
    shp("MadDockAnims", "1, Wings_Opn, 1, Wings_Close, 0, 0")(fac)
    found = run_check(tmp_path, fac)
    assert {"CHECK_INTERNAL", "SHP_ANIM_MISSING"} <= codes(found)
    assert check.exit_code(found) == 1


def _flip(data: bytes, rng, n: int) -> bytes:
    b = bytearray(data)
    for _ in range(n):
        i = int(rng.integers(len(b)))
        b[i] = int(rng.integers(256))
    return bytes(b)


@pytest.mark.parametrize("role", ["mad", "geo", "lif", "shp", "lod"])
def test_corrupt_files_never_break_the_checker(tmp_path, role):
    rng = np.random.default_rng(7)
    clean = ShipFactory()
    clean_path = clean.write(tmp_path / "clean")
    original = clean.paths(tmp_path / "clean")[role].read_bytes()
    for i in range(40):
        fac = ShipFactory()
        n = int(rng.integers(1, 8))
        data = _flip(original, rng, n) if i % 4 else original[: int(rng.integers(len(original)))]
        setattr(fac, f"{role}_bytes", data)
        found = run_check(tmp_path / str(i), fac)
        assert all(f.code in check.all_codes() for f in found), found
        assert "CHECK_INTERNAL" not in codes(found), [str(f) for f in found]
    assert check.check_ship(clean_path) == []


# --------------------------------------------------------------------------- the command line


def cli(*args, cwd=None):
    return support.run_madview("check", *args, cwd=cwd)


def fleet(tmp_path) -> Path:
    """A folder of five ships in two races: clean, error, warning, info only, unreadable .mad."""
    root = tmp_path / "mods"
    ShipFactory().write(root / "a")
    f = ShipFactory("Wasp")
    shp("MadDockAnims", "1, Wings_Opn, 1, Wings_Close, 0, 0")(f)
    f.write(root / "a")
    f = ShipFactory("Hornet")
    mad_edit(set_tcb("Body", 2, 0, 1.5))(f)
    f.write(root / "b")
    f = ShipFactory("Gnat")
    f.bits["Body"] = 0  # a track in no animation: info
    f.write(root / "b" / "deeper")
    f = ShipFactory("Midge")
    mad_put(0, "8s", b"garbage!")(f)
    f.write(root / "b")
    return root


def main(capsys, *args) -> tuple[int, str, str]:
    """``madview check ARGS`` in this process: (exit code, stdout, stderr)."""
    from madview.cli import main as madview_main

    capsys.readouterr()
    rc = madview_main(["check", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_exit_codes(tmp_path, capsys):
    rc, out, _ = main(capsys, ShipFactory().write(tmp_path / "c"))
    assert rc == 0 and "0 error(s), 0 warning(s), 0 info" in out
    f = ShipFactory()
    shp("MadDockAnims", "1, Wings_Opn, 1, Wings_Close, 0, 0")(f)
    rc, out, _ = main(capsys, f.write(tmp_path / "e"))
    assert rc == 1 and "error SHP_ANIM_MISSING" in out and "Moth.shp:6:" in out
    f = ShipFactory()
    mad_edit(set_tcb("Body", 2, 0, 1.5))(f)
    rc, out, _ = main(capsys, f.write(tmp_path / "w"))
    assert rc == 0 and "warning MAD_TCB_RANGE" in out and "0 error(s), 1 warning(s)" in out


def test_cli_json_and_parallel_folder(tmp_path, capsys):
    root = fleet(tmp_path)
    r2 = cli(root, "--json", "--jobs", "2")  # a real process pool, in a real process
    rc1, out1, _ = main(capsys, root, "--json", "--jobs", "1")
    assert rc1 == r2.returncode == 1, r2.stderr
    assert out1 == r2.stdout
    found = json.loads(out1)
    assert isinstance(found, list) and found
    table = check.all_codes()
    for f in found:
        assert {"code", "severity", "message", "file", "line", "offset", "objects", "animation"} <= set(f)
        assert f["code"] in table and f["severity"] in (ERROR, WARNING, INFO) and f["message"] and f["file"]
    by_code = {f["code"]: f for f in found}
    # every .shp below the folder
    assert {"SHP_ANIM_MISSING", "MAD_TCB_RANGE", "MAD_TRACK_UNUSED", "MAD_IDENT"} <= set(by_code)
    assert by_code["SHP_ANIM_MISSING"]["line"] == 6 and by_code["SHP_ANIM_MISSING"]["file"].endswith(
        "Wasp.shp"
    )
    assert by_code["MAD_IDENT"]["offset"] == 0 and by_code["MAD_IDENT"]["file"].endswith("Midge.mad")
    assert by_code["MAD_TCB_RANGE"]["objects"] == ["Body"]
    assert by_code["MAD_TRACK_UNUSED"]["file"].endswith("Gnat.mad")
    for key in ("jump_units", "jump_deg", "jump_px"):
        assert key in found[0]
    assert check.find_ships([str(root)]) == sorted(str(p) for p in root.rglob("*.shp"))
    # the same as the library gives, in process or in a pool
    lib = [f.to_dict() for f in check.check_paths([str(root)], jobs=2, progress=False)]
    assert lib == found


def test_cli_min_severity(tmp_path, capsys):
    rc, out, _ = main(capsys, fleet(tmp_path), "--json", "--min-severity", "error")
    found = json.loads(out)
    assert rc == 1 and found and {f["severity"] for f in found} == {ERROR}


def test_cli_no_traceback_on_bad_input(tmp_path, capsys):
    bad = []
    f = ShipFactory("Corrupt")
    f.mad_bytes = b"Mellonn\0" + bytes(range(256)) * 3
    bad.append(f.write(tmp_path / "1"))
    f = ShipFactory("Keys")
    mad_edit(set_time("Wing_R", 2, START_OPEN))(f)  # MAD_KEY_ORDER
    bad.append(f.write(tmp_path / "2"))
    garbage = tmp_path / "3" / "R1"
    garbage.mkdir(parents=True)
    (garbage / "Noise.shp").write_bytes(
        bytes(np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8))
    )
    (garbage / "Empty.shp").write_bytes(b"")
    (garbage / "Lone.mad").write_bytes(b"\0" * 7)
    (garbage / "Lone.geo").write_bytes(b"RMF97ba\0" + b"\xff" * 100)
    bad += [
        garbage / "Noise.shp",
        garbage / "Empty.shp",
        garbage / "Lone.mad",
        garbage / "Lone.geo",
    ]
    r = cli(*bad)
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, r.stderr
    assert r.returncode == 1, r.stderr
    assert "MAD_KEY_ORDER" in r.stdout
    r = cli(tmp_path / "nowhere" / "Ghost.shp")  # a PATH that is not there is bad input (issue 15)
    assert (
        r.returncode == 2 and "Ghost.shp: no such file or folder" in r.stderr and "Traceback" not in r.stderr
    )
    rc, out, err = main(capsys, tmp_path / "1", "--json")  # the folder holding Corrupt
    assert rc == 1 and json.loads(out)[0]["code"].startswith("MAD_")
    empty = tmp_path / "empty"
    empty.mkdir()
    r = cli(empty, tmp_path / "nowhere")
    assert r.returncode == 2 and "no .shp files" in r.stderr and "Traceback" not in r.stderr


def test_cli_demo_fleet_is_clean(capsys):
    r = cli(DEMO)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 error(s), 0 warning(s)" in r.stdout
    rc, out, _ = main(capsys, DEMO, "--json", "--jobs", "2")
    assert rc == 0 and [f for f in json.loads(out) if f["severity"] != INFO] == []


def test_cli_codes_lists_every_code(capsys):
    rc, out, _ = main(capsys, "--codes")
    assert rc == 0
    assert {line.split()[0] for line in out.splitlines() if line.strip()} == set(check.all_codes())


def test_progress_bar_does_not_change_the_result(tmp_path, capsys):
    root = fleet(tmp_path)
    quiet = check.check_paths([str(root)], jobs=1, progress=False)
    shown = check.check_paths([str(root)], jobs=1, progress=True)
    assert [f.to_dict() for f in shown] == [f.to_dict() for f in quiet]


# --------------------------------------------------------------------------- docs/check-codes.md


def test_codes_doc_is_complete_and_up_to_date():
    gen = support.load_script("scripts/gen_check_codes.py")
    text = gen.render()  # fails when a code has no advice
    for code, v in check.all_codes().items():
        assert f"| `{code}` | {' / '.join(v.severities)} | {v.text.replace('|', chr(92) + '|')} |" in text
    assert (ROOT / "docs" / "check-codes.md").read_text(encoding="utf-8") == text, (
        "docs/check-codes.md is stale: run python scripts/gen_check_codes.py"
    )


# --------------------------------------------------------------------------- archives


def _big_codes(found) -> list[str]:
    return sorted(f.code for f in found if f.code.startswith("BIG_"))


def test_archive_findings_are_reported_once_per_archive(tmp_path):
    wasp = ShipFactory("Wasp")
    mad_edit(set_tcb("Body", 2, 0, 1.5))(wasp)
    wasp.write(tmp_path)
    fac = ShipFactory()
    arc(extra={"..\\Evil.txt": b"x"}, crc_variant="sdl")(fac)
    member = fac.write(tmp_path)
    big_path = member.split(".big:")[0] + ".big"
    expect = ["BIG_CRC_SDL_ONLY", "BIG_UNSAFE_NAME"]
    whole = check.check_paths([big_path], jobs=1, progress=False)
    assert sorted(check.find_ships([big_path])) == [f"{big_path}:R1\\Moth.shp", f"{big_path}:R1\\Wasp.shp"]
    assert [(f.code, f.file) for f in whole if not f.code.startswith("BIG_")] == [
        ("MAD_TCB_RANGE", "Moth.big:R1\\Wasp.mad")
    ]  # both ships were checked ...
    assert _big_codes(whole) == expect  # ... the archive once
    assert all(f.file == big_path for f in whole if f.code.startswith("BIG_"))
    again = check.check_paths(
        [member, big_path.replace("Moth.big", "moth.BIG") + ":r1/wasp.shp", big_path], jobs=2, progress=False
    )
    assert _big_codes(again) == expect
    # the archive's findings come first, then the ships'
    assert [f.code.startswith("BIG_") for f in again][: len(expect)] == [True] * len(expect)


def test_archive_findings_point_at_the_toc_entry(tmp_path):
    from madview.formats import big

    fac = ShipFactory()
    arc(sort=False, toc=toc_set("R1\\Moth.lod", "crc1", 12345))(fac)
    member = fac.write(tmp_path)
    a = big.BigArchive(member.split(":R1")[0])
    index = next(e.index for e in a.entries if e.name == "R1\\Moth.lod")
    (f,) = [f for f in run_check(tmp_path, fac) if f.code == "BIG_CRC_MISMATCH"]
    assert f.offset == big.HEADER_SIZE + 32 * index and "'R1\\\\Moth.lod'" in f.message


def test_collision_names_both_entries(tmp_path):
    fac = ShipFactory()
    arc(extra={"R1\\Note.txt": b"a", "R1\\Note.txu": b"b"})(fac)
    (f,) = [f for f in run_check(tmp_path, fac) if f.code == "BIG_CRC_COLLISION"]
    assert "Note.txt" in f.message and "Note.txu" in f.message and f.severity == ERROR


def test_not_sorted_is_a_warning_when_only_unfindable_entries_are_out_of_place(tmp_path):
    def last_with_zero_crcs(toc):
        toc["crc1"][-1] = toc["crc2"][-1] = 0  # below every other pair: out of order, and wrong anyway

    fac = ShipFactory()
    arc(toc=last_with_zero_crcs)(fac)
    found = run_check(tmp_path, fac)
    sev = {f.code: f.severity for f in found if f.code.startswith("BIG_")}
    assert sev == {"BIG_NOT_SORTED": WARNING, "BIG_CRC_MISMATCH": ERROR}


def test_not_sorted_names_the_entries_the_game_misses(tmp_path):
    fac = ShipFactory()
    arc(toc=toc_reverse)(fac)
    (f,) = [f for f in run_check(tmp_path, fac) if f.code == "BIG_NOT_SORTED"]
    assert f.severity == ERROR and "misses" in f.message and "R1\\\\" in f.message


def test_an_unreadable_archive_is_one_finding(tmp_path):
    fac = ShipFactory()
    arc(raw=lambda b: b.__setitem__(slice(0, 7), b"RBF1.22"))(fac)
    member = fac.write(tmp_path)
    big_path = member.split(":R1")[0]
    for args in ([big_path], [member], [member, big_path]):
        found = check.check_paths(args, jobs=1, progress=False)
        assert [f.code for f in found] == ["BIG_UNREADABLE"], found
        assert "magic" in found[0].message and found[0].offset == 0
    assert check.exit_code(found) == 1


def test_archive_name_in_any_letter_case(tmp_path):
    fac = ShipFactory()
    arc()(fac)
    member = fac.write(tmp_path)
    wrong = member.replace("Moth.big", "MOTH.big")
    assert check.check_paths([wrong], jobs=1, progress=False) == []
    whole = wrong.split(":R1")[0]
    assert check.find_ships([whole]) == [member.split(":R1")[0] + ":R1\\Moth.shp"]
    (f,) = check.check_paths([member.replace("Moth.big", "Moth2.big")], jobs=1, progress=False)
    assert f.code == "FILE_MISSING" and "no such archive" in f.message and "Moth.big" in f.message


# --------------------------------------------------------------------------- lines of cross-file findings


def test_mesh_missing_gives_the_lod_line(tmp_path):
    fac = ShipFactory()
    lod_add("type1 Mesh", "pMeshFile1 Moth\\Rl0\\LOD1\\Moth.geo")(fac)
    (f,) = [f for f in run_check(tmp_path, fac) if f.code == "MESH_MISSING"]
    assert f.file.endswith("Moth.lod") and f.line == 4 and f.severity == ERROR


def test_every_missing_level_is_reported_when_level_0_is_missing(tmp_path):
    fac = ShipFactory()
    lod_lines(
        "type0 Mesh",
        "pMeshFile0 Moth\\Rl0\\LOD0\\Gone.geo",
        "type1 Mesh",
        "pMeshFile1 Moth\\Rl0\\LOD1\\Gone.geo",
    )(fac)
    found = [f for f in run_check(tmp_path, fac) if f.code == "MESH_MISSING"]
    assert [f.line for f in found] == [2, 4]  # one finding per level, each at its own line
    assert "pMeshFile0" in found[0].message and "pMeshFile1" in found[1].message


@pytest.mark.parametrize(
    "lines, key",
    [
        (["MadDockAnims 1, Wings_Open, 1, Wings_Close, 0, 0"], "MadDockAnims"),
        (["bindAnimations TRUE", "MadDockAnims 1, Wings_Open, 1, Wings_Close, 0, 0"], "bindAnimations"),
        ([], None),
    ],
)
def test_mad_not_bound_gives_the_shp_line(tmp_path, lines, key):
    fac = ShipFactory()
    fac.shp_lines = [x for x in fac.shp_lines if not x.startswith(("BindAnimations", "MadDockAnims"))] + lines
    (f,) = [f for f in run_check(tmp_path, fac) if f.code == "MAD_NOT_BOUND"]
    assert f.file.endswith("Moth.shp")
    assert f.line == (shp_line_of(fac, key) if key else None)


def test_textures_of_every_level_are_checked(tmp_path):
    import shutil

    fac = ShipFactory()
    lod_add("type1 Mesh", "pMeshFile1 Moth\\Rl0\\LOD1\\Moth.geo")(fac)
    shp_path = fac.write(tmp_path)
    lod0 = fac.paths(tmp_path)["geo"].parent
    lod1 = lod0.parent / "LOD1"
    shutil.copytree(lod0, lod1)
    b = bytearray((lod1 / "HULL.lif").read_bytes())
    lif_team_unused(b)
    (lod1 / "HULL.lif").write_bytes(bytes(b))
    found = check.check_ship(shp_path)
    assert [f.file for f in found if f.code == "LIF_TEAM_UNUSED"] == [str(lod1 / "HULL.lif")]
