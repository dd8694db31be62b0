"""madview.formats.lif: hand-made files, team colouring by hand-computed numbers, round trips, rejections."""

from __future__ import annotations

import struct

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from madview.errors import FormatError  # noqa: E402
from madview.formats import lif  # noqa: E402


def header(
    flags, w, h, data, palette, team0, team1, pcrc=0x11223344, icrc=0x55667788, version=0x104
) -> bytes:
    return b"Willy 7\0" + struct.pack(
        "<iiiiIIIIII", version, flags, w, h, pcrc, icrc, data, palette, team0, team1
    )


def palette_bytes() -> bytes:
    pal = bytearray(1024)
    pal[0:4] = bytes([10, 100, 250, 77])
    pal[4:8] = bytes([1, 2, 3, 4])
    for i in range(2, 256):
        pal[4 * i : 4 * i + 4] = bytes([i, 255 - i, i // 2, 255])
    return bytes(pal)


def hand_paletted() -> bytes:
    """3 x 2 paletted, base team colour (0x10): header 0..48, data 48..54, palette 54..1078, team0 1078..1334."""
    team0 = bytearray(256)
    team0[0] = 128
    team0[1] = 255
    return header(0x10, 3, 2, 48, 54, 1078, 0) + bytes([0, 1, 2, 3, 4, 5]) + palette_bytes() + bytes(team0)


def hand_rgba() -> bytes:
    """2 x 1 RGBA with both team colours: data 48..56, team0 56..58, team1 58..60."""
    return (
        header(0x38, 2, 1, 48, 0, 56, 58)
        + bytes([200, 100, 0, 5, 9, 8, 7, 6])
        + bytes([51, 0])
        + bytes([0, 255])
    )


def test_hand_paletted_reads():
    t = lif.read(hand_paletted())
    assert t.findings == []
    assert (t.width, t.height, t.flags, t.version) == (3, 2, 0x10, 0x104)
    assert (t.palette_crc, t.image_crc) == (0x11223344, 0x55667788)
    assert t.paletted and not t.alpha and t.team_base and not t.team_stripe
    assert t.data.dtype == np.uint8 and t.data.tolist() == [[0, 1, 2], [3, 4, 5]]  # row 0 first
    assert t.palette.shape == (256, 4) and t.palette[0].tolist() == [10, 100, 250, 77]
    assert t.team0.shape == (256,) and t.team0[:3].tolist() == [128, 255, 0]
    assert t.team1 is None
    assert lif.write(t) == hand_paletted()


def test_hand_rgba_reads():
    t = lif.read(hand_rgba())
    assert t.findings == []
    assert t.alpha and t.palette is None
    assert t.data.shape == (1, 2, 4) and t.data[0, 0].tolist() == [200, 100, 0, 5]
    assert t.team0.tolist() == [[51, 0]] and t.team1.tolist() == [[0, 255]]
    assert lif.write(t) == hand_rgba()


def test_read_path(tmp_path):
    p = tmp_path / "HULL.lif"
    p.write_bytes(hand_rgba())
    t = lif.read(p)
    assert t.path == str(p) and t == lif.read(hand_rgba())
    with pytest.raises(FormatError, match="no such LIF file"):
        lif.read(tmp_path / "nope.lif")


# --------------------------------------------------------------------------- team colour, by hand


def test_team_colour_paletted_hand_computed():
    t = lif.read(hand_paletted())
    t.flags |= lif.FLAG_TEAM1
    team1 = np.zeros(256, np.uint8)
    team1[0] = 64
    t.team1 = team1
    out = t.to_rgba(base=(250, 0, 50), stripe=(0, 255, 0), base_scalar=1.5, stripe_scalar=2.0)
    assert out.shape == (2, 3, 4) and out.dtype == np.uint8
    # palette entry 0 = (10, 100, 250, 77); e0 = min(1, 128/255 * 1.5) = 192/255; e1 = min(1, 64/255 * 2) = 128/255
    #   R: c' = 10*63/255 + 250*192/255 = 190.706;  c'' = 190.706*127/255 + 0*128/255   = 94.979  -> 95
    #   G: c' = 100*63/255 + 0          =  24.706;  c'' =  24.706*127/255 + 255*128/255 = 140.304 -> 140
    #   B: c' = 250*63/255 + 50*192/255 =  99.412;  c'' =  99.412*127/255 + 0           =  49.511 -> 50
    assert out[0, 0].tolist() == [95, 140, 50, 77]
    # entry 1: effect0 255 -> e0 = min(1, 1.5) = 1: the base colour; effect1 0: kept; alpha kept
    assert out[0, 1].tolist() == [250, 0, 50, 4]
    # entries 2..5: no influence
    assert out[0, 2].tolist() == [2, 253, 1, 255]
    assert out[1, 2].tolist() == [5, 250, 2, 255]


def test_team_colour_needs_flag_colour_and_table():
    t = lif.read(hand_paletted())
    plain = t.palette[t.data]
    assert np.array_equal(t.to_rgba(), plain)  # no colours given
    assert np.array_equal(t.to_rgba(stripe=(0, 0, 0), stripe_scalar=5), plain)  # flag 0x20 unset
    t.flags = 0  # the table is there, the flag is not: e = 0
    assert np.array_equal(t.to_rgba(base=(0, 0, 0)), plain)
    t.flags = 0x10
    assert t.to_rgba(base=(0, 0, 0))[0, 1].tolist() == [0, 0, 0, 4]


def test_team_colour_rgba_hand_computed():
    t = lif.read(hand_rgba())
    out = t.to_rgba(base=(0, 0, 255), stripe=(255, 255, 255), base_scalar=1.0, stripe_scalar=1.0)
    # pixel 0 (200, 100, 0, 5): effect0 51 -> e0 = 0.2: (160, 80, 51); effect1 0
    assert out[0, 0].tolist() == [160, 80, 51, 5]
    # pixel 1 (9, 8, 7, 6): effect0 0; effect1 255 -> e1 = 1: white, alpha kept
    assert out[0, 1].tolist() == [255, 255, 255, 6]
    assert t.to_rgba(base=(0, 0, 255), stripe=(255, 255, 255), stripe_scalar=0.0)[0, 1].tolist() == [
        9,
        8,
        7,
        6,
    ]


def test_team_colour_rounding_is_half_up():
    # e = 255/255 * 0.5 = 0.5 exactly: c = 5, base = 0 -> 2.5 -> 3 (half up, not half to even)
    col = np.array([[5, 3, 1, 9]], np.uint8)
    out = lif.team_colour(col, np.array([255]), None, base=(0, 0, 0), base_scalar=0.5)
    assert out.tolist() == [[3, 2, 1, 9]]
    # a scalar above 1 saturates at e = 1
    assert lif.team_colour(col, np.array([200]), None, base=(7, 7, 7), base_scalar=2).tolist() == [
        [7, 7, 7, 9]
    ]


# --------------------------------------------------------------------------- round trips


@st.composite
def lif_files(draw) -> lif.LifFile:
    w, h = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    alpha = draw(st.booleans())
    flags = draw(st.integers(-(2**31), 2**31 - 1))
    flags = flags | lif.FLAG_ALPHA if alpha else flags & ~lif.FLAG_ALPHA

    def arr(shape):
        n = int(np.prod(shape))
        return np.frombuffer(draw(st.binary(min_size=n, max_size=n)), np.uint8).reshape(shape)

    data = arr((h, w, 4) if alpha else (h, w))
    palette = None if alpha else arr((256, 4))
    ts = (h, w) if alpha else (256,)
    team0 = arr(ts) if draw(st.booleans()) else None
    team1 = arr(ts) if draw(st.booleans()) else None
    crc = st.integers(0, 2**32 - 1)
    return lif.LifFile(w, h, flags, data, palette, team0, team1, draw(crc), draw(crc))


@given(lif_files())
def test_round_trip_hypothesis(t):
    data = lif.write(t)
    back = lif.read(data)
    assert back == t
    assert lif.write(back) == data
    # only the team findings (a flag without its table, a table without its flag) may appear
    assert {f.code for f in back.findings} <= {"LIF_TEAM_OFFSET", "LIF_TEAM_UNUSED"}
    rgba = back.to_rgba(base=(1, 2, 3), stripe=(250, 251, 252), base_scalar=0.7, stripe_scalar=3.0)
    assert rgba.shape == (t.height, t.width, 4) and rgba.dtype == np.uint8
    assert np.array_equal(rgba[..., 3], (t.data[..., 3] if t.alpha else t.palette[t.data][..., 3]))


def test_write_rejects_bad_objects():
    d = np.zeros((2, 3), np.uint8)
    with pytest.raises(ValueError, match=r"needs a \(256, 4\) palette, got none$"):
        lif.write(lif.LifFile(3, 2, 0, d, None))
    with pytest.raises(ValueError, match=r"needs a \(256, 4\) palette, got \(3, 4\)$"):
        lif.write(lif.LifFile(3, 2, 0, d, np.zeros((3, 4), np.uint8)))
    with pytest.raises(ValueError, match="shape"):
        lif.write(lif.LifFile(2, 3, 0, d, np.zeros((256, 4), np.uint8)))
    with pytest.raises(ValueError, match="team0"):
        lif.write(lif.LifFile(3, 2, 0x10, d, np.zeros((256, 4), np.uint8), np.zeros(5, np.uint8)))
    with pytest.raises(ValueError, match="outside"):
        lif.write(lif.LifFile(0, 2, 0, np.zeros((2, 0), np.uint8), np.zeros((256, 4), np.uint8)))


# --------------------------------------------------------------------------- rejections and findings


def rejects(data: bytes, *needles: str, code: str | None = None) -> FormatError:
    with pytest.raises(FormatError) as ei:
        lif.read(data)
    msg = str(ei.value)
    for n in needles:
        assert n in msg, f"{n!r} not in {msg!r}"
    assert ei.value.__cause__ is None, f"internal error wrapped: {msg}"
    if code is not None:
        assert ei.value.code == code
    return ei.value


def patched(base: bytes, fmt: str, offset: int, *values) -> bytes:
    b = bytearray(base)
    struct.pack_into(fmt, b, offset, *values)
    return bytes(b)


@pytest.mark.parametrize("n", [0, 8, 47])
def test_rejects_short(n):
    rejects(hand_rgba()[:n], "header", "48 bytes", code="LIF_TRUNCATED")


def test_rejects_identifier_and_version():
    rejects(b"Willy 8\0" + hand_rgba()[8:], "identifier", "Willy 7", code="LIF_IDENT")
    rejects(patched(hand_rgba(), "<i", 8, 0x103), "version", "0x103", "0x104", code="LIF_VERSION")


@pytest.mark.parametrize("v", [0, -1, 16385, 2**31 - 1])
def test_rejects_dimensions(v):
    rejects(patched(hand_rgba(), "<i", 16, v), "width", str(v), code="LIF_SIZE")
    rejects(patched(hand_rgba(), "<i", 20, v), "height", str(v), code="LIF_SIZE")


def test_rejects_image_past_end():
    # 16384 x 16384 RGBA is within the cap but cannot fit: rejected before any allocation
    e = rejects(
        patched(patched(hand_rgba(), "<i", 16, 16384), "<i", 20, 16384), "data offset", code="LIF_OFFSET"
    )
    assert e.offset == 32
    rejects(patched(hand_rgba(), "<I", 32, 0xFFFFFFFF), "data offset", "past the end of the file")
    rejects(patched(hand_rgba(), "<I", 32, 55), "data offset", "runs past the end")
    rejects(hand_paletted()[:50], "data offset")


def test_rejects_palette_past_end():
    rejects(
        patched(hand_paletted(), "<I", 36, 1334 - 1000),
        "palette offset",
        "runs past the end",
        code="LIF_OFFSET",
    )
    rejects(hand_paletted()[:1000], "palette offset")


def test_rejects_flagged_team_past_end():
    rejects(patched(hand_paletted(), "<I", 40, 1300), "teamEffect0 offset", code="LIF_OFFSET")
    rejects(patched(hand_rgba(), "<I", 44, 60), "teamEffect1 offset", "past the end", code="LIF_OFFSET")


def test_flagged_team_at_offset_zero_is_absent_with_a_finding():
    t = lif.read(patched(hand_rgba(), "<I", 40, 0))
    assert t.team0 is None and t.team1 is not None
    # the table's 2 bytes are still in the file, now after the last table the reader follows
    assert [f.code for f in t.findings] == ["LIF_TEAM_OFFSET", "LIF_LAYOUT"]
    assert t.findings[0].severity == "warning" and "0x10" in t.findings[0].message
    # no base colouring: pixel 0 only gets the stripe (effect 0 there), so it is unchanged
    assert t.to_rgba(base=(0, 0, 255), stripe=(255, 255, 255))[0, 0].tolist() == [200, 100, 0, 5]


def test_unflagged_team_tables():
    # flag unset, table in the file: loaded (round trip), reported, unused
    t = lif.read(patched(hand_paletted(), "<i", 12, 0))
    assert t.team0 is not None and [f.code for f in t.findings] == ["LIF_TEAM_UNUSED"]
    assert lif.write(t) == patched(hand_paletted(), "<i", 12, 0)
    # flag unset, offset past the end: the game never reads it
    t = lif.read(patched(patched(hand_paletted(), "<i", 12, 0), "<I", 40, 99999))
    assert t.team0 is None and [f.code for f in t.findings] == ["LIF_TEAM_OFFSET", "LIF_LAYOUT"]
    assert t.findings[0].severity == "info"


def test_layout_disagreement_is_a_finding():
    # palette first, then data: offsets followed, order reported
    base = hand_paletted()
    pal, data, team = base[54:1078], base[48:54], base[1078:]
    moved = header(0x10, 3, 2, 48 + 1024, 48, 1078, 0) + pal + data + team
    t = lif.read(moved)
    assert t == lif.read(base)
    assert [f.code for f in t.findings] == ["LIF_LAYOUT"] and t.findings[0].severity == "info"
    assert "data at 0x430 (expected 0x30)" in t.findings[0].message
    assert lif.write(t) == base
    # data inside the header: followed, but a warning
    t = lif.read(patched(base, "<I", 32, 0))
    assert t.findings[0].code == "LIF_LAYOUT" and t.findings[0].severity == "warning"
    assert "overlaps the header" in t.findings[0].message
    # trailing bytes
    t = lif.read(base + b"\0" * 7)
    assert [f.code for f in t.findings] == ["LIF_LAYOUT"] and "7 bytes" in t.findings[0].message
    # an RGBA image with a palette offset
    t = lif.read(patched(hand_rgba(), "<I", 36, 48))
    assert [f.code for f in t.findings] == ["LIF_LAYOUT"]


def test_read_arrays_are_views():
    t = lif.read(hand_rgba())
    assert not t.data.flags.writeable
