""".big archives (BIG.md): conformance vectors, layouts, names, CRCs, lookups, refusals, the CLI."""

from __future__ import annotations

import hashlib
import json
import os
import struct
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview import cli  # noqa: E402
from madview.errors import FormatError  # noqa: E402
from madview.formats import big  # noqa: E402
from tests import support  # noqa: E402
from tests.big import bigwriter  # noqa: E402
from tests.big.bigwriter import SHIP_FILES  # noqa: E402

VECTORS = support.VECTORS
CONFORMANCE = VECTORS / "conformance.big"


def arc_of(data: bytes, name: str = "test.big") -> big.BigArchive:
    return big.BigArchive.from_bytes(data, name)


def write(tmp_path: Path, data: bytes, name: str = "test.big") -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


def read_all(arc: big.BigArchive) -> dict[str, bytes]:
    return {e.name: arc.read(e) for e in arc.entries}


# ----------------------------------------------------------------------------- ground truth


def test_conformance_vectors():
    assert CONFORMANCE.exists(), f"{CONFORMANCE} missing: shared/ must sit beside the clone"
    doc = json.loads((VECTORS / "conformance.big.json").read_text())
    arc = big.BigArchive(CONFORMANCE)
    assert arc.layout == "classic" and arc.sorted and len(arc) == len(doc["entries"])
    # the JSON says Relic's tool, source-port build: CRC2 covers the whole second half of the key
    assert arc.crc_variant == big.CRC_SDL
    assert arc.findings == []
    for want in doc["entries"]:
        e = arc.find(want["name"])
        assert e is not None and e.name == want["name"]
        data = arc.read(e)
        assert len(data) == e.real_size == want["size"]
        assert hashlib.sha256(data).hexdigest() == want["sha256"]
        # found the game's way too: by (CRC1, CRC2), shipped then SDL; the shipped-only search
        # (Relic's game) misses the odd-length names this tool wrote
        assert arc.find_crc(want["name"]) is e
        odd = len(big.lookup_key(want["name"])) % 2 == 1
        assert (arc.find_crc(want["name"], (big.CRC_SHIPPED,)) is None) == odd
    kinds = {e.name: e.compressed for e in arc.entries}
    assert kinds["Misc\\Empty.txt"] is False and kinds["Misc\\Shell.txt"] is True


def test_name_encryption_example():
    cipher = bytes.fromhex("87 63 6D 18 21 03 03 0B 0A 01 17 5C 5D 1B 18")
    assert big.encrypt_name(b"R1\\Defender.shp") == cipher
    assert big.decrypt_name(cipher) == b"R1\\Defender.shp"
    assert bigwriter.xor_name(b"R1\\Defender.shp") == cipher


def test_name_cipher_has_zeros_for_doubled_letters():
    cipher = big.encrypt_name(b"Misc\\Shell.txt")
    assert cipher.count(0) == 1  # "ll"
    arc = arc_of(big.write_archive([("Misc\\Shell.txt", b"x"), ("Aa\\bb\\cc", b"y")]))
    assert {e.name for e in arc} == {"Misc\\Shell.txt", "Aa\\bb\\cc"}


def test_crc_examples():
    key = big.lookup_key("R1\\Defender.shp")
    assert key == b"r1\\defender.shp"
    assert big.name_crcs(key, big.CRC_SHIPPED) == (0x2079D8D7, 0x30CC9D15)
    assert big.name_crcs(key, big.CRC_SDL) == (0x2079D8D7, 0xEFEAB6C7)
    even = big.lookup_key("R1\\Foo.shp1")[:10]
    assert big.name_crcs(even, big.CRC_SHIPPED) == big.name_crcs(even, big.CRC_SDL)
    assert big.name_crcs(b"") == (0, 0)


@pytest.mark.parametrize(
    "name, key",
    [
        ("R1/Defender.SHP", b"r1\\defender.shp"),
        ("a\\\\b", b"a\\b"),
        ("a\\\\\\b", b"a\\\\b"),  # run of 3 -> 2
        ("a////b", b"a\\\\b"),  # run of 4 -> 2
        ("a/////b", b"a\\\\\\b"),  # run of 5 -> 3 (one pass)
        ("\\\\lead", b"\\lead"),
        ("\xc9T\xc9", "\xc9t\xc9".encode("latin-1")),  # only A-Z are lowered
    ],
)
def test_lookup_key(name, key):
    assert big.lookup_key(name) == key
    assert bigwriter.key_of(name.encode("latin-1")) == key


# ----------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("layout", ["classic", "remastered"])
@pytest.mark.parametrize("sort", [True, False])
@pytest.mark.parametrize("variant", [big.CRC_SHIPPED, big.CRC_SDL])
def test_written_archives_read_back(layout, sort, variant):
    files = [
        big.BigFile(f["name"], f["data"], f.get("compress"), 1_000_000 + i) for i, f in enumerate(SHIP_FILES)
    ]
    files.append(big.BigFile("R1\\Random.bin", os.urandom(3000)))  # incompressible: stored
    data = big.write_archive(files, sort=sort, crc_variant=variant, layout=layout)
    arc = arc_of(data)
    assert arc.layout == layout and arc.sorted is sort and arc.findings == []
    assert arc.crc_variant == variant
    assert len(arc) == len(files)
    for f in files:
        for spelling in (
            f.name,
            f.name.upper(),
            f.name.lower().replace("\\", "/"),
            "/".join(f.name.split("\\")),
        ):
            e = arc.find(spelling)
            assert e is not None and e.name == f.name, spelling
            assert arc.find_crc(spelling) is e
            assert spelling in arc
        assert arc.read(f.name) == f.data
        assert arc.find(f.name).timestamp == f.timestamp
    assert arc.find("R1\\Random.bin").compressed is False
    assert arc.find("Misc\\Empty.txt").compressed is False
    assert arc.find("R1\\Foo.shp").compressed is True
    assert arc.find("R1\\Nope.shp") is None and arc.find_crc("R1\\Nope.shp") is None


@pytest.mark.parametrize("sort", [True, False])
@pytest.mark.parametrize("variant", ["shipped", "sdl"])
def test_independent_writer_archives(sort, variant):
    data = bigwriter.build(SHIP_FILES, sort=sort, variant=variant)
    for blob, layout in ((data, "classic"), (bigwriter.to_remastered(data), "remastered")):
        arc = arc_of(blob)
        assert arc.layout == layout and arc.crc_variant == variant and arc.findings == []
        assert read_all(arc) == {f["name"]: f["data"] for f in SHIP_FILES}


def test_game_lookup_per_variant():
    odd = "r1/FOO/rl0/lod0/foo.GEO"  # 23 characters: the variants differ
    shipped = arc_of(bigwriter.build(SHIP_FILES, variant="shipped"))
    assert shipped.find_crc(odd, (big.CRC_SHIPPED,)).name == "R1\\Foo\\Rl0\\LOD0\\Foo.geo"
    assert shipped.find_crc(odd, (big.CRC_SDL,)) is None
    sdl = arc_of(bigwriter.build(SHIP_FILES, variant="sdl"))
    assert sdl.find_crc(odd, (big.CRC_SHIPPED,)) is None  # what Relic's game would miss
    assert sdl.find_crc(odd, (big.CRC_SDL,)).name == "R1\\Foo\\Rl0\\LOD0\\Foo.geo"
    assert sdl.find_crc("r1/foo.SHP", (big.CRC_SHIPPED,)).name == "R1\\Foo.shp"  # even: both agree


def test_force_compressed_larger_than_real_uses_the_flag():
    # add mode keeps larger compressed output: the flag decides, not the sizes
    noise = os.urandom(500)
    arc = arc_of(big.write_archive([big.BigFile("x.bin", noise, compress=True)]))
    e = arc.find("x.bin")
    assert e.compressed and e.stored_size > e.real_size
    assert arc.read(e) == noise


def test_remastered_fallback_for_13887_entries():
    # the first blob is not right after the TOC: min(offset) decides nothing, the count does
    files = [{"name": f"F\\{i:05d}", "data": b""} for i in range(big.REMASTERED_COUNT)]
    classic = bigwriter.build(files, gap=8)
    remastered = bigwriter.to_remastered(classic)
    arc = arc_of(remastered)
    assert arc.layout == "remastered" and len(arc) == big.REMASTERED_COUNT
    assert arc.read("f/00017") == b""
    small = bigwriter.build(files[:3], gap=8)
    assert arc_of(small).layout == "classic"  # other counts fall back to classic
    # ... unless only the remastered reading is sound (every blob after the TOC, inside the file)
    gapped = arc_of(bigwriter.to_remastered(small))
    assert gapped.layout == "remastered" and gapped.read("f/00002") == b""
    assert arc_of(bigwriter.to_remastered(bigwriter.build(files[:3]))).layout == "remastered"


def test_open_reads_toc_and_names_only(tmp_path, monkeypatch):
    payload = bytes(range(256)) * 400
    p = write(tmp_path, big.write_archive([("R1\\Big.geo", payload), ("R1\\Small.shp", b"x")]))
    seen = []
    real = big._FileSource.read_many

    def spy(self, spans):
        spans = list(spans)
        seen.extend(n for _, n in spans)
        return real(self, spans)

    monkeypatch.setattr(big._FileSource, "read_many", spy)
    arc = big.BigArchive(p)
    assert sum(seen) < 15 + 2 * 36 + 2 * 20
    seen.clear()
    assert arc.read("r1/big.geo") == payload
    assert sum(seen) == arc.find("r1/big.geo").stored_size


def test_archive_changed_on_disk_is_refused(tmp_path):
    p = write(tmp_path, big.write_archive([("a.txt", b"hello" * 10)]))
    arc = big.BigArchive(p)
    p.write_bytes(p.read_bytes() + b"junk")
    with pytest.raises(FormatError, match="changed on disk"):
        arc.read("a.txt")


def test_glob_any_case_and_slash():
    arc = arc_of(bigwriter.build(SHIP_FILES))
    assert [e.name for e in arc.glob("r1/*.SHP")] == ["R1\\Foo.shp"]
    assert [e.name for e in arc.glob("R1\\foo\\*")] == ["R1\\Foo\\Rl0\\LOD0\\Foo.geo"]
    assert len(arc.glob()) == len(SHIP_FILES)


# ----------------------------------------------------------------------------- findings


def test_unsafe_names_are_reported():
    files = [("..\\..\\evil.txt", b"e"), ("\\abs.txt", b"a"), ("C:\\drive.txt", b"c"), ("ok\\fine.txt", b"f")]
    arc = arc_of(big.write_archive(files))
    bad = [f for f in arc.findings if f.code == "BIG_UNSAFE_NAME"]
    assert len(bad) == 3 and all("never extracts" in f.message for f in bad)
    assert arc.find("..\\..\\evil.txt").unsafe == "climbs out with '..'"
    assert arc.find("ok/fine.txt").unsafe is None


def test_sorted_flag_on_unsorted_toc_is_reported():
    data = bigwriter.build(SHIP_FILES, sort=False)
    data = data[:11] + struct.pack("<i", 1) + data[15:]
    arc = arc_of(data)
    assert [f.code for f in arc.findings] == ["BIG_NOT_SORTED"]
    assert read_all(arc)["R1\\Foo.shp"] == SHIP_FILES[0]["data"]


def test_crc_mismatch_is_reported():
    files = [dict(SHIP_FILES[1], crcs=(1, 2))] + SHIP_FILES[2:]
    arc = arc_of(bigwriter.build(files, sort=False))
    assert arc.crc_variant == "mismatch"
    assert [f.code for f in arc.findings] == ["BIG_CRC_MISMATCH"]
    assert arc.find("R1\\Foo.lod") is not None and arc.find_crc("R1\\Foo.lod") is None


def test_crc_collision_is_reported():
    files = [dict(SHIP_FILES[0], crcs=(7, 8)), dict(SHIP_FILES[1], crcs=(7, 8))]
    arc = arc_of(bigwriter.build(files))
    assert "BIG_CRC_COLLISION" in [f.code for f in arc.findings]
    assert {e.name for e in arc} == {"R1\\Foo.shp", "R1\\Foo.lod"}  # both still readable by name


# ----------------------------------------------------------------------------- BIG.md §8 refusals


GOOD = bigwriter.build(SHIP_FILES, sort=False)
FOO_GEO = bigwriter.toc_index_of(GOOD, "R1\\Foo\\Rl0\\LOD0\\Foo.geo")


def refused(data: bytes, *needles: str) -> FormatError:
    with pytest.raises(FormatError) as ei:
        arc = arc_of(data, "Mod.big")
        read_all(arc)
    msg = str(ei.value)
    assert msg.startswith("Mod.big")
    assert "\n" not in msg
    for n in needles:
        assert n in msg, msg
    return ei.value


def test_refuse_short_header():
    for cut in range(15):
        refused(GOOD[:cut], "header", "short header")


def test_refuse_bad_magic():
    refused(b"RBF1.22" + GOOD[7:], "magic", "not a Homeworld .big")
    refused(b"rbf1.23" + GOOD[7:], "magic")


def test_refuse_negative_count():
    refused(bigwriter.patch(GOOD, 7, "<i", -1), "numFiles", "-1")


def test_refuse_short_toc():
    refused(GOOD[: 15 + 32 * 2], "TOC", "short TOC")
    refused(bigwriter.patch(GOOD, 7, "<i", 10_000), "short TOC")


def test_refuse_name_length_zero_and_over_255():
    off = bigwriter.toc_offset(FOO_GEO, bigwriter.F_NAMELEN)
    refused(bigwriter.patch(GOOD, off, "<H", 0), f"TOC entry {FOO_GEO} nameLength", "is 0, expected 1..255")
    refused(bigwriter.patch(GOOD, off, "<H", 256), "is 256, expected 1..255")


def test_refuse_name_past_end():
    off = bigwriter.toc_offset(FOO_GEO, bigwriter.F_OFFSET)
    refused(bigwriter.patch(GOOD, off, "<I", len(GOOD) - 3), f"TOC entry {FOO_GEO} name", "runs past the end")


def test_refuse_data_past_end():
    last = bigwriter.toc_index_of(GOOD, "Misc\\Shell.txt")
    refused(GOOD[:-1], "Mod.big:Misc\\Shell.txt", f"TOC entry {last} data", "runs past the end")
    off = bigwriter.toc_offset(FOO_GEO, bigwriter.F_STORED)
    refused(
        bigwriter.patch(GOOD, off, "<I", 0xFFFFFFFF),
        "Mod.big:R1\\Foo\\Rl0\\LOD0\\Foo.geo",
        "runs past the end",
    )


def test_refuse_lzss_expanding_past_real_length():
    f = dict(SHIP_FILES[2], real=100)
    refused(
        bigwriter.build([f]),
        "Mod.big:R1\\Foo\\Rl0\\LOD0\\Foo.geo",
        "LZSS stream",
        "expands past realLength 100",
    )


def test_refuse_lzss_ending_early():
    stream = bigwriter.naive_compress(SHIP_FILES[2]["data"])
    f = dict(SHIP_FILES[2], stored=stream[: len(stream) // 2])
    refused(bigwriter.build([f]), "Mod.big:R1\\Foo\\Rl0\\LOD0\\Foo.geo", "ends before its end marker")


def test_refuse_final_length_not_real_length():
    f = dict(SHIP_FILES[0], real=len(SHIP_FILES[0]["data"]) + 1)
    refused(bigwriter.build([f]), "Mod.big:R1\\Foo.shp", "realLength is")
    stored = dict(SHIP_FILES[1], real=len(SHIP_FILES[1]["data"]) - 1)  # a stored entry
    refused(bigwriter.build([stored]), "Mod.big:R1\\Foo.lod", "realLength")


def test_duplicate_names_read_with_the_games_winner():
    # names that differ only in case or slash: the game's lookup reads one; a finding says which
    for sort in (True, False):
        files = [SHIP_FILES[0], dict(SHIP_FILES[1], name="r1/FOO.SHP")]
        arc = big.BigArchive.from_bytes(bigwriter.build(files, sort=sort))
        dup = [f for f in arc.findings if f.code == "BIG_DUPLICATE_NAME"]
        assert len(dup) == 1 and "one name to the game" in dup[0].message
        win = arc.find("R1\\Foo.shp")
        assert win is not None and f"entry {win.index} is read" in dup[0].message
        assert ("binary search" in dup[0].message) == sort
        assert arc.find_crc("r1\\foo.shp") is win  # what the game's own lookup finds
        assert [e.index for e in arc.glob()] == [win.index]
        assert not [f for f in arc.findings if f.code == "BIG_CRC_COLLISION"]


def test_refusal_on_disk_names_the_archive(tmp_path):
    p = write(tmp_path, GOOD[:20], "Broken.big")
    with pytest.raises(FormatError, match="^Broken.big: offset 0xf: TOC"):
        big.BigArchive(p)
    with pytest.raises(FormatError, match="no such archive"):
        big.BigArchive(tmp_path / "missing.big")


@given(st.data())
def test_random_mutations_raise_only_format_error(data):
    blob = bytearray(data.draw(st.sampled_from([GOOD, bigwriter.to_remastered(GOOD), CONFORMANCE_BYTES])))
    for _ in range(data.draw(st.integers(1, 8))):
        kind = data.draw(st.integers(0, 3))
        if kind == 0 and blob:
            i = data.draw(st.integers(0, len(blob) - 1))
            blob[i] = data.draw(st.integers(0, 255))
        elif kind == 1:
            i = data.draw(st.integers(0, min(len(blob), 15 + 36 * 8)))
            blob[i : i + 4] = data.draw(st.binary(min_size=4, max_size=4))
        elif kind == 2:
            del blob[data.draw(st.integers(0, len(blob))) :]
        else:
            blob += data.draw(st.binary(max_size=20))
    try:
        arc = arc_of(bytes(blob))
        for e in arc.entries:
            try:
                arc.read(e)
            except FormatError:
                pass
        assert arc.crc_variant in ("shipped", "sdl", "both", "mixed", "mismatch")
        arc.glob("*")
    except FormatError:
        pass


CONFORMANCE_BYTES = CONFORMANCE.read_bytes() if CONFORMANCE.exists() else GOOD


# ----------------------------------------------------------------------------- the CLI


@pytest.fixture
def archive_file(tmp_path):
    files = [big.BigFile(f["name"], f["data"], f.get("compress"), 946684800) for f in SHIP_FILES]
    return write(tmp_path, big.write_archive(files), "Mod.big")


def test_cli_ls(archive_file, capsys):
    assert cli.main(["ls", str(archive_file)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["stored", "real", "type", "name"]
    rows = {line.split()[-1]: line.split() for line in out[1:-1]}
    assert rows["R1\\Foo.shp"][2] == "lzss" and rows["R1\\Foo.lod"][2] == "stored"
    assert rows["Misc\\Empty.txt"][:2] == ["0", "0"]
    assert out[-1].startswith("5 entries")
    assert cli.main(["ls", str(archive_file), "r1/*", "-l"]) == 0
    out = capsys.readouterr().out
    assert "2000-01-01 00:00:00" in out and "Misc" not in out


def test_cli_ls_json(archive_file, capsys):
    assert cli.main(["ls", str(archive_file), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["layout"] == "classic" and doc["crc_variant"] == "shipped" and doc["count"] == 5
    byname = {e["name"]: e for e in doc["entries"]}
    geo = SHIP_FILES[2]["data"]
    assert byname["R1\\Foo\\Rl0\\LOD0\\Foo.geo"]["real_size"] == len(geo)
    assert byname["R1\\Foo\\Rl0\\LOD0\\Foo.geo"]["compressed"] is True


def test_cli_ls_errors(tmp_path, archive_file, capsys):
    assert cli.main(["ls", str(archive_file), "nothing*"]) == 1
    assert "no entry matches" in capsys.readouterr().err
    bad = write(tmp_path, b"RBF1.23" + b"\xff" * 4, "Bad.big")
    assert cli.main(["ls", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("madview: Bad.big") and err.count("\n") == 1


def test_cli_extract_byte_identical(archive_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["extract", str(archive_file), "-o", str(out)]) == 0
    assert "extracted 5 file(s)" in capsys.readouterr().out
    for f in SHIP_FILES:
        p = out.joinpath(*f["name"].split("\\"))
        assert p.read_bytes() == f["data"]
        assert p.stat().st_mtime == 946684800
    # refuses to overwrite without --force, and writes nothing
    (out / "R1" / "Foo.shp").write_bytes(b"mine")
    assert cli.main(["extract", str(archive_file), "-o", str(out)]) == 2
    assert "already exists (and 4 more); use --force to overwrite" in capsys.readouterr().err
    assert (out / "R1" / "Foo.shp").read_bytes() == b"mine"
    assert cli.main(["extract", str(archive_file), "r1/foo.shp", "-o", str(out), "--force"]) == 0
    assert (out / "R1" / "Foo.shp").read_bytes() == SHIP_FILES[0]["data"]


def test_cli_extract_glob_and_existing_case(archive_file, tmp_path, capsys):
    out = tmp_path / "out"
    (out / "r1").mkdir(parents=True)  # an existing folder in another case is reused
    assert cli.main(["extract", str(archive_file), "R1/*", "-o", str(out)]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ["r1"]
    assert (out / "r1" / "Foo.lod").read_bytes() == SHIP_FILES[1]["data"]
    assert (out / "r1" / "Foo" / "Rl0" / "LOD0" / "Foo.geo").exists()
    assert cli.main(["extract", str(archive_file), "zzz*", "-o", str(out)]) == 2


def test_cli_extract_never_escapes(tmp_path, capsys):
    evil = [
        ("..\\..\\evil.txt", b"evil"),
        ("..\\evil2.txt", b"evil"),
        ("R1\\..\\..\\evil3.txt", b"evil"),
        ("\\abs_evil.txt", b"evil"),
        ("C:\\drive_evil.txt", b"evil"),
        ("R1\\Good.shp", b"good"),
    ]
    p = write(tmp_path, big.write_archive(evil), "Evil.big")
    work = tmp_path / "a" / "b"
    out = work / "out"
    work.mkdir(parents=True)
    before = {q for q in tmp_path.rglob("*")}
    assert cli.main(["extract", str(p), "-o", str(out)]) == 1
    cap = capsys.readouterr()
    assert "extracted 1 file(s)" in cap.out
    assert cap.err.count("skipped") == 5
    assert (out / "R1" / "Good.shp").read_bytes() == b"good"
    after = {q for q in tmp_path.rglob("*")} - before
    assert all(out in q.parents or q == out for q in after), after
    assert not any("evil" in q.name for q in tmp_path.rglob("*"))


@pytest.mark.skipif(not hasattr(os, "symlink"), reason="no symlinks")
def test_cli_extract_does_not_follow_symlinks(tmp_path, capsys):
    p = write(tmp_path, big.write_archive([("R1\\x.txt", b"data"), ("R2\\y.txt", b"data")]), "L.big")
    out = tmp_path / "out"
    outside = tmp_path / "outside"
    outside.mkdir()
    out.mkdir()
    os.symlink(outside, out / "R1")  # a folder link leading out
    os.symlink(outside / "y.txt", out / "y_link")
    (out / "R2").mkdir()
    os.symlink(outside / "target.txt", out / "R2" / "y.txt")  # a file link leading out
    assert cli.main(["extract", str(p), "-o", str(out), "--force"]) == 1
    assert "leads outside" in capsys.readouterr().err
    assert list(outside.iterdir()) == []
    assert (out / "R2" / "y.txt").read_bytes() == b"data" and not (out / "R2" / "y.txt").is_symlink()
