"""The two LZSS kernels (BIG.md §6): the compiled one (madview/formats/_lzss_c.pyx) and the numpy path
give the same bytes and the same errors, on the shared vectors, on random and pathological streams,
and on cut, overlong and garbage ones. The compiled kernel must be built and in use in this checkout.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview.errors import FormatError
from madview.formats import big, lzss
from tests import support
from tests.big import bigwriter

PYX = Path(lzss.__file__).with_name("_lzss_c.pyx")
HOW_TO_BUILD = (
    "the compiled LZSS kernel (madview/formats/_lzss_c.pyx) is not built or is older than its source: "
    "'.venv/bin/pip install -e .' builds it (needs a C compiler; Cython>=3 comes from [build-system]), or "
    "in this checkout: '.venv/bin/pip install \"Cython>=3\" && .venv/bin/python setup.py inplace'"
)

KERNELS = {"cython": lzss._decode_compiled, "numpy": lzss._decode_numpy}


def outcome(fn, stream, expected, path="Homeworld.big:R1\\Foo.geo"):
    """The bytes, or the error as everything a user sees of it (type, file, offset, field, message)."""
    try:
        return ("ok", fn(stream, expected, path))
    except FormatError as e:
        return ("error", type(e).__name__, str(e), e.path, e.offset, e.field, e.message)


def same(stream, expected, path="Homeworld.big:R1\\Foo.geo"):
    """Both kernels' outcome, asserted equal; returns it."""
    a = outcome(lzss._decode_compiled, stream, expected, path)
    b = outcome(lzss._decode_numpy, stream, expected, path)
    assert a == b
    return a


# ----------------------------------------------------------------------------- built and chosen


def test_compiled_kernel_is_built_and_active(monkeypatch):
    monkeypatch.delenv("MADVIEW_LZSS", raising=False)
    monkeypatch.setattr(lzss, "_decoder", None)
    monkeypatch.setattr(lzss, "_kernel", None)
    try:
        from madview.formats import _lzss_c
    except ImportError as e:
        raise AssertionError(f"{HOW_TO_BUILD} ({e})") from e
    assert lzss.KERNEL == "cython", HOW_TO_BUILD
    assert lzss._decoder is lzss._decode_compiled
    so = Path(_lzss_c.__file__)
    assert so.parent == PYX.parent, f"{so} is not beside {PYX}: {HOW_TO_BUILD}"
    assert so.stat().st_mtime + 2 >= PYX.stat().st_mtime, HOW_TO_BUILD  # (build copies keep whole seconds)


def _kernel_in_subprocess(env_value: str | None) -> list[str]:
    env = dict(os.environ)
    env.pop("MADVIEW_LZSS", None)
    if env_value is not None:
        env["MADVIEW_LZSS"] = env_value
    code = (
        "import sys; from madview.formats import lzss; "
        "before = 'madview.formats._lzss_c' in sys.modules; "
        "out = lzss.decode(lzss.pack_tokens([97, (1, 17)]), 18); "
        "print(before, lzss.KERNEL, out == b'a' * 18, 'madview.formats._lzss_c' in sys.modules)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=support.ROOT, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def test_kernel_is_chosen_on_first_decode_and_numpy_can_be_forced():
    # importing lzss imports no extension (no start-up cost); the first decode picks the kernel
    assert _kernel_in_subprocess(None) == ["False", "cython", "True", "True"]
    assert _kernel_in_subprocess("numpy") == ["False", "numpy", "True", "False"]
    assert _kernel_in_subprocess("NumPy ") == ["False", "numpy", "True", "False"]


def test_decode_dispatches_to_the_chosen_kernel(monkeypatch):
    calls = []
    for name, fn in KERNELS.items():
        monkeypatch.setattr(lzss, "_decoder", lambda *a, fn=fn, name=name: calls.append(name) or fn(*a))
        assert lzss.decode(lzss.pack_tokens([1, 2, 3]), 3) == b"\1\2\3"
    assert calls == ["cython", "numpy"]


# ----------------------------------------------------------------------------- the same bytes


def test_shared_vectors_in_both_kernels():
    arc_path = support.VECTORS / "conformance.big"
    doc = json.loads((support.VECTORS / "conformance.big.json").read_text())
    raw = arc_path.read_bytes()
    arc = big.BigArchive(arc_path)
    compressed = 0
    for want in doc["entries"]:
        e = arc.find(want["name"])
        if not e.compressed:
            continue
        compressed += 1
        stream = raw[e.data_offset : e.data_offset + e.stored_size]
        for name, fn in KERNELS.items():
            out = fn(stream, e.real_size, want["name"])
            assert hashlib.sha256(out).hexdigest() == want["sha256"], name
            assert fn(stream, None, want["name"]) == out, name
    assert compressed >= 4


def test_spec_corner_cases_in_both_kernels():
    cases = [
        ([], b""),
        ([ord("a"), (1, 17)], b"a" * 18),  # first write position is 1: an overlapping run
        ([ord("a"), ord("b"), ord("c"), (1, 10)], b"abcabcabcabca"),
        ([ord("x"), (100, 5), ord("y")], b"x\0\0\0\0\0y"),  # unwritten slots read 0
        ([ord("q"), ord("r"), (3, 4)], b"qr\0\0\0\0"),  # P == cur: read before written
    ]
    for tokens, want in cases:
        stream = lzss.pack_tokens(tokens)
        assert same(stream, len(want)) == ("ok", want)
        assert same(stream + b"\xff\xff", len(want)) == ("ok", want)  # bytes after the marker: ignored


def test_large_streams_in_both_kernels(monkeypatch):
    rng = np.random.default_rng(8)
    data = (
        bytes(rng.integers(0, 30, 200_000, dtype="u1"))
        + bytes(70_000)
        + rng.bytes(40_000)
        + b"Gun0 TRUE, 12\r\n" * 3000
    )
    stream = lzss.encode(data)
    assert same(stream, len(data)) == ("ok", data)
    monkeypatch.setattr(lzss, "_SEG", 1000)  # the numpy path across many segments
    assert same(stream, len(data)) == ("ok", data)
    assert same(stream, None) == ("ok", data)


def test_matches_near_the_output_end_and_the_start():
    # the compiled kernel copies 8 bytes at a time when the match is far enough back and 24 bytes
    # fit before the end; every distance 1..24 and every length, at the very end of the output
    for d in range(1, 25):
        for ln in (2, 7, 8, 9, 16, 17):
            lits = list(range(1, 41))
            cur = len(lits) + 1
            stream = lzss.pack_tokens(lits + [((cur - d) % 4096, ln)])
            ref, _ = bigwriter.ref_decode(stream)
            assert same(stream, len(ref)) == ("ok", ref)
            stream = lzss.pack_tokens(lits + [((cur - d) % 4096, ln)] + [7] * 30)
            ref, _ = bigwriter.ref_decode(stream)
            assert same(stream, len(ref)) == ("ok", ref)


def tokens_strategy(max_size=400):
    literal = st.integers(0, 255)
    match = st.tuples(st.integers(1, 4095), st.integers(2, 17))
    near = st.tuples(st.integers(1, 30), st.integers(2, 17))  # into the first, unwritten-or-not slots
    return st.lists(st.one_of(literal, literal, match, near), max_size=max_size)


@given(tokens_strategy())
def test_random_token_streams_give_the_same_bytes(tokens):
    stream = lzss.pack_tokens(tokens)
    ref, used = bigwriter.ref_decode(stream)
    assert used == len(stream)
    assert same(stream, len(ref)) == ("ok", ref)
    assert same(stream, None) == ("ok", ref)


@given(st.binary(min_size=1, max_size=3000).map(lambda b: b * 3))
def test_encoded_data_gives_the_same_bytes(data):
    stream = lzss.encode(data)
    assert same(stream, len(data)) == ("ok", data)


# ----------------------------------------------------------------------------- the same errors


def test_every_cut_gives_the_same_error():
    for tokens in ([ord(c) for c in "hello world"], [ord("a"), (1, 17), ord("b"), (2, 9), (5, 3)] * 5):
        full = lzss.pack_tokens(tokens)
        ref, _ = bigwriter.ref_decode(full)
        for cut in range(0, len(full)):
            for expected in (len(ref), None, 0, 5, len(ref) + 1):
                got = same(full[:cut], expected, "a.big:x")
                assert got[0] == "error"


def test_overlong_and_short_give_the_same_error():
    stream = lzss.pack_tokens([ord("a"), (1, 17), (1, 17), ord("z")])
    for expected in range(0, 40):
        got = same(stream, expected)
        if expected != 36:
            assert got[0] == "error"
            assert ("expands past realLength" in got[2]) == (expected < 36)
            assert ("ends after 36 bytes" in got[2]) == (expected > 36)
    assert same(stream, 0xFFFFFFFF)[2].endswith("ends after 36 bytes, realLength is 4294967295")


def test_expansion_before_a_cut_is_reported_first(monkeypatch):
    # stream order: the token that passes realLength comes before the cut end marker
    stream = lzss.pack_tokens([ord("a")] + [(1, 17)] * 400)[:-2]
    for seg in (1 << 20, 97):  # the numpy path with one segment, and with many
        monkeypatch.setattr(lzss, "_SEG", seg)
        got = same(stream, 100)
        assert "expands past realLength 100 (token 6 would end at byte 103)" in got[2]
        got = same(stream, 10**6)
        assert got[2].endswith("ends before its end marker") and got[4] == len(stream)


def test_empty_and_garbage_give_the_same_error():
    assert same(b"", 0)[2].endswith("is empty: no end marker")
    assert same(b"", None)[4] == 0
    rng = np.random.default_rng(3)
    for _ in range(300):
        stream = rng.bytes(int(rng.integers(1, 200)))
        for expected in (None, 0, int(rng.integers(0, 2000)), 8 * len(stream) + 8):
            same(stream, expected)


@given(st.binary(min_size=1, max_size=600), st.integers(0, 5000) | st.none())
def test_random_bytes_give_the_same_outcome(stream, expected):
    got = same(stream, expected)
    try:
        ref, _ = bigwriter.ref_decode(stream, limit=10 * len(stream) + 100)
    except ValueError:
        ref = None
    if got[0] == "ok":
        assert got[1] == ref and (expected is None or len(ref) == expected)


@given(tokens_strategy(200), st.integers(0, 40), st.integers(-30, 30))
def test_cut_and_misstated_streams_give_the_same_outcome(tokens, cut, delta):
    stream = lzss.pack_tokens(tokens)
    ref, _ = bigwriter.ref_decode(stream)
    same(stream[: max(0, len(stream) - cut)], max(0, len(ref) + delta))


# ----------------------------------------------------------------------------- memory


def test_compiled_kernel_allocates_only_the_checked_output():
    stream = lzss.pack_tokens([ord("a"), (1, 17)] * 50)
    big_stream = lzss.pack_tokens([ord("a")] + [(1, 17)] * 30000)
    tracemalloc.start()
    try:
        with pytest.raises(FormatError, match="expands past realLength 4294967295|ends after"):
            lzss._decode_compiled(stream, 0xFFFFFFFF)  # a hostile realLength: not allocated
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        with pytest.raises(FormatError, match="expands past realLength 1000"):
            lzss._decode_compiled(big_stream, 1000)
        _, peak2 = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        out = lzss._decode_compiled(big_stream, 1 + 17 * 30000)
        _, peak3 = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 20_000
    assert peak2 < 2 * len(big_stream) + 20_000
    assert out == b"a" * len(out) and peak3 < len(out) + 2 * len(big_stream) + 20_000
