"""madview pack: folder -> classic RBF1.23 archive; ls/extract/readers round-trip it; BIG.md layout."""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path

import numpy as np

from madview.cli import main
from madview.formats import big
from madview.formats.bigpack import build, pack
from madview.qa.check import check_archive
from tests import support

VECTORS = support.VECTORS


def _tree(root: Path) -> dict[str, bytes]:
    rng = np.random.default_rng(7)
    files = {
        "R1/Kestrel.shp": b"LODFile Kestrel.lod\r\nBindAnimations TRUE\r\n" * 20,
        "R1/Kestrel.lod": b"type0 Mesh\r\n",
        "R1/Kestrel/Rl0/LOD0/HULL.lif": bytes(rng.integers(0, 4, 5000, dtype=np.uint8)),
        "R1/Kestrel/Rl0/LOD0/noise.bin": bytes(rng.integers(0, 256, 3000, dtype=np.uint8)),
        "Misc/Empty.txt": b"",
        "Misc/Shell.txt": b"Shell" * 100,
        "Misc/mixed.bin": b"abc" * 1000 + bytes(rng.integers(0, 256, 500, dtype=np.uint8)),
    }
    for rel, data in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
        os.utime(p, (1_700_000_000, 1_700_000_000 + len(rel)))
    return files


def test_pack_round_trips_through_ls_extract_and_reader(tmp_path, capsys):
    files = _tree(tmp_path / "data")
    out = tmp_path / "mod.big"
    assert main(["pack", str(tmp_path / "data"), "-o", str(out)]) == 0
    arc = big.BigArchive(out)
    assert arc.layout == "classic" and arc.sorted and arc.crc_variant == big.CRC_SHIPPED
    names = sorted(e.name for e in arc.entries)
    assert names == sorted(rel.replace("/", "\\") for rel in files)
    for rel, data in files.items():
        e = arc.find(rel)
        assert arc.read(e) == data
        assert e.timestamp == 1_700_000_000 + len(rel)  # the file's mtime
        # LZSS exactly where it makes the entry smaller
        assert e.compressed == (len(data) > 0 and e.stored_size < len(data))
    assert arc.find("R1/Kestrel/Rl0/LOD0/noise.bin").compressed is False
    assert arc.find("Misc/Shell.txt").compressed is True
    capsys.readouterr()
    assert main(["ls", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["count"] == len(files)
    assert main(["extract", str(out), "-o", str(tmp_path / "x")]) == 0
    for rel, data in files.items():
        p = tmp_path / "x" / rel
        assert p.read_bytes() == data, rel
    findings = check_archive(str(out))
    findings = getattr(findings, "findings", findings)
    assert not [f for f in findings if f.severity in ("error", "warning")], findings
    # refuse to overwrite; --force replaces
    before = out.read_bytes()
    assert main(["pack", str(tmp_path / "data"), "-o", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert out.read_bytes() == before
    assert main(["pack", str(tmp_path / "data"), "-o", str(out), "--force", "--compress", "none"]) == 0
    arc = big.BigArchive(out)
    assert not any(e.compressed for e in arc.entries)
    assert main(["pack", str(tmp_path / "data"), "-o", str(out), "--force", "--compress", "all"]) == 0
    arc = big.BigArchive(out)
    assert all(e.compressed == (e.real_size > 0) for e in arc.entries)
    for rel, data in files.items():
        assert arc.read(rel) == data


def test_layout_is_biggies(tmp_path):
    """Header, sorted TOC, blobs in name order right after the TOC, encrypted names, 0 byte, data."""
    files = _tree(tmp_path / "d")
    res = pack(tmp_path / "d", tmp_path / "a.big")
    raw = (tmp_path / "a.big").read_bytes()
    n = len(files)
    assert raw[:7] == b"RBF1.23" and struct.unpack_from("<ii", raw, 7) == (n, 1)
    toc = np.frombuffer(raw, big.CLASSIC_DTYPE, n, 15)
    pairs = list(zip(toc["crc1"].tolist(), toc["crc2"].tolist()))
    assert pairs == sorted(pairs)
    order = np.argsort(toc["offset"])
    assert int(toc["offset"][order[0]]) == 15 + 32 * n
    names = []
    for i in order:
        e = toc[i]
        off, nl = int(e["offset"]), int(e["name_length"])
        plain = big.decrypt_name(raw[off : off + nl])
        names.append(plain)
        assert raw[off + nl] == 0
        key = plain.lower()
        h = len(key) // 2
        assert (int(e["crc1"]), int(e["crc2"])) == (zlib.crc32(key[:h]), zlib.crc32(key[h : 2 * h]))
    assert names == sorted(names)  # byte order: 'Misc\\Shell.txt' < 'Misc\\mixed.bin'
    assert b"Misc\\Shell.txt" in names and all(b"/" not in nm for nm in names)
    assert res.size == len(raw)


def test_refusals(tmp_path, capsys):
    d = tmp_path / "d"
    (d / "R1").mkdir(parents=True)
    (d / "R1" / "a.shp").write_bytes(b"x")
    (d / "r1").mkdir()
    (d / "r1" / "A.SHP").write_bytes(b"y")
    assert main(["pack", str(d), "-o", str(tmp_path / "a.big")]) == 2
    err = capsys.readouterr().err
    assert "same name" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a.big").exists()
    assert main(["pack", str(tmp_path / "nope"), "-o", str(tmp_path / "b.big")]) == 2


def test_conformance_archive_layout_reproduced(tmp_path):
    """The shared archive made by Relic's tool: same entries, TOC order, blob order, flags, sizes."""
    ref_path = VECTORS / "conformance.big"
    ref = big.BigArchive(ref_path)
    doc = json.loads((VECTORS / "conformance.big.json").read_text())
    data_dir = tmp_path / "data"
    for e in ref.entries:
        p = data_dir / e.name.replace("\\", "/")
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(ref.read(e))
        os.utime(p, (e.timestamp, e.timestamp))
    # the tool that made it wrote HomeworldSDL's CRC variant (see the JSON's note)
    res = pack(data_dir, tmp_path / "mine.big", crc_variant=big.CRC_SDL)
    mine = big.BigArchive(tmp_path / "mine.big")
    assert mine.crc_variant == ref.crc_variant == big.CRC_SDL
    assert [(e.crc1, e.crc2, e.name) for e in mine.entries] == [(e.crc1, e.crc2, e.name) for e in ref.entries]
    by_off = lambda a: [e.name for e in sorted(a.entries, key=lambda e: e.name_offset)]  # noqa: E731
    assert by_off(mine) == by_off(ref)
    raw_mine, raw_ref = (tmp_path / "mine.big").read_bytes(), ref_path.read_bytes()
    assert raw_mine[:15] == raw_ref[:15]
    ratios = []
    same_prefix = True
    for a, b in zip(
        sorted(mine.entries, key=lambda e: e.name_offset), sorted(ref.entries, key=lambda e: e.name_offset)
    ):
        assert (a.real_size, a.compressed, a.timestamp, a.name_length) == (
            b.real_size,
            b.compressed,
            b.timestamp,
            b.name_length,
        ), a.name
        if same_prefix:
            assert a.name_offset == b.name_offset
            same_prefix = a.stored_size == b.stored_size
        ratios.append((a.name, a.stored_size, b.stored_size))
        assert abs(a.stored_size - b.stored_size) <= max(8, 0.01 * b.stored_size), (
            a.name,
            a.stored_size,
            b.stored_size,
        )
    want = {d["name"]: d for d in doc["entries"]}
    import hashlib

    for e in mine.entries:
        assert hashlib.sha256(mine.read(e)).hexdigest() == want[e.name]["sha256"]
    print(
        "conformance stored sizes (mine, Relic's tool):",
        ratios,
        f"archive {res.size} vs {len(raw_ref)} bytes",
    )


def test_build_in_memory_matches_reader():
    data, entries = build([("A\\b.txt", b"hello hello hello hello", 5), ("c.bin", b"", 6)])
    arc = big.BigArchive.from_bytes(data)
    assert arc.read("a/B.TXT") == b"hello hello hello hello" and arc.read("C.BIN") == b""
    assert [e.timestamp for e in sorted(arc.entries, key=lambda e: e.name_offset)] == [5, 6]
