"""Peak memory on hostile inputs (issue 28 item 10): a command may use at most 64 MB plus 4 x its
largest input file for that input, whatever the input expands to.

Measured as the peak resident set of the command's own process: the kernel's high-water mark
``VmHWM`` in ``/proc/self/status``, which the child writes at exit. As docs/robustness.md states
the bound, a command's use for an input is its peak on it less its peak on a one-entry or
one-object input of the same kind (the interpreter, numpy and madview's modules: ~28 MB). The
measurement exists on Linux only: elsewhere these tests are skipped, and say so. The inputs are
made by the project's own writers (LZSS tokens, ``write_archive``, the GEO writer); none is
committed. A bound, not a timing: a loaded machine does not change it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from madview.formats import big as big_fmt
from madview.formats import geo as geo_fmt
from madview.formats import lzss

ROOT = Path(__file__).resolve().parents[2]
MB = 1 << 20
BASE_MB = 64  # the bound: 64 MB + 4 x the largest input

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/status").is_file(),
    reason="peak RSS is the kernel's VmHWM in /proc/self/status, which only Linux gives",
)

#: the command in a child that writes its own peak (VmHWM, kB) to a file at exit: the peak of the
#: process since its exec (wait4's ru_maxrss would also count the forked copy of this pytest process)
CHILD = """
import os, sys
from madview import cli
try:
    rc = cli.main(sys.argv[1:])
finally:
    with open(os.environ["MADVIEW_PEAK_FILE"], "w") as f:
        f.write(next(x for x in open("/proc/self/status") if x.startswith("VmHWM:")).split()[1])
sys.exit(rc)
"""


def peak_mb(*args, cwd) -> tuple[int, float, str, str]:
    """``madview ARGS`` in a child: (exit code, peak RSS in MiB, stdout, stderr)."""
    peak = Path(cwd) / "peak.txt"
    env = dict(os.environ, PYTHONPATH=str(ROOT), MADVIEW_PEAK_FILE=str(peak))
    p = subprocess.run(
        [sys.executable, "-c", CHILD, *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )
    return p.returncode, int(peak.read_text()) / 1024, p.stdout, p.stderr


def bound_mb(*inputs: Path) -> float:
    return BASE_MB + 4 * max(p.stat().st_size for p in inputs) / MB


def use_mb(args_for, hostile: Path, small: Path, cwd) -> tuple[float, str]:
    """What ``madview ARGS`` uses for ``hostile``: its peak less its peak on ``small`` (MiB), and
    its stdout."""
    rc, base, out, err = peak_mb(*args_for(small), cwd=cwd)
    assert rc in (0, 1), err
    rc, peak, out, err = peak_mb(*args_for(hostile), cwd=cwd)
    assert rc in (0, 1), err
    return peak - base, out


def expanding_stream(stream_bytes: int) -> tuple[bytes, int]:
    """An LZSS stream of ``stream_bytes`` that expands 8 x: 8 longest matches (17 bits each) are
    exactly 17 bytes and give 136 bytes of zeros (copies of ring slots never written)."""
    unit = lzss.pack_tokens([(1, 17)] * 8)[:17]
    k = stream_bytes // 17
    return unit * k + lzss.pack_tokens([]), 136 * k


def lzss_archive(path: Path, name: str, stream_bytes: int) -> int:
    """A .big with one LZSS entry ``name`` that expands 8 x; returns its realLength."""
    stream, real = expanding_stream(stream_bytes)
    arc = bytearray(big_fmt.write_archive([(name, b"z")], compress=False))
    toc = np.frombuffer(arc, big_fmt.CLASSIC_DTYPE, 1, big_fmt.HEADER_SIZE).copy()
    toc["stored"], toc["real"], toc["compression"] = len(stream), real, 1
    arc[big_fmt.HEADER_SIZE : big_fmt.HEADER_SIZE + toc.itemsize] = toc.tobytes()
    path.write_bytes(bytes(arc[:-1]) + stream)  # the placeholder's one data byte is last
    return real


def test_the_hostile_stream_expands_8x():
    stream, real = expanding_stream(17 * 1000)
    assert lzss.decode(stream, real) == bytes(real) and real == 8 * (len(stream) - 2)


def test_extract_writes_a_16_mib_stream_of_128_mib_in_pieces(tmp_path):
    arc = tmp_path / "z.big"
    real = lzss_archive(arc, "R1\\Zeros.bin", 16 * MB)
    small = tmp_path / "one.big"
    small.write_bytes(big_fmt.write_archive([("R1\\Zeros.bin", bytes(100))], compress=True))
    used, _out = use_mb(lambda a: ("extract", a, "-o", a.stem, "--force"), arc, small, tmp_path)
    got = tmp_path / "z" / "R1" / "Zeros.bin"
    assert got.stat().st_size == real > 127 * MB
    with got.open("rb") as f:
        assert f.read(MB) == bytes(MB) and (f.seek(real - MB), f.read())[1] == bytes(MB)
    assert used <= bound_mb(arc), f"extract used {used:.0f} MB, over {bound_mb(arc):.0f} MB"


def test_extract_leaves_no_partial_file_when_the_stream_breaks_late(tmp_path):
    arc = tmp_path / "z.big"
    real = lzss_archive(arc, "R1\\Zeros.bin", 4 * MB)
    data = bytearray(arc.read_bytes())
    toc = np.frombuffer(data, big_fmt.CLASSIC_DTYPE, 1, big_fmt.HEADER_SIZE).copy()
    toc["real"] = real + 1  # the stream stops one byte short, after all its pieces
    data[big_fmt.HEADER_SIZE : big_fmt.HEADER_SIZE + toc.itemsize] = toc.tobytes()
    arc.write_bytes(data)
    rc, _peak, out, err = peak_mb("extract", arc, "-o", "x", cwd=tmp_path)
    assert rc == 1 and f"realLength is {real + 1}" in err and err.count("\n") == 1
    assert not (tmp_path / "x" / "R1" / "Zeros.bin").exists()


def test_check_of_a_ship_script_that_expands_to_128_mib(tmp_path):
    arc = tmp_path / "z.big"
    lzss_archive(arc, "R1\\Zeros.shp", 16 * MB)
    small = tmp_path / "one.big"
    lzss_archive(small, "R1\\Zeros.shp", 17)
    used, out = use_mb(lambda a: ("check", a), arc, small, tmp_path)
    assert "realLength" in out and "over the 32 MiB madview expands of one entry at once" in out
    assert used <= bound_mb(arc), f"check used {used:.0f} MB, over {bound_mb(arc):.0f} MB"


def test_check_of_a_300000_entry_toc(tmp_path):
    arc = tmp_path / "toc.big"
    arc.write_bytes(
        big_fmt.write_archive([(f"R1\\F{i:06d}.txt", b"x") for i in range(300_000)], compress=False)
    )
    small = tmp_path / "one.big"
    small.write_bytes(big_fmt.write_archive([("R1\\F000000.txt", b"x")], compress=False))
    used, out = use_mb(lambda a: ("check", a), arc, small, tmp_path)
    assert "0 error(s), 0 warning(s)" in out
    assert used <= bound_mb(arc), f"check used {used:.0f} MB, over {bound_mb(arc):.0f} MB"


def _chain(n: int) -> bytes:
    """A mesh of ``n`` one-triangle objects, each the daughter of the one before."""
    verts = np.zeros(3, geo_fmt.VERTEX_DTYPE)
    verts["pos"] = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    normals = np.zeros(4, geo_fmt.NORMAL_DTYPE)
    normals["n"] = (0, 0, 1)
    polys = np.zeros(1, geo_fmt.POLYGON_DTYPE)
    polys["v"] = [(0, 1, 2)]
    m = np.eye(4, dtype=np.float32)
    m[0, 3] = 1
    objs = [
        geo_fmt.GeoObject(
            f"O{i}", verts, normals, 1, polys, m, parent=i - 1, child=i + 1 if i + 1 < n else -1
        )
        for i in range(n)
    ]
    return geo_fmt.write(geo_fmt.GeoFile(objs, []))


def test_pose_json_of_a_20000_deep_chain(tmp_path):
    chain, one = tmp_path / "Chain.geo", tmp_path / "One.geo"
    chain.write_bytes(_chain(20_000))
    one.write_bytes(_chain(1))
    used, out = use_mb(lambda a: ("pose", a, "--json"), chain, one, tmp_path)
    row = json.loads(out)
    assert len(row["objects"]) == 20_000 and row["objects"][-1]["world"][0][3] == 20_000
    assert used <= bound_mb(chain), f"pose --json used {used:.0f} MB, over {bound_mb(chain):.0f} MB"
