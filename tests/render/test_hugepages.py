"""madview.hugepages: the C heap of a one-shot render gets transparent huge pages.

Each check runs in a fresh interpreter: the module changes the process's allocator for good."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from madview import hugepages

REPO = Path(__file__).resolve().parents[2]

# enable() twice, then: the heap's mappings (madvise splits the heap where the advice starts)
# with their flags (MADV_HUGEPAGE is "hg" in smaps' VmFlags), and where a 16 MiB block and a
# 16 MiB numpy array land
_PROBE = r"""
import ctypes, json, sys
from madview import hugepages
first = hugepages.enable(); second = hugepages.enable()
heap = []
cur = None
for line in open("/proc/self/smaps"):
    head = line.split()
    if len(head) >= 5 and "-" in head[0] and ":" not in head[0]:
        lo, hi = (int(x, 16) for x in head[0].split("-"))
        cur = {"lo": lo, "hi": hi, "name": head[5] if len(head) > 5 else ""}
    elif line.startswith("VmFlags:") and cur is not None and cur["name"] == "[heap]":
        cur["flags"] = line.split()[1:]
        heap.append(cur)
libc = ctypes.CDLL(None)
libc.malloc.restype = ctypes.c_void_p
libc.malloc.argtypes = [ctypes.c_size_t]
block = libc.malloc(16 << 20)
import numpy as np
arr = np.ones(4 << 20, np.float32)
import threading
got = []
t = threading.Thread(target=lambda: got.append(libc.malloc(1 << 20)))  # a thread's block
t.start(); t.join()
print(json.dumps({"first": first, "second": second, "heap": heap, "block": block,
                  "array": arr.__array_interface__["data"][0], "thread_block": got[0],
                  "mode": hugepages.thp_mode()}))
"""


def _probe(**env_extra) -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO), **env_extra)
    if "MADVIEW_HUGEPAGES" not in env_extra:
        env.pop("MADVIEW_HUGEPAGES", None)
    r = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def _in(maps: list[dict], address: int) -> bool:
    return any(m["lo"] <= address < m["hi"] for m in maps)


def _supported() -> bool:
    return (
        sys.platform.startswith("linux")
        and bool(os.confstr("CS_GNU_LIBC_VERSION"))
        and hugepages.thp_mode() in ("always", "madvise")
    )


def test_enable_marks_a_grown_heap_for_huge_pages():
    d = _probe()
    if not _supported():  # not this machine's case, but the answer must say why
        assert d["first"] == d["second"] == "unsupported"
        return
    assert d["first"] == "on" and d["second"] == "on"
    advised = [m for m in d["heap"] if "hg" in m["flags"]]
    assert advised, f"no [heap] mapping is marked for huge pages: {d['heap']}"
    assert sum(m["hi"] - m["lo"] for m in advised) >= hugepages.RESERVE // 2
    # blocks below the 32 MiB threshold come from the heap, not from an mmap of their own
    assert _in(d["heap"], d["block"]) and _in(d["heap"], d["array"])
    # and a thread's too: one arena (a thread's own would be fresh memory, given back when freed)
    assert _in(d["heap"], d["thread_block"])


def test_switched_off_by_the_environment():
    d = _probe(MADVIEW_HUGEPAGES="0")
    assert d["first"] == d["second"] == "off"
    assert not [m for m in d["heap"] if "hg" in m["flags"]]
    # glibc's own default: a 16 MiB block is an mmap of its own, outside the heap; a thread
    # allocates from an arena of its own
    assert not _in(d["heap"], d["block"])
    assert not _in(d["heap"], d["thread_block"])


@pytest.mark.parametrize(
    "text, mode",
    [
        ("always [madvise] never\n", "madvise"),
        ("[always] madvise never\n", "always"),
        ("always madvise [never]\n", "never"),
        ("garbage\n", None),
    ],
)
def test_thp_mode_reads_the_bracketed_choice(tmp_path, text, mode):
    f = tmp_path / "enabled"
    f.write_text(text)
    assert hugepages.thp_mode(str(f)) == mode


def test_thp_mode_of_a_missing_file_is_none(tmp_path):
    assert hugepages.thp_mode(str(tmp_path / "absent")) is None


def test_render_draws_the_same_pixels_either_way(tmp_path):
    """The allocator change is invisible in the image: the same PNG bytes with and without it."""
    ship = REPO / "assets" / "ships" / "R1" / "Kestrel.shp"
    out = {}
    for mode in ("0", "1"):
        png = tmp_path / f"k{mode}.png"
        env = dict(os.environ, PYTHONPATH=str(REPO), MADVIEW_HUGEPAGES=mode)
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "madview",
                "render",
                str(ship),
                "--anim",
                "Wings_Open",
                "--time",
                "0.75",
                "--size",
                "320x200",
                "-o",
                str(png),
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        assert r.returncode == 0, r.stderr
        out[mode] = png.read_bytes()
    assert out["0"] == out["1"]
