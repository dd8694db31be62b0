"""LZSS (BIG.md §6): the decoder against a bit-by-bit reference, the encoder, hostile streams."""

from __future__ import annotations

import os
import tracemalloc

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview.errors import FormatError  # noqa: E402
from madview.formats import lzss  # noqa: E402
from tests.big import bigwriter  # noqa: E402


def tokens_strategy():
    literal = st.integers(0, 255)
    match = st.tuples(st.integers(1, 4095), st.integers(2, 17))
    return st.lists(st.one_of(literal, literal, match), max_size=400)


# ----------------------------------------------------------------------------- spec details


def test_empty_stream_is_just_the_marker():
    stream = lzss.pack_tokens([])
    assert stream == b"\0\0"  # 13 zero bits + 3 bits of padding
    assert lzss.decode(stream, 0) == b""
    assert bigwriter.ref_decode(stream) == (b"", 2)


def test_first_write_position_is_1():
    # output byte 0 sits in ring slot 1: P=1 copies it, byte by byte (an overlapping run)
    stream = lzss.pack_tokens([ord("a"), (1, 17)])
    assert lzss.decode(stream, 18) == b"a" * 18


def test_overlapping_copy_repeats_fresh_bytes():
    stream = lzss.pack_tokens([ord("a"), ord("b"), ord("c"), (1, 10)])
    assert lzss.decode(stream, 13) == b"abcabcabcabca"


def test_unwritten_window_reads_zero():
    # slot 100 is never written before the copy: the initial fill (zeros) comes out
    stream = lzss.pack_tokens([ord("x"), (100, 5), ord("y")])
    assert lzss.decode(stream, 7) == b"x\0\0\0\0\0y"


def test_copy_reading_its_own_slot_first():
    # P == cur: the slot is read before it is written (distance 4096 from a byte never written)
    stream = lzss.pack_tokens([ord("q"), ord("r"), (3, 4)])
    assert lzss.decode(stream, 6) == bigwriter.ref_decode(stream)[0] == b"qr\0\0\0\0"


def test_ring_wraps():
    data = bytes((i * 7 + i // 300) & 0xFF for i in range(20000)) + b"tail" * 2000
    stream = lzss.encode(data)
    assert lzss.decode(stream, len(data)) == data
    assert bigwriter.ref_decode(stream) == (data, len(stream))


def test_msb_first_bit_order():
    # flag 1 then 'A' (0x41) MSB first: 1 0100 0001, then 13 zero bits
    assert lzss.pack_tokens([0x41]) == bytes([0b10100000, 0b10000000, 0b00000000])
    assert lzss.decode(bytes([0b10100000, 0b10000000, 0]), 1) == b"A"


def test_trailing_bytes_after_marker_are_ignored():
    stream = lzss.pack_tokens([1, 2, 3]) + b"\xff\xff"
    assert lzss.decode(stream, 3) == b"\1\2\3"


# ----------------------------------------------------------------------------- refusals


def test_refuses_stream_without_end_marker():
    full = lzss.pack_tokens(list(b"hello world"))
    for cut in range(1, len(full) - 1):
        with pytest.raises(FormatError, match="ends before its end marker"):
            lzss.decode(full[:cut], 11, path="a.big:x")


def test_refuses_empty_stream():
    with pytest.raises(FormatError, match="no end marker"):
        lzss.decode(b"", 0)


def test_refuses_expanding_past_real_length():
    stream = lzss.pack_tokens([ord("a"), (1, 17), (1, 17)])
    with pytest.raises(FormatError, match="expands past realLength 20") as ei:
        lzss.decode(stream, 20, path="Homeworld.big:R1\\Foo.geo")
    assert "Homeworld.big:R1\\Foo.geo" in str(ei.value)


def test_refuses_short_output():
    stream = lzss.pack_tokens(list(b"abc"))
    with pytest.raises(FormatError, match="ends after 3 bytes, realLength is 4"):
        lzss.decode(stream, 4)


def test_hostile_real_length_is_not_allocated():
    # a claimed realLength of 4 GiB with a tiny stream: refused, and memory stays tiny
    stream = lzss.pack_tokens([ord("a"), (1, 17)] * 50)
    tracemalloc.start()
    try:
        with pytest.raises(FormatError):
            lzss.decode(stream, 0xFFFFFFFF)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2_000_000


def test_expansion_refused_before_the_output_exists():
    # 64 KiB of maximal matches would expand to ~520 KiB: refused without building it
    stream = lzss.pack_tokens([ord("a")] + [(1, 17)] * 30000)
    tracemalloc.start()
    try:
        with pytest.raises(FormatError, match="expands past"):
            lzss.decode(stream, 1000)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 * len(stream) + 1_000_000


# ----------------------------------------------------------------------------- encoder


def test_encoder_never_codes_position_zero():
    data = bytes(4094) + b"\x01\x02\x03" + bytes(4100) + b"\x01\x02\x03" * 10
    stream = lzss.encode(data)
    assert lzss.decode(stream, len(data)) == data
    assert bigwriter.ref_decode(stream)[0] == data


def test_naive_compressor_of_the_tests_decodes():
    data = b"R1\\Defender\\Rl0\\LOD0\\Defender.geo " * 20 + bytes(range(200))
    stream = bigwriter.naive_compress(data)
    assert lzss.decode(stream, len(data)) == data


@given(
    st.one_of(
        st.binary(max_size=3000),
        st.lists(st.sampled_from([b"ab", b"abc", b"\0", b"Shell", b"xyz1"])).map(b"".join),
    )
)
def test_roundtrip_random_data(data):
    stream = lzss.encode(data)
    assert lzss.decode(stream, len(data)) == data
    out, used = bigwriter.ref_decode(stream)
    assert out == data and used == len(stream)


@given(tokens_strategy())
def test_random_token_streams_match_the_reference(tokens):
    stream = lzss.pack_tokens(tokens)
    ref, used = bigwriter.ref_decode(stream)
    assert used == len(stream)
    assert lzss.decode(stream, len(ref)) == ref


@given(st.binary(max_size=600), st.integers(0, 5000))
def test_random_bytes_decode_or_raise_format_error(stream, expected):
    try:
        ref, _ = bigwriter.ref_decode(stream, limit=10 * len(stream) + 100)
    except ValueError:
        ref = None
    try:
        out = lzss.decode(stream, expected)
    except FormatError:
        assert ref is None or len(ref) != expected
    else:
        assert out == ref and len(out) == expected


def test_large_entry_roundtrip():
    rng = __import__("numpy").random.default_rng(5)
    data = (bytes(rng.integers(0, 40, 300_000, dtype="u1")) + bytes(100_000) + os.urandom(50_000)) * 2
    stream = lzss.encode(data)
    assert lzss.decode(stream, len(data)) == data


# ----------------------------------------------------------------------------- fast paths
# The decoder reads 8-token cycles across byte boundaries, takes literal runs 8 columns at a
# time, and resolves match bytes either sparsely (few matches) or densely; each is checked
# against the bit-by-bit reference here.


def both_expanders(stream: bytes) -> list[bytes]:
    """The output of the sparse and of the dense resolver for the same parsed stream."""
    lits, mt, w, ntok = lzss._parse(stream, None)
    if len(mt) == 0:
        return [lits.tobytes()]
    lm = (w & 0xF) + lzss.MIN_MATCH
    total = len(lits) + int(lm.sum())
    return [lzss._expand_sparse(lits, mt, w, lm, total), lzss._expand_dense(lits, mt, w, lm, total, ntok)]


@pytest.mark.parametrize("count", [0, 1, 7, 8, 9, 15, 16, 17, 63, 64, 65, 200])
@pytest.mark.parametrize("lead", [0, 1, 3, 7])
def test_literal_runs_across_byte_boundaries_and_into_the_marker(count, lead):
    # `lead` matches first shift the run's bit phase; the run ends right at the end marker
    rng = np.random.default_rng(count * 8 + lead)
    tokens = [int(rng.integers(256))] + [(1, 2)] * lead + [int(b) for b in rng.integers(0, 256, count)]
    stream = lzss.pack_tokens(tokens)
    ref, used = bigwriter.ref_decode(stream)
    assert used == len(stream)
    assert lzss.decode(stream, len(ref)) == ref
    assert all(out == ref for out in both_expanders(stream))
    with pytest.raises(FormatError, match="ends before its end marker"):  # the marker's last bits cut
        lzss.decode(stream[:-1], len(ref), path="a.big:x")


def test_marker_at_every_bit_phase():
    for k in range(24):
        stream = lzss.pack_tokens(list(range(k)))
        assert lzss.decode(stream, k) == bytes(range(k))
        assert len(stream) == (9 * k + 13 + 7) // 8


def test_long_literal_runs_cross_every_chunk():
    # more tokens than one field chunk (_CYC cycles) and more bytes than one table chunk
    rng = np.random.default_rng(11)
    tokens = [int(b) for b in rng.integers(0, 256, 8 * lzss._CYC + 1000)]
    for at in (100, 8 * lzss._CYC - 1, 8 * lzss._CYC, 8 * lzss._CYC + 500):
        tokens[at] = (int(rng.integers(1, 4096)), 5)
    stream = lzss.pack_tokens(tokens)
    assert len(stream) > lzss._CHUNK
    ref, used = bigwriter.ref_decode(stream)
    assert used == len(stream)
    assert lzss.decode(stream, len(ref)) == ref
    assert all(out == ref for out in both_expanders(stream))


def test_sparse_matches_reading_the_initial_window():
    # mostly literals (the sparse resolver), with matches into slots not yet written (zeros),
    # straddling the written/unwritten boundary, and overlapping their own output
    lit = list(b"0123456789abcdef" * 40)  # 640 literals fill slots 1..640
    tokens = lit + [(3000, 17), (630, 17), (641, 17), (5, 9)] + lit + [(1300, 2)] + lit
    stream = lzss.pack_tokens(tokens)
    ref, _ = bigwriter.ref_decode(stream)
    assert ref[640:657] == bytes(17)  # slot 3000: never written
    assert lzss.decode(stream, len(ref)) == ref
    assert all(out == ref for out in both_expanders(stream))


def test_overlapping_matches_in_both_resolvers():
    rng = np.random.default_rng(4)
    tokens = []
    for _ in range(300):
        tokens += [int(b) for b in rng.integers(0, 256, int(rng.integers(1, 40)))]
        cur = (sum(1 if isinstance(t, int) else t[1] for t in tokens) + 1) % 4096
        d = int(rng.integers(1, 9))  # copy d bytes back, longer than d: overlapping
        tokens.append(((cur - d) % 4096 or 1, int(rng.integers(d + 1, 18))))
    stream = lzss.pack_tokens(tokens)
    ref, _ = bigwriter.ref_decode(stream)
    outs = both_expanders(stream)
    assert len(outs) == 2 and all(out == ref for out in outs)
    assert lzss.decode(stream, len(ref)) == ref


@given(tokens_strategy(), st.integers(0, 7))
def test_random_token_streams_in_both_resolvers(tokens, lits_per_token):
    # thin the matches out with extra literals so both resolvers see realistic and sparse mixes
    spread = []
    for i, t in enumerate(tokens):
        spread.append(t)
        spread += [(i * 37 + k) & 0xFF for k in range(lits_per_token)]
    stream = lzss.pack_tokens(spread)
    ref, _ = bigwriter.ref_decode(stream)
    assert all(out == ref for out in both_expanders(stream))


def test_mixed_entry_matches_the_bit_by_bit_reference():
    rng = np.random.default_rng(2)
    data = bytes(rng.integers(0, 12, 60_000, dtype="u1")) + os.urandom(20_000) + bytes(30_000)
    stream = lzss.encode(data)
    ref, used = bigwriter.ref_decode(stream)
    assert ref == lzss.decode(stream, len(data)) == data
