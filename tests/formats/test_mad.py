"""madview.formats.mad: conformance vector, hand-made files, round trips, every rejection."""

from __future__ import annotations

import re
import struct
import zlib

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from madview.errors import AnimationNotFound, FormatError  # noqa: E402
from madview.formats import mad  # noqa: E402
from tests import support  # noqa: E402

CONFORMANCE = support.vector("conformance.mad")


def f32bits(x) -> int:
    return struct.unpack("<I", struct.pack("<f", x))[0]


# --------------------------------------------------------------------------- conformance vector


@pytest.fixture(scope="module")
def conf_bytes() -> bytes:
    assert CONFORMANCE.exists(), f"{CONFORMANCE} missing: shared/ must sit beside the clone"
    return CONFORMANCE.read_bytes()


def test_conformance_reads(conf_bytes):
    m = mad.read(CONFORMANCE)
    assert m.path == str(CONFORMANCE)
    assert [a.name for a in m.animations] == ["Open", "Close", "Spin"]
    assert [a.loop for a in m.animations] == [False, False, True]
    assert [t.name for t in m.tracks] == ["Arm", "Gun(1)", "Dish"]
    assert m.findings == []
    assert m.fps == 30.0
    assert m.version == float(np.float32(0.91))
    # animation windows are frame / 30 in float32, bit-exact
    for a, (f0, f1) in zip(m.animations, [(0, 24), (25, 49), (51, 81)]):
        assert f32bits(a.start) == f32bits(mad.frame_time(f0, 30))
        assert f32bits(a.end) == f32bits(mad.frame_time(f1, 30))
    assert m.length == m.total_length()
    arm, gun, dish = m.tracks
    assert arm.animation_bits == 0b011 and gun.animation_bits == 0b111 and dish.animation_bits == 0b100
    assert arm.takes_part(0) and arm.takes_part(1) and not arm.takes_part(2)
    assert not dish.takes_part(0) and dish.takes_part(2) and not dish.takes_part(40)
    for t in m.tracks:
        assert t.name_crc == mad.name_crc(t.name)
        assert t.times.dtype == np.float32 and t.tcb.shape == (13, 3) and t.values.shape == (13, 6)
        # padding keys: copies of the first / last real keys at -1 and (last animation's end + 1)
        assert t.times[0] == np.float32(-1.0)
        assert t.times[-1] == np.float32(np.float32(m.animations[-1].end) + np.float32(1.0))
        assert np.array_equal(t.values[0], t.values[1]) and np.array_equal(t.values[-1], t.values[-2])
        assert np.array_equal(t.tcb[0], t.tcb[1]) and np.array_equal(t.tcb[-1], t.tcb[-2])
        assert np.all(np.diff(t.times) > 0)
        assert len(t.real_times) == 11 and t.real_values.shape == (11, 6) and t.real_tcb.shape == (11, 3)
        for a in m.animations:  # every key time of a window is bit-identical to the window's ends
            assert np.float32(a.start) in t.times and np.float32(a.end) in t.times
    # Arm's first real key: game translation (y, z, -x) is the JSON's (1.2053, 2.4466, -1.7200)
    x, y, z = arm.values[1, :3]
    assert np.allclose([y, z, -x], [1.20527375, 2.4465692, -1.72000122], atol=1e-6)
    # Gun(1) carries the extreme tension/continuity/bias
    assert np.abs(gun.tcb).max() <= 1.0 and np.abs(gun.tcb).max() > 0.9
    assert np.all(arm.tcb == 0)


def test_conformance_round_trip_is_byte_identical(conf_bytes):
    m = mad.read(conf_bytes)
    assert m.path is None
    assert mad.write(m) == conf_bytes
    assert mad.read(mad.write(m)) == m


def test_find_animation(conf_bytes):
    m = mad.read(CONFORMANCE)
    assert m.find_animation("Open") == 0
    assert m.find_animation("cLoSe") == 1
    assert m.find_animation("SPIN") == 2
    with pytest.raises(AnimationNotFound) as ei:
        m.find_animation("Wings_Open")
    msg = str(ei.value)
    assert "conformance.mad" in msg and "'Wings_Open'" in msg
    assert "'Open'" in msg and "'Close'" in msg and "'Spin'" in msg
    with pytest.raises(AnimationNotFound, match="no animations"):
        mad.MadFile([], []).find_animation("Open")


def test_name_crc_spec_example():
    assert zlib.crc32(b"Hangardoor") & 0xFFFF == 0x9E46
    assert mad.name_crc("Hangardoor") == 0x9E46
    assert mad.name_crc("hangardoor") != 0x9E46  # no case change
    assert mad.name_crc("") == 0


def test_frame_time_bit_exact():
    frames = np.arange(0, 5000)
    for fps in (30, 24, 25, 29.97, 60):
        got = mad.frame_time(frames, fps)
        assert got.dtype == np.float32
        want = [np.float32(f) / np.float32(fps) for f in frames[:300]]
        assert got[:300].tobytes() == np.array(want, np.float32).tobytes()
    assert isinstance(mad.frame_time(25, 30), np.float32)
    assert f32bits(mad.frame_time(25, 30)) == 0x3F555555  # 0.8333, as in conformance.mad


# --------------------------------------------------------------------------- a MAD made by hand


def hand_made() -> bytes:
    """One animation 'Go' (frames 0..15 at 30 fps, looping), one track 'Hatch', 2 real + 2 padding keys.

    Laid out by hand: header 0..40, table 40..56, track 56..104, times 104..120, tcb 120..168,
    x y z h p b 168..264, strings 264..273 ("Go\\0Hatch\\0").
    """
    strings = b"Go\0Hatch\0"
    out = bytearray()
    out += b"Mellonn\0"
    out += bytes.fromhex("c3f5683f")  # 0.91f
    out += struct.pack("<i", len(strings))
    out += struct.pack("<I", 264)  # string block offset
    out += struct.pack("<f", 0.5)  # length
    out += struct.pack("<f", 30.0)  # fps
    out += struct.pack("<i", 1)  # nObjects
    out += struct.pack("<I", 56)  # objPath
    out += struct.pack("<i", 1)  # nAnimations
    assert len(out) == 40
    out += struct.pack("<IffI", 0, 0.0, 0.5, 1)
    assert len(out) == 56
    out += struct.pack("<IHBBIiII", 3, zlib.crc32(b"Hatch") & 0xFFFF, 0, 0, 1, 4, 104, 120)
    out += struct.pack("<6I", 168, 184, 200, 216, 232, 248)
    assert len(out) == 104
    out += struct.pack("<4f", -1.0, 0.0, 0.5, 1.5)
    out += struct.pack("<12f", 0.25, -0.5, 1.0, 0.25, -0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    out += struct.pack("<4f", 1.0, 1.0, 2.0, 2.0)  # x
    out += struct.pack("<4f", 10.0, 10.0, 20.0, 20.0)  # y
    out += struct.pack("<4f", -3.0, -3.0, -3.0, -3.0)  # z
    out += struct.pack("<4f", 0.0, 0.0, 1.5, 1.5)  # h
    out += struct.pack("<4f", 0.125, 0.125, 0.0, 0.0)  # p
    out += struct.pack("<4f", 0.0, 0.0, -1.0, -1.0)  # b
    assert len(out) == 264
    out += strings
    return bytes(out)


def test_hand_made_reads():
    m = mad.read(hand_made())
    assert m.findings == []
    assert m.fps == 30.0 and m.length == 0.5
    assert m.animations == [mad.MadAnimation("Go", 0.0, 0.5, 1)]
    assert m.animations[0].loop
    (t,) = m.tracks
    assert t.name == "Hatch" and t.animation_bits == 1 and t.name_crc == mad.name_crc("Hatch")
    assert t.pad == b"\0\0"
    assert t.times.tolist() == [-1.0, 0.0, 0.5, 1.5]
    assert t.tcb.tolist() == [[0.25, -0.5, 1.0], [0.25, -0.5, 1.0], [0, 0, 0], [0, 0, 0]]
    assert t.values[:, 0].tolist() == [1, 1, 2, 2]
    assert t.values[:, 1].tolist() == [10, 10, 20, 20]
    assert t.values[:, 2].tolist() == [-3] * 4
    assert t.values[2].tolist() == [2.0, 20.0, -3.0, 1.5, 0.0, -1.0]
    assert t.real_times.tolist() == [0.0, 0.5]


def test_hand_made_round_trip_and_build():
    data = hand_made()
    assert mad.write(mad.read(data)) == data
    built = mad.build(
        [("Go", 0, 15, 1)],
        [
            {
                "name": "Hatch",
                "frames": [0, 15],
                "values": [[1, 10, -3, 0, 0.125, 0], [2, 20, -3, 1.5, 0, -1]],
                "tcb": [[0.25, -0.5, 1.0], [0, 0, 0]],
                "animation_bits": 1,
            }
        ],
        fps=30,
    )
    assert built == mad.read(data)
    assert mad.write(built) == data


def test_read_path_and_resource(tmp_path):
    p = tmp_path / "Strider.mad"
    p.write_bytes(hand_made())
    assert mad.read(p).path == str(p)
    assert mad.read(str(p)) == mad.read(hand_made())

    class Res:
        display = "Homeworld.big:R1\\Strider.mad"

        def read_bytes(self):
            return hand_made()

    m = mad.read(Res())
    assert m.path == Res.display
    with pytest.raises(FormatError, match="no such MAD file"):
        mad.read(tmp_path / "missing.mad")


def test_reader_follows_offsets_not_layout():
    """x and y path offsets swapped, and the tcb moved after the channels: the reader follows them."""
    data = bytearray(hand_made())
    struct.pack_into("<2I", data, 56 + 24, 184, 168)  # path x <-> path y
    m = mad.read(bytes(data))
    t = m.tracks[0]
    assert t.values[:, 0].tolist() == [10, 10, 20, 20] and t.values[:, 1].tolist() == [1, 1, 2, 2]
    # the writer lays it out canonically again
    again = mad.read(mad.write(m))
    assert again == m
    assert mad.write(again) == mad.write(m)


# --------------------------------------------------------------------------- build


def test_build_padding_and_times():
    m = mad.build(
        [("Close", 31, 45), ("Open", 0, 30, 0), {"name": "Loop", "start": 46, "end": 60, "loop": True}],
        [
            ("A", [0, 10, 30, 31, 45, 46, 60], np.arange(42).reshape(7, 6)),
            {"name": "B", "times": [0.0, 0.5, 1.0, 1.25], "values": np.ones((4, 6))},
        ],
        fps=30,
    )
    assert [a.name for a in m.animations] == ["Close", "Open", "Loop"]
    assert m.animations[2].flags == 1 and m.animations[2].loop
    a, b = m.tracks
    # the trailing padding key: the TABLE's last animation's end + 1 (Loop here)
    assert a.times[-1] == np.float32(mad.frame_time(60, 30) + np.float32(1))
    assert b.times[-1] == a.times[-1]
    assert a.times[0] == -1.0 and b.times[0] == -1.0
    assert a.times[1:-1].tobytes() == mad.frame_time(np.array([0, 10, 30, 31, 45, 46, 60]), 30).tobytes()
    assert np.array_equal(a.values[0], a.values[1]) and np.array_equal(a.values[-1], a.values[-2])
    assert np.array_equal(a.real_values, np.arange(42).reshape(7, 6))
    assert a.tcb.shape == (9, 3) and not a.tcb.any()
    # bits computed from exact key times: A has every window's start and end
    assert a.animation_bits == 0b111
    assert b.animation_bits == 0b010  # only Open's 0.0 and 1.0 are among its keys
    assert b.times.tolist() == [-1.0, 0.0, 0.5, 1.0, 1.25, 3.0]
    assert m.length == m.total_length()
    assert m.fps == 30.0
    data = mad.write(m)
    assert mad.read(data) == m


def test_build_animation_names_for_bits_and_errors():
    m = mad.build(
        [("Open", 0, 10), ("Close", 11, 20)],
        [{"name": "A", "frames": [0, 10, 11, 20], "values": np.zeros((4, 6)), "animations": ["close"]}],
    )
    assert m.tracks[0].animation_bits == 0b10
    with pytest.raises(ValueError, match="strictly increasing"):
        mad.build([("Open", 0, 10)], [{"name": "A", "frames": [5, 5], "values": np.zeros((2, 6))}])
    with pytest.raises(ValueError, match="strictly increasing"):  # a key past the trailing padding time
        mad.build([("Open", 0, 10)], [{"name": "A", "frames": [0, 100], "values": np.zeros((2, 6))}])
    with pytest.raises(ValueError, match="at most 32"):
        mad.build([(f"a{i}", i, i) for i in range(33)], [])
    with pytest.raises(ValueError, match="start"):
        mad.build([("Open", 10, 0)], [])
    m = mad.build([], [{"name": "A", "times": [0.0, 2.0], "values": np.zeros((2, 6))}])
    assert m.tracks[0].times.tolist() == [-1.0, 0.0, 2.0, 3.0]
    assert m.length == 0.0


def test_writer_layout():
    m = mad.build(
        [("Open", 0, 10), ("Close", 11, 20)],
        [
            {"name": "Arm", "frames": [0, 10, 11, 20], "values": np.zeros((4, 6))},
            {"name": "Gun(1)", "frames": [0, 5, 10], "values": np.zeros((3, 6))},
        ],
    )
    data = mad.write(m)
    (sb_len, sb_off, length, fps, n_obj, obj_path, n_anim) = struct.unpack_from("<iIffiIi", data, 12)
    assert (n_obj, n_anim, obj_path) == (2, 2, 40 + 32)
    assert sb_off == len(data) - sb_len
    assert data[sb_off:] == b"Open\0Close\0Arm\0Gun(1)\0"
    assert length == np.float32(np.float32(10 / 30) + (np.float32(20 / 30) - np.float32(11 / 30)))
    pos = obj_path + 48 * 2
    for i, n in enumerate((6, 5)):
        rec = struct.unpack_from("<IHBBIiII6I", data, obj_path + 48 * i)
        assert rec[5] == n and rec[6] == pos and rec[7] == pos + 4 * n
        assert list(rec[8:]) == [pos + 16 * n + 4 * n * k for k in range(6)]
        assert rec[1] == mad.name_crc(m.tracks[i].name)
        pos += 40 * n
    assert pos == sb_off
    # nameCRC is recomputed whatever the object holds; length None means "compute"
    m.tracks[0].name_crc = 1234
    m.length = None
    again = mad.write(m)
    assert again == data


def test_write_rejects_bad_objects():
    t = mad.MadTrack(
        "A", 1, np.zeros(3, np.float32), np.zeros((3, 3), np.float32), np.zeros((2, 6), np.float32)
    )
    with pytest.raises(ValueError, match="values"):
        mad.write(mad.MadFile([], [t]))
    with pytest.raises(ValueError, match="latin-1"):
        mad.write(mad.MadFile([mad.MadAnimation("\u263a", 0.0, 1.0)], []))
    with pytest.raises(ValueError, match="NUL"):
        mad.write(mad.MadFile([mad.MadAnimation("a\0b", 0.0, 1.0)], []))


def test_read_arrays_are_views():
    m = mad.read(hand_made())
    t = m.tracks[0]
    assert not t.times.flags.writeable
    assert np.array(t.values).flags.writeable  # a copy can be edited


def test_equality():
    a = mad.read(hand_made())
    b = mad.read(hand_made())
    assert a == b
    b.tracks[0] = mad.MadTrack(
        "Hatch",
        1,
        np.array(a.tracks[0].times),
        np.array(a.tracks[0].tcb),
        np.array(a.tracks[0].values) + 1,
        a.tracks[0].name_crc,
    )
    assert a != b
    assert a.tracks[0] != "Hatch"


# --------------------------------------------------------------------------- hypothesis round trips

f32_finite = st.floats(allow_nan=False, allow_infinity=False, width=32)
names = st.text(st.characters(min_codepoint=1, max_codepoint=255), max_size=12)


@st.composite
def mad_files(draw) -> mad.MadFile:
    n_anim = draw(st.integers(0, 5))
    anims = []
    for _ in range(n_anim):
        a, b = sorted([draw(f32_finite), draw(f32_finite)])
        anims.append(mad.MadAnimation(draw(names), a, b, draw(st.integers(0, 2**32 - 1))))
    tracks = []
    for _ in range(draw(st.integers(0, 4))):
        n = draw(st.integers(2, 7))
        times = np.sort(np.unique(np.array(draw(st.lists(f32_finite, min_size=n, max_size=n)), np.float32)))
        if len(times) < 2:
            times = np.array([-1.0, 0.0], np.float32)
        n = len(times)
        tcb = np.array(draw(st.lists(f32_finite, min_size=3 * n, max_size=3 * n)), np.float32).reshape(n, 3)
        vals = np.array(draw(st.lists(f32_finite, min_size=6 * n, max_size=6 * n)), np.float32).reshape(n, 6)
        name = draw(names)
        tracks.append(
            mad.MadTrack(
                name,
                draw(st.integers(0, 2**32 - 1)),
                times,
                tcb,
                vals,
                mad.name_crc(name),
                draw(st.binary(min_size=2, max_size=2)),
            )
        )
    return mad.MadFile(anims, tracks, fps=draw(f32_finite), length=draw(f32_finite))


@given(mad_files())
def test_round_trip_hypothesis(m):
    data = mad.write(m)
    back = mad.read(data)
    assert back == m
    assert mad.write(back) == data
    control = re.compile("[\x00-\x1f\x7f-\x9f]")  # names with control bytes are reported as corrupt
    bad_names = any(control.search(x.name) for x in [*m.animations, *m.tracks])
    codes = [f.code for f in back.findings if f.code != "MAD_NAME_NOT_PRINTABLE"]
    assert codes in ([], ["MAD_FPS"])
    assert any(f.code == "MAD_NAME_NOT_PRINTABLE" for f in back.findings) == bad_names


@given(
    st.lists(st.tuples(st.integers(0, 40), st.integers(0, 40)), min_size=0, max_size=3),
    st.sampled_from([24, 25, 30, 60]),
)
def test_build_round_trip_hypothesis(windows, fps):
    anims = []
    frame = 0
    for i, (gap, span) in enumerate(windows):
        anims.append((f"anim{i}", frame + gap, frame + gap + span, i & 1))
        frame += gap + span
    frames = sorted({0, frame} | {a[1] for a in anims} | {a[2] for a in anims})
    if len(frames) < 2:
        frames = [0, 1]
    rng = np.random.default_rng(len(frames))
    tracks = [{"name": "T", "frames": frames, "values": rng.standard_normal((len(frames), 6))}]
    m = mad.build(anims, tracks, fps=fps)
    assert m.tracks[0].animation_bits == (1 << len(anims)) - 1
    assert mad.read(mad.write(m)) == m


# --------------------------------------------------------------------------- rejections


def base_file() -> bytes:
    """Two animations, two tracks (Arm 4 keys + 2 padding, Gun 3 + 2), canonical layout."""
    return mad.write(
        mad.build(
            [("Open", 0, 10), ("Close", 11, 20)],
            [
                {"name": "Arm", "frames": [0, 10, 11, 20], "values": np.arange(24).reshape(4, 6)},
                {"name": "Gun", "frames": [0, 5, 20], "values": np.ones((3, 6)), "tcb": np.full((3, 3), 0.5)},
            ],
        )
    )


OBJ = 40 + 32  # objPath of base_file()
ARM_T = OBJ + 96  # Arm's times (6 keys)
GUN_T = ARM_T + 240  # Gun's times (5 keys)


def patched(fmt: str, offset: int, *values, data: bytes | None = None) -> bytes:
    b = bytearray(base_file() if data is None else data)
    struct.pack_into(fmt, b, offset, *values)
    return bytes(b)


def rejects(data: bytes, *needles: str, code: str | None = None) -> FormatError:
    with pytest.raises(FormatError) as ei:
        mad.read(data)
    msg = str(ei.value)
    for n in needles:
        assert n in msg, f"{n!r} not in {msg!r}"
    assert ei.value.__cause__ is None, f"internal error wrapped: {msg}"
    assert ei.value.code.startswith("MAD_") and ei.value.code != "MAD_INTERNAL"
    if code is not None:
        assert ei.value.code == code
    return ei.value


def test_base_file_is_valid():
    m = mad.read(base_file())
    assert m.findings == []
    assert len(m.tracks) == 2 and m.tracks[1].times.shape == (5,)
    assert struct.unpack_from("<f", base_file(), GUN_T)[0] == -1.0


def test_error_message_style(tmp_path):
    p = tmp_path / "Strider.mad"
    p.write_bytes(patched("<I", OBJ + 48 + 16, 0x9F00))
    with pytest.raises(FormatError) as ei:
        mad.read(p)
    size = p.stat().st_size
    assert str(ei.value) == (
        f"Strider.mad: offset {OBJ + 48 + 16:#x}: track 1 'Gun' times offset 0x9f00 is past the end "
        f"of the file ({size} bytes)"
    )
    assert ei.value.offset == OBJ + 48 + 16 and ei.value.field == "track 1 'Gun' times offset"


@pytest.mark.parametrize("n", [0, 1, 20, 39])
def test_rejects_short_file(n):
    e = rejects(base_file()[:n], "header", "40 bytes", code="MAD_TRUNCATED")
    assert e.offset == 0


def test_rejects_truncated_body():
    data = base_file()
    rejects(data[:100])
    rejects(data[: GUN_T + 10])


def test_rejects_identifier():
    rejects(patched("8s", 0, b"Mellonm\0"), "identifier", "Mellonn", code="MAD_IDENT")
    rejects(b"RMF97ba\0" + base_file()[8:], "identifier")


def test_rejects_version():
    e = rejects(patched("<f", 8, 0.9), "version", "0.91", "c3 f5 68 3f", code="MAD_VERSION")
    assert e.offset == 8
    rejects(patched("4s", 8, bytes.fromhex("c4f5683f")), "version", "c4 f5 68 3f")  # the next float up


@pytest.mark.parametrize("n", [-1, 33, 2**31 - 1, -(2**31)])
def test_rejects_animation_count(n):
    rejects(patched("<i", 36, n), "nAnimations", str(n), code="MAD_ANIM_COUNT")


def test_rejects_animation_table_past_end():
    data = base_file()
    small = data[:40] + data[-16:]  # nAnimations 2 needs 72 bytes
    rejects(small, "nAnimations")


@pytest.mark.parametrize("n", [-1, 2**31 - 1, 10_000])
def test_rejects_object_count(n):
    rejects(patched("<i", 28, n), "nObjects", str(n), code="MAD_OBJ_COUNT")


def test_rejects_obj_path():
    rejects(patched("<I", 32, 0xFFFFFFF0), "objPath", "past the end", code="MAD_OBJ_PATH")
    rejects(patched("<I", 32, len(base_file()) - 60), "objPath", "past the end")
    rejects(patched("<I", 32, 0), "objPath", "header and animation table")
    rejects(patched("<I", 32, 40), "objPath", "header and animation table")
    rejects(patched("<I", 32, OBJ - 4), "objPath")


def test_rejects_string_block_length():
    rejects(patched("<i", 12, -1), "stringBlockLength", "-1", code="MAD_STRING_BLOCK")
    rejects(patched("<i", 12, len(base_file()) + 1), "stringBlockLength")
    rejects(patched("<i", 12, 0), "name offset", "past the end of the string block")


def test_string_block_offset_disagreement_is_a_finding():
    data = patched("<I", 16, 1234)
    m = mad.read(data)
    assert [f.code for f in m.findings] == ["MAD_STRING_BLOCK_OFFSET"]
    assert "0x4d2" in m.findings[0].message
    assert m == mad.read(base_file())
    # the game takes the LAST stringBlockLength bytes: extra bytes before it are just skipped
    data = base_file()
    sb_len = struct.unpack_from("<i", data, 12)[0]
    sb = len(data) - sb_len
    longer = data[:sb] + b"\xaa\xbb\xcc" + data[sb:]
    m = mad.read(longer)
    assert [f.code for f in m.findings] == ["MAD_STRING_BLOCK_OFFSET"]
    assert [t.name for t in m.tracks] == ["Arm", "Gun"]


def test_rejects_string_offsets():
    rejects(
        patched("<I", 40, 1000),
        "animation 0 name offset",
        "past the end of the string block",
        code="MAD_STRING",
    )
    rejects(patched("<I", 40 + 16, 0xFFFFFFFF), "animation 1 name offset")
    rejects(patched("<I", OBJ + 48, 23), "track 1 name offset", "string block")
    data = bytearray(base_file())
    data[-1] = ord("x")  # the last name loses its NUL
    rejects(bytes(data), "track 1 name offset", "NUL")


@pytest.mark.parametrize("n", [1, 0, -5, 2**31 - 1])
def test_rejects_keyframe_count(n):
    rejects(patched("<i", OBJ + 12, n), "track 0 'Arm' nKeyframes", str(n), code="MAD_KEY_COUNT")


def test_rejects_key_data_offsets():
    size = len(base_file())
    rejects(
        patched("<I", OBJ + 16, size),
        "track 0 'Arm' times offset",
        "past the end of the file",
        code="MAD_KEY_OFFSET",
    )
    rejects(patched("<I", OBJ + 48 + 20, size - 20), "track 1 'Gun' parameters offset", "runs past the end")
    rejects(patched("<I", OBJ + 48 + 24 + 8, 0xFFFFFFFF), "track 1 'Gun' path z offset")
    rejects(patched("<I", OBJ + 24 + 20, size - 8), "track 0 'Arm' path b offset")
    # more keys than the data holds
    rejects(patched("<i", OBJ + 48 + 12, 400), "track 1 'Gun'", "offset")


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_rejects_non_finite_key_data(bad):
    e = rejects(patched("<f", GUN_T + 8, bad), "track 1 'Gun' time of key 2", "finite", code="MAD_NOT_FINITE")
    assert e.offset == GUN_T + 8
    # tcb of Gun: after its 5 times; key 3's continuity
    e = rejects(patched("<f", GUN_T + 20 + 12 * 3 + 4, bad), "track 1 'Gun' continuity of key 3", "finite")
    assert e.offset == GUN_T + 20 + 40
    # Arm's y channel: after 6 times, 18 tcb floats, 6 x values; key 4
    off = ARM_T + 4 * (6 + 18 + 6 + 4)
    e = rejects(patched("<f", off, bad), "track 0 'Arm' y value of key 4", "finite")
    assert e.offset == off


def test_rejects_non_finite_in_non_canonical_layout():
    data = patched("<2I", OBJ + 24, ARM_T + 4 * 30, ARM_T + 4 * 24)  # x <-> y swapped
    assert mad.read(data).tracks[0].values.shape == (6, 6)
    rejects(patched("<f", ARM_T + 4 * (24 + 4), float("nan"), data=data), "track 0 'Arm' y value of key 4")
    rejects(patched("<f", ARM_T + 4, float("nan"), data=data), "track 0 'Arm' time of key 1")
    rejects(patched("<f", ARM_T + 4 * 8, float("inf"), data=data), "track 0 'Arm' bias of key 0")


def swapped_blocks() -> bytes:
    """base_file() with Gun's key block stored before Arm's: each track canonical, the two blocks
    still back to back, but not in track order."""
    b = bytearray(base_file())
    arm, gun = bytes(b[ARM_T : ARM_T + 240]), bytes(b[GUN_T : GUN_T + 200])
    b[ARM_T : ARM_T + 440] = gun + arm
    for rec, shift in ((OBJ, 200), (OBJ + 48, -240)):
        offs = struct.unpack_from("<8I", b, rec + 16)
        struct.pack_into("<8I", b, rec + 16, *(o + shift for o in offs))
    return bytes(b)


def test_blocks_out_of_track_order():
    assert mad.read(swapped_blocks()) == mad.read(base_file())
    assert mad.read(swapped_blocks()).findings == []
    # a NaN in either block is found and named by its track (Gun now at ARM_T, Arm after it)
    e = rejects(patched("<f", ARM_T + 8, float("nan"), data=swapped_blocks()), "track 1 'Gun' time of key 2")
    assert e.offset == ARM_T + 8
    rejects(
        patched("<f", ARM_T + 200 + 4 * 28, float("inf"), data=swapped_blocks()),
        "track 0 'Arm' x value of key 4",
    )
    rejects(
        patched("<f", ARM_T + 200 + 4, 5.0, data=swapped_blocks()),
        "track 0 'Arm' time of key 2",
        code="MAD_KEY_ORDER",
    )


def test_rejects_times_not_increasing():
    e = rejects(
        patched("<f", GUN_T + 12, 0.0),
        "track 1 'Gun' time of key 3",
        "strictly increasing",
        code="MAD_KEY_ORDER",
    )
    assert e.offset == GUN_T + 12
    rejects(patched("<f", ARM_T + 4, -1.0), "track 0 'Arm' time of key 1", "strictly increasing")
    rejects(patched("<f", ARM_T + 4 * 5, 0.5), "track 0 'Arm' time of key 5")


def test_rejects_animation_times():
    rejects(patched("<f", 44, float("nan")), "animation 0 'Open' startTime", "finite", code="MAD_ANIM_TIMES")
    rejects(patched("<f", 40 + 16 + 8, float("inf")), "animation 1 'Close' endTime", "finite")
    rejects(patched("<f", 44, 5.0), "animation 0 'Open' startTime", "after its endTime")


def test_findings_for_tolerated_problems():
    m = mad.read(patched("<H", OBJ + 4, 0x1234))
    assert [f.code for f in m.findings] == ["MAD_NAME_CRC"]
    assert m.findings[0].objects == ["Arm"]
    assert mad.read(patched("<H", OBJ + 4, 0)).findings == []
    m = mad.read(patched("<f", 24, 0.0))
    assert [f.code for f in m.findings] == ["MAD_FPS"]


def test_zero_tracks_and_animations():
    m = mad.MadFile([], [])
    data = mad.write(m)
    assert len(data) == 40
    assert mad.read(data) == m
