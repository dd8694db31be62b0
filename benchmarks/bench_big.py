"""Benchmark the .big reader: open a 13,887-entry archive, look names up, expand 1 MB of LZSS,
and load a ship (and its files) through a SearchPath from an archive vs from loose files.

    .venv/bin/python benchmarks/bench_big.py [--quick]

Prints figures; asserts nothing about time. Every timing is the best of several runs unless
it says "first".
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # the repo's madview and its tools/ package (the demo fleet)
    sys.path.insert(0, str(REPO))

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _report  # noqa: E402  (BENCH lines for benchmarks/perf_table.py)

from madview import datasource as ds  # noqa: E402
from madview.formats import big, lzss  # noqa: E402

ENTRIES = 13887
LOOKUPS = 1000


def best(fn, repeat=5):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def ms(s: float) -> str:
    return f"{s * 1000:8.2f} ms"


# ----------------------------------------------------------------------------- data


def synthetic_names(n: int, seed: int = 1) -> list[str]:
    rng = random.Random(seed)
    kinds = ["Rl0\\LOD0\\{s}.geo", "Rl0\\LOD1\\{s}.geo", "Rl0\\LOD0\\HULL.lif", "Rl0\\LOD0\\{s}_Glow.lif"]
    names = []
    i = 0
    while len(names) < n:
        race = rng.choice(["R1", "R2", "P1", "P2", "P3", "Traders"])
        ship = f"Ship{i:05d}"
        names += [f"{race}\\{ship}.shp", f"{race}\\{ship}.lod", f"{race}\\{ship}.mad"]
        names += [f"{race}\\{ship}\\" + k.format(s=ship) for k in kinds]
        names.append(f"Resources\\Sounds\\{ship}\\Fire{i % 7}.wav")
        i += 1
    return names[:n]


def realistic_megabyte(n: int = 1 << 20, seed: int = 7) -> bytes:
    """~1 MB mixing what archives hold: ship-script text, mesh-like records, a paletted image."""
    rng = np.random.default_rng(seed)
    keys = [
        "maxvelocity",
        "maxrot",
        "thruststrength",
        "mass",
        "sensorsRange",
        "GunPosition",
        "Gun0",
        "LODFile",
    ]
    lines = []
    size = 0
    while size < n // 4:
        k = keys[rng.integers(len(keys))]
        line = (
            f"{k:<24}{rng.integers(0, 5000) / 10:.1f}\r\n"
            if rng.random() < 0.7
            else f"{k}[{rng.integers(0, 4)}] TRUE, {rng.integers(0, 99)}\r\n"
        )
        lines.append(line)
        size += len(line)
    text = "".join(lines).encode()[: n // 4]
    nv = n // 4 // 16
    t = np.linspace(0, 6.28, nv)
    verts = np.zeros(nv, [("pos", "<f4", (3,)), ("normal", "<i4")])
    verts["pos"] = np.round(np.stack([np.cos(t) * 50, np.sin(t * 3) * 20, np.round(t * 10) / 10], 1), 1)
    verts["normal"] = np.arange(nv) // 3
    npoly = n // 4 // 40
    poly = np.zeros(
        npoly,
        [
            ("fn", "<i4"),
            ("v", "<u2", (3,)),
            ("m", "<u2"),
            ("uv", "<f4", (3, 2)),
            ("f", "<u2"),
            ("r", "u1", (2,)),
        ],
    )
    poly["fn"] = np.arange(npoly)
    poly["v"] = np.arange(npoly * 3).reshape(-1, 3) % nv
    poly["m"] = rng.integers(0, 4, npoly)
    poly["uv"] = np.round(rng.random((npoly, 3, 2)), 2)
    poly["f"] = 2
    parts = [text, verts.tobytes(), poly.tobytes()]
    h = 512
    w = (n - sum(map(len, parts))) // h
    yy, xx = np.mgrid[0:h, 0:w]
    img = ((xx // 8 + yy // 16) % 64 + (rng.random((h, w)) < 0.1) * rng.integers(0, 4, (h, w))).astype(
        np.uint8
    )
    img[100:200, 50:300] = 7
    parts.append(img.tobytes())
    return (b"".join(parts) + bytes(n))[:n]


def text_megabyte(n: int = 1 << 20, seed: int = 3) -> bytes:
    rng = random.Random(seed)
    words = [
        "".join(rng.choice("abcdefghijklmnopqrstuvwxyz") for _ in range(rng.randint(2, 9)))
        for _ in range(2000)
    ]
    out = []
    size = 0
    while size < n:
        w = rng.choice(words) + rng.choice([" ", " ", "\r\n", ", "])
        out.append(w)
        size += len(w)
    return "".join(out).encode()[:n]


# ----------------------------------------------------------------------------- benchmarks


def bench_open_and_lookup(tmp: Path) -> None:
    names = synthetic_names(ENTRIES)
    rng = random.Random(5)
    files = [
        big.BigFile(n, bytes(rng.randrange(256) for _ in range(rng.randrange(8, 64))), compress=False)
        for n in names
    ]
    t = time.perf_counter()
    path = tmp / "Synthetic.big"
    path.write_bytes(big.write_archive(files, timestamp=0))
    build = time.perf_counter() - t
    size = path.stat().st_size
    print(f"archive: {ENTRIES} entries, {size / 1e6:.1f} MB (written in {build:.2f} s, not timed below)")
    t = time.perf_counter()
    arc = big.BigArchive(path)
    first = time.perf_counter() - t
    t_open, arc = best(lambda: big.BigArchive(path))
    print(f"  open (header + TOC + {ENTRIES} names), first: {ms(first)}")
    print(f"  open, best of 5:                      {ms(t_open)}   ({arc.layout}, crc {arc.crc_variant})")
    _report.bench(
        f"open a {ENTRIES:,}-entry .big",
        ms(t_open).strip(),
        "",
        "",
        "well under a second",
        t_open < 0.5,
        group="archives",
    )
    wanted = rng.sample(names, LOOKUPS)
    spelled = [
        n.upper() if i % 3 == 0 else n.lower().replace("\\", "/") if i % 3 == 1 else n
        for i, n in enumerate(wanted)
    ]
    t_find, hits = best(lambda: [arc.find(n) for n in spelled])
    assert all(h is not None for h in hits)
    t_crc, hits = best(lambda: [arc.find_crc(n) for n in spelled])
    assert all(h is not None for h in hits)
    t_read, _ = best(lambda: [arc.read(h) for h in hits], repeat=3)
    print(
        f"  {LOOKUPS} lookups by name (any case/slash): {ms(t_find)}   ({t_find / LOOKUPS * 1e6:.2f} us each)"
    )
    print(
        f"  {LOOKUPS} lookups the game's way (CRCs):     {ms(t_crc)}   ({t_crc / LOOKUPS * 1e6:.2f} us each)"
    )
    print(f"  {LOOKUPS} entries read (stored, 8-64 B):    {ms(t_read)}")
    src = ds.BigSource(arc)
    t_src, _ = best(lambda: [src.find(n) for n in spelled])
    print(f"  {LOOKUPS} BigSource.find:                   {ms(t_src)}")


C_SOURCE = r"""
#include <stddef.h>
/* Plain LZSS decoder (BIG.md section 6): MSB-first bits, 4096-byte ring starting at 1,
   1 = literal (8 bits), 0 = 12-bit ring index P (0 ends) + 4-bit length L (L + 2 bytes).
   Returns the bytes written, or -1 (input ended) / -2 (output would pass cap). */
long lzss_decode(const unsigned char *in, long n, unsigned char *out, long cap) {
    unsigned char ring[4096] = {0};
    unsigned int cur = 1;
    long pos = 0, o = 0;
    unsigned long long acc = 0; int have = 0;
#define NEED(k) while (have < (k)) { acc = (acc << 8) | (pos < n ? in[pos] : 0); if (pos++ > n + 4) return -1; have += 8; }
#define TAKE(k) ((unsigned int)((acc >> (have -= (k))) & ((1u << (k)) - 1)))
    for (;;) {
        NEED(17);
        if (TAKE(1)) {
            unsigned char b = (unsigned char)TAKE(8);
            if (o >= cap) return -2;
            out[o++] = b; ring[cur] = b; cur = (cur + 1) & 4095;
        } else {
            unsigned int p = TAKE(12);
            if (p == 0) break;
            unsigned int len = TAKE(4) + 2;
            if (o + (long)len > cap) return -2;
            for (unsigned int k = 0; k < len; k++) {
                unsigned char b = ring[(p + k) & 4095];
                out[o++] = b; ring[cur] = b; cur = (cur + 1) & 4095;
            }
        }
    }
    return o;
}
"""


def c_decoder(tmp: Path):
    """A plain C decoder of the same stream (gcc -O2, built now), called through ctypes and ending,
    like :func:`lzss.decode`, in a Python ``bytes`` of the output; None without gcc."""
    import ctypes
    import shutil
    import subprocess

    if shutil.which("gcc") is None:
        return None
    src, lib = tmp / "lzss_c.c", tmp / "lzss_c.so"
    src.write_text(C_SOURCE)
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    so = ctypes.CDLL(str(lib))
    so.lzss_decode.restype = ctypes.c_long
    so.lzss_decode.argtypes = [ctypes.c_char_p, ctypes.c_long, ctypes.c_void_p, ctypes.c_long]

    def decode(stream: bytes, real: int) -> bytes:
        buf = ctypes.create_string_buffer(real)
        n = so.lzss_decode(stream, len(stream), buf, real)
        if n != real:
            raise ValueError(f"C decoder: {n}")
        return ctypes.string_at(buf, n)

    return decode


def bench_lzss(tmp: Path | None = None) -> None:
    sets = [
        ("realistic mix (text, mesh records, image)", realistic_megabyte()),
        ("word text", text_megabyte()),
        ("zeros", bytes(1 << 20)),
        ("random (all literals)", np.random.default_rng(9).bytes(1 << 20)),
    ]
    cdec = c_decoder(tmp) if tmp is not None else None
    print("LZSS, 1 MiB entries (encoder: madview's greedy matcher, not timed; best of 9, runs interleaved):")
    if cdec is None:
        print("  (no gcc: the C anchor is left out)")
    for label, data in sets:
        stream = lzss.encode(data)
        assert lzss.decode(stream, len(data)) == data
        t_k = t_c = float("inf")
        if cdec is not None:
            assert cdec(stream, len(data)) == data
        for _ in range(9):  # interleaved so both see the same machine load
            t_k = min(t_k, best(lambda s=stream, d=data: lzss.decode(s, len(d)), repeat=1)[0])
            if cdec is not None:
                t_c = min(t_c, best(lambda s=stream, d=data: cdec(s, len(d)), repeat=1)[0])
        print(f"  {label:<44} stored {len(stream) / len(data) * 100:5.1f} %")
        line = f"    expand {ms(t_k)}  {len(data) / t_k / 1e6:7.1f} MB/s"
        if cdec is not None:
            line += f"   C {ms(t_c).strip()}: {t_k / t_c:5.1f}x the C decoder"
        print(line)
        _report.bench(
            f"LZSS expand 1 MiB, {label}",
            f"{ms(t_k).strip()} ({len(data) / t_k / 1e6:.0f} MB/s)",
            f"plain C decoder: {ms(t_c).strip()}" if cdec is not None else "",
            f"{t_k / t_c:.1f}x the C decoder's time" if cdec is not None else "",
            "",
            None,
            group="archives",
        )


def bench_ship(tmp: Path) -> None:
    try:
        from madview import ship
        from tools import demo_fleet as demo
    except Exception as e:  # the ship loader or the demo fleet missing: files only
        print(f"ship loading skipped ({type(e).__name__}: {e})")
        demo = ship = None
    if demo is not None:
        files = {k.replace("/", "\\"): v for k, v in demo.ship_files(demo.build_kestrel()).items()}
    else:
        files = {f"R1\\Foo\\Rl0\\LOD{i}\\Foo.geo": realistic_megabyte(200_000, i) for i in range(3)}
    arc_path = tmp / "Fleet.big"
    t = time.perf_counter()
    arc_path.write_bytes(big.write_archive([big.BigFile(k, v) for k, v in files.items()]))
    print(
        f"ship files: {len(files)}, {sum(map(len, files.values())) / 1e3:.0f} kB loose, "
        f"{arc_path.stat().st_size / 1e3:.0f} kB as .big (compressed in {time.perf_counter() - t:.1f} s)"
    )
    loose = tmp / "loose"
    for k, v in files.items():
        p = loose.joinpath(*k.split("\\"))
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(v)
    rels = list(files)

    def read_all(make):
        sp = ds.SearchPath([make()])
        return sum(len(sp.require(r, "file").read_bytes()) for r in rels)

    t_big, n1 = best(lambda: read_all(lambda: ds.BigSource(arc_path)))
    t_loose, n2 = best(lambda: read_all(lambda: ds.FolderSource(loose)))
    assert n1 == n2
    print(f"  read every file via SearchPath, BigSource (open + expand): {ms(t_big)}")
    print(f"  read every file via SearchPath, FolderSource:              {ms(t_loose)}")
    if ship is not None:
        shp = next(r for r in rels if r.lower().endswith(".shp"))
        t_sb, s1 = best(lambda: ship.load_ship(f"{arc_path}:{shp}"), repeat=3)
        t_sl, s2 = best(lambda: ship.load_ship(str(loose.joinpath(*shp.split("\\")))), repeat=3)
        assert s1.objects == s2.objects
        print(f"  load_ship {shp} from the archive: {ms(t_sb)}")
        print(f"  load_ship {shp} from loose files: {ms(t_sl)}")
        _report.bench(
            "load_ship Kestrel from a .big",
            ms(t_sb).strip(),
            f"from loose files: {ms(t_sl).strip()}",
            f"{t_sb / t_sl:.1f}x the loose time",
            "",
            None,
            group="archives",
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the LZSS data sets (slow to encode)")
    args = ap.parse_args(argv)
    print(
        f"bench_big: Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
        f"{os.cpu_count()} CPUs"
    )
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        bench_open_and_lookup(tmp)
        if not args.quick:
            bench_lzss(tmp)
        bench_ship(tmp)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
