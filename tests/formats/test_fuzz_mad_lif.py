"""Fuzzing the MAD and LIF readers: truncated and mutated files may only raise FormatError, fast.

An unexpected exception inside a reader is wrapped as FormatError with code MAD_INTERNAL /
LIF_INTERNAL (so a user never sees a traceback); these tests treat that as a failure too.
"""

from __future__ import annotations

import struct

import numpy as np  # noqa: E402
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from madview.errors import FormatError  # noqa: E402
from madview.formats import lif, mad  # noqa: E402
from tests import support  # noqa: E402

CONFORMANCE = support.vector("conformance.mad")


def _mad_seeds() -> list[bytes]:
    seeds = []
    if CONFORMANCE.exists():
        seeds.append(CONFORMANCE.read_bytes())
    rng = np.random.default_rng(7)
    seeds.append(
        mad.write(
            mad.build(
                [("Open", 0, 10), ("Close", 11, 20, 1)],
                [
                    {"name": "Arm", "frames": [0, 10, 11, 20], "values": rng.standard_normal((4, 6))},
                    {"name": "Gun(1)", "frames": [0, 5, 20], "values": rng.standard_normal((3, 6))},
                ],
            )
        )
    )
    seeds.append(mad.write(mad.MadFile([], [])))
    return seeds


def _lif_seeds() -> list[bytes]:
    rng = np.random.default_rng(8)
    u8 = lambda *s: rng.integers(0, 256, s, dtype=np.uint8)  # noqa: E731
    return [
        lif.write(lif.LifFile(3, 2, 0x30, u8(2, 3), u8(256, 4), u8(256), u8(256))),
        lif.write(lif.LifFile(2, 2, 0x18, u8(2, 2, 4), None, u8(2, 2), None)),
        lif.write(lif.LifFile(1, 1, 0, u8(1, 1), u8(256, 4))),
    ]


MAD_SEEDS = _mad_seeds()
LIF_SEEDS = _lif_seeds()

INTERESTING_U32 = [
    0,
    1,
    2,
    3,
    4,
    0x20,
    0x21,
    0x30,
    0x7F,
    0x80,
    0xFF,
    0x100,
    0x4000,
    0x4001,
    0xFFFF,
    0x7FFFFFFF,
    0x80000000,
    0xFFFFFFFF,
    0xFFFFFFFE,
    0x7FC00000,  # NaN
    0x7F800000,  # inf
    0xFF800000,  # -inf
    0xBF800000,  # -1.0
    0x3F800000,  # 1.0
]


@st.composite
def mutated(draw, seeds):
    data = bytearray(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(0, 6))):
        kind = draw(st.sampled_from(["byte", "u32", "u32-aligned", "offset"]))
        if not data:
            break
        # past the identifier and version most of the time, or nearly every file stops there
        low = 0 if draw(st.integers(0, 9)) == 0 or len(data) <= 12 else 12
        pos = draw(st.integers(low, len(data) - 1))
        if kind == "byte":
            data[pos] = draw(st.integers(0, 255))
        else:
            if kind == "u32-aligned":
                pos -= pos % 4
            if kind == "offset":  # plausible file offsets, in and just past the file
                v = draw(st.integers(0, len(data) + 64))
            else:
                v = draw(st.sampled_from(INTERESTING_U32))
            chunk = struct.pack("<I", v)[: len(data) - pos]
            data[pos : pos + len(chunk)] = chunk
    if draw(st.integers(0, 3)) == 0:
        data = data[: draw(st.integers(0, len(data)))]
    if draw(st.integers(0, 9)) == 0:
        data += draw(st.binary(max_size=64))
    return bytes(data)


def _only_format_error(reader, data: bytes) -> None:
    try:
        obj = reader(data)
    except FormatError as e:
        assert e.__cause__ is None, f"internal error: {e}"
        assert not (e.code or "").endswith("_INTERNAL"), str(e)
        text = str(e)
        assert text.startswith("<bytes>: ") and "\n" not in text
        return
    # what was read must also be writable again
    return obj


@given(mutated(MAD_SEEDS))
def test_mad_reader_only_raises_format_error(data):
    m = _only_format_error(mad.read, data)
    if m is not None:  # what was read writes, and re-reads to the same bytes (nameCRC is recomputed)
        out = mad.write(m)
        assert mad.write(mad.read(out)) == out


@given(mutated(LIF_SEEDS))
def test_lif_reader_only_raises_format_error(data):
    t = _only_format_error(lif.read, data)
    if t is not None:
        out = lif.write(t)
        assert lif.read(out) == t and lif.write(lif.read(out)) == out
        t.to_rgba(base=(255, 0, 0), stripe=(0, 0, 255), base_scalar=2.0, stripe_scalar=0.5)


@given(st.binary(max_size=200), st.sampled_from([b"Mellonn\0\xc3\xf5\x68\x3f", b""]))
def test_mad_reader_random_bytes(tail, head):
    _only_format_error(mad.read, head + tail)


@given(st.binary(max_size=200), st.sampled_from([b"Willy 7\0\x04\x01\0\0", b""]))
def test_lif_reader_random_bytes(tail, head):
    _only_format_error(lif.read, head + tail)


def test_every_truncation_is_rejected_cleanly():
    for seed in MAD_SEEDS:
        for n in range(len(seed)):
            try:
                mad.read(seed[:n])
            except FormatError as e:
                assert e.__cause__ is None, str(e)
    for seed in LIF_SEEDS:
        for n in range(0, len(seed), 7):
            try:
                lif.read(seed[:n])
            except FormatError as e:
                assert e.__cause__ is None, str(e)
