"""madview.datasource: folders (case-insensitive), archives, install folders, search paths, ship arguments."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from madview import datasource as ds  # noqa: E402
from madview.errors import FormatError, MissingFileError, UsageError  # noqa: E402
from madview.formats import big  # noqa: E402
from madview.formats._binary import load_bytes  # noqa: E402
from tests.big.bigwriter import SHIP_FILES  # noqa: E402

T_ARCHIVE = 1_000_000_000  # archive entries' timeStamp


def put(root: Path, rel: str, data: bytes, mtime: float | None = None) -> Path:
    p = root.joinpath(*rel.replace("\\", "/").split("/"))
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(data)
    if mtime is not None:
        os.utime(p, (mtime, mtime))
    return p


def make_big(path: Path, files: dict[str, bytes], timestamp: int = T_ARCHIVE) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(big.write_archive([big.BigFile(n, d, None, timestamp) for n, d in files.items()]))
    return path


SHIP = {f["name"]: f["data"] for f in SHIP_FILES}


# ----------------------------------------------------------------------------- paths


@pytest.mark.parametrize(
    "rel, want",
    [
        ("R1/Foo.shp", "R1\\Foo.shp"),
        ("R1\\\\Foo//x.geo", "R1\\Foo\\x.geo"),
        (".\\R1\\.\\Foo.shp", "R1\\Foo.shp"),
        ("R1\\Foo\\..\\Bar.geo", "R1\\Bar.geo"),
        ("..\\evil.txt", None),
        ("R1\\..\\..\\evil.txt", None),
        ("\\abs.txt", None),
        ("/abs.txt", None),
        ("C:\\drive.txt", None),
        ("", None),
    ],
)
def test_norm_rel(rel, want):
    assert ds.norm_rel(rel) == want


def test_join_and_parent():
    assert ds.parent("R1\\Defender.shp") == "R1"
    assert ds.parent("R1/Defender/Rl0/LOD0/x.geo") == "R1\\Defender\\Rl0\\LOD0"
    assert ds.parent("Foo.shp") == ""
    assert ds.join("R1", "Defender\\Rl0\\LOD0\\Defender.geo") == "R1\\Defender\\Rl0\\LOD0\\Defender.geo"
    assert ds.join("R1", "Defender/Rl0/LOD0/Defender.geo") == "R1\\Defender\\Rl0\\LOD0\\Defender.geo"
    assert ds.join("", "Foo.lod") == "Foo.lod"
    assert ds.join("R1\\", "\\Foo.lod") == "R1\\Foo.lod"
    assert ds.join("R1", "..\\R2\\Bar.lod") == "R2\\Bar.lod"
    assert ds.norm_rel(ds.join("R1", "..\\..\\x.lod")) is None  # climbs out: every source refuses it


# ----------------------------------------------------------------------------- folders


def test_folder_source_case_insensitive(tmp_path):
    put(tmp_path, "r1/foo/rl0/lod0/FOO.GEO", b"geo")
    src = ds.FolderSource(tmp_path)
    res = src.find("R1\\Foo\\Rl0\\LOD0\\foo.geo")
    assert res is not None and res.read_bytes() == b"geo"
    assert res.loose_path == tmp_path / "r1" / "foo" / "rl0" / "lod0" / "FOO.GEO"
    assert res.display == str(res.loose_path)
    assert res.rel == "r1\\foo\\rl0\\lod0\\FOO.GEO"
    assert res.mtime == pytest.approx(res.loose_path.stat().st_mtime)
    assert src.find("r1/FOO/RL0/lod0/foo.GEO") is not None
    assert src.find("R1\\Foo\\Rl0\\LOD0") is None  # a folder is not a file
    assert src.find("R1\\Foo\\Rl0\\LOD0\\bar.geo") is None


def test_folder_source_prefers_exact_spelling_then_backtracks(tmp_path):
    put(tmp_path, "R1/a.txt", b"upper")
    put(tmp_path, "r1/a.txt", b"lower")
    put(tmp_path, "r1/only.txt", b"only in r1")
    src = ds.FolderSource(tmp_path)
    assert src.find("R1/a.txt").read_bytes() == b"upper"
    assert src.find("r1/a.txt").read_bytes() == b"lower"
    assert src.find("R1/ONLY.txt").read_bytes() == b"only in r1"


def test_folder_source_sees_new_files(tmp_path):
    src = ds.FolderSource(tmp_path)
    assert src.find("R1/New.shp") is None
    put(tmp_path, "R1/new.SHP", b"hi")
    assert src.find("R1/New.shp").read_bytes() == b"hi"


def test_folder_source_never_leaves_its_root(tmp_path):
    put(tmp_path, "secret.txt", b"secret")
    root = tmp_path / "data"
    put(root, "R1/x.txt", b"x")
    src = ds.FolderSource(root)
    for rel in ("..\\secret.txt", "R1\\..\\..\\secret.txt", str(tmp_path / "secret.txt"), "/etc/passwd"):
        assert src.find(rel) is None, rel


def test_folder_source_needs_a_folder(tmp_path):
    with pytest.raises(MissingFileError, match="no such folder"):
        ds.FolderSource(tmp_path / "nope")


def test_loose_read_error_is_a_format_error(tmp_path):
    p = put(tmp_path, "R1/x.txt", b"x")
    res = ds.FolderSource(tmp_path).find("R1/x.txt")
    p.unlink()
    with pytest.raises(FormatError, match="cannot be read"):
        res.read_bytes()


# ----------------------------------------------------------------------------- archives


def test_big_source(tmp_path):
    p = make_big(tmp_path / "Homeworld.big", SHIP)
    src = ds.BigSource(p)
    res = src.find("r1/foo.SHP")
    assert res.display == "Homeworld.big:R1\\Foo.shp"
    assert res.read_bytes() == SHIP["R1\\Foo.shp"]
    assert res.loose_path is None and res.in_archive
    assert res.mtime == T_ARCHIVE and res.size == len(SHIP["R1\\Foo.shp"])
    assert res.rel == "R1\\Foo.shp"
    assert src.find("R1\\Foo\\Rl0\\LOD0\\FOO.GEO").read_bytes() == SHIP["R1\\Foo\\Rl0\\LOD0\\Foo.geo"]
    assert src.find("R1\\Missing.shp") is None
    # the formats' readers take a Resource: bytes and where they came from
    data, where = load_bytes(res, "ship script")
    assert data == SHIP["R1\\Foo.shp"] and where == "Homeworld.big:R1\\Foo.shp"


def test_big_source_never_serves_unsafe_names(tmp_path):
    p = make_big(tmp_path / "Evil.big", {"..\\..\\evil.txt": b"evil", "R1\\ok.txt": b"ok"})
    src = ds.BigSource(p)
    assert src.find("..\\..\\evil.txt") is None
    assert src.find("R1\\ok.txt").read_bytes() == b"ok"
    assert [f.code for f in src.findings] == ["BIG_UNSAFE_NAME"]


def test_big_source_errors_name_the_member(tmp_path):
    data = bytearray(big.write_archive([big.BigFile("R1\\Foo.geo", b"abc" * 100, compress=True)]))
    data[-3:] = b"\xff\xff\xff"  # spoil the end of the LZSS stream
    p = tmp_path / "Mod.big"
    p.write_bytes(bytes(data))
    res = ds.BigSource(p).find("R1/Foo.geo")
    with pytest.raises(FormatError, match=r"^Mod\.big:R1\\Foo\.geo: "):
        res.read_bytes()


# ----------------------------------------------------------------------------- search paths


def test_search_path_first_wins_both_ways(tmp_path):
    arc = ds.BigSource(make_big(tmp_path / "Homeworld.big", SHIP))
    mod = tmp_path / "mod"
    put(mod, "r1/foo.shp", b"modded")
    loose = ds.FolderSource(mod)
    assert ds.SearchPath([loose, arc]).find("R1\\Foo.shp").read_bytes() == b"modded"
    assert ds.SearchPath([arc, loose]).find("R1\\Foo.shp").read_bytes() == SHIP["R1\\Foo.shp"]
    # what the loose folder lacks still comes from the archive
    assert ds.SearchPath([loose, arc]).find("R1\\Foo.lod").display == "Homeworld.big:R1\\Foo.lod"


def test_search_path_require_names_what_and_where(tmp_path):
    arc = ds.BigSource(make_big(tmp_path / "Homeworld.big", SHIP))
    loose = ds.FolderSource(tmp_path)
    sp = ds.SearchPath([loose, arc])
    assert sp.require("R1\\Foo.lod", "LOD file").rel == "R1\\Foo.lod"
    with pytest.raises(MissingFileError) as ei:
        sp.require("R1/Foo/Rl0/LOD1/Foo.geo", "mesh named by pMeshFile1")
    msg = str(ei.value)
    assert "mesh named by pMeshFile1" in msg and "R1/Foo/Rl0/LOD1/Foo.geo" in msg and "\\" not in msg
    assert str(tmp_path) in msg and str(tmp_path / "Homeworld.big") in msg
    with pytest.raises(MissingFileError, match="climbs above"):
        sp.require("..\\x.geo", "mesh")
    assert ds.SearchPath([]).describe() == "no sources"


# ----------------------------------------------------------------------------- install folders (BIG.md §7)


@pytest.fixture
def install(tmp_path):
    hw = tmp_path / "Homeworld"
    make_big(hw / "Homeworld.big", {"R1\\A.shp": b"hw A", "R1\\B.shp": b"hw B", "R1\\C.shp": b"hw C"})
    make_big(hw / "update.BIG", {"R1\\A.shp": b"update A", "R1\\B.shp": b"update B"})
    return hw


def test_install_folder_order(install):
    src = ds.InstallSource(install)
    assert [s.archive.path.name for s in src.archives] == ["update.BIG", "Homeworld.big"]
    assert src.find("r1/a.shp").display == "update.BIG:R1\\A.shp"
    assert src.find("R1/C.shp").display == "Homeworld.big:R1\\C.shp"
    assert src.find("R1/D.shp") is None


def test_install_folder_newer_loose_files_win(install):
    put(install, "R1/a.shp", b"loose A", mtime=T_ARCHIVE + 10)  # newer than update.big's entry
    put(install, "r1/B.SHP", b"loose B", mtime=T_ARCHIVE - 10)  # older: the archive wins
    put(install, "R1/C.shp", b"loose C", mtime=T_ARCHIVE + 1)  # newer than Homeworld.big's
    put(install, "R1/D.shp", b"loose D", mtime=T_ARCHIVE - 99)  # in no archive
    put(install, "R1/e.shp", b"loose E", mtime=T_ARCHIVE)  # not newer, in no archive
    src = ds.InstallSource(install)
    assert src.find("R1\\A.shp").read_bytes() == b"loose A"
    assert src.find("R1\\B.shp").read_bytes() == b"update B"
    assert src.find("R1\\C.shp").read_bytes() == b"loose C"
    assert src.find("R1\\D.shp").read_bytes() == b"loose D"
    assert src.find("R1\\E.shp").read_bytes() == b"loose E"
    # an equal time stamp is not newer (extract keeps the archive's time stamps)
    put(install, "R1/C.shp", b"loose C", mtime=T_ARCHIVE)
    assert src.find("R1\\C.shp").read_bytes() == b"hw C"


def test_install_folder_update_entry_shadowed_by_loose_never_falls_to_homeworld(tmp_path):
    hw = tmp_path / "HW"
    make_big(hw / "Homeworld.big", {"R1\\A.shp": b"hw A"}, timestamp=T_ARCHIVE + 100)
    make_big(hw / "Update.big", {"R1\\A.shp": b"update A"}, timestamp=T_ARCHIVE)
    put(hw, "R1/A.shp", b"loose A", mtime=T_ARCHIVE + 50)  # newer than Update's, older than Homeworld's
    assert ds.InstallSource(hw).find("R1/A.shp").read_bytes() == b"loose A"


def test_open_source_kinds(install, tmp_path):
    assert isinstance(ds.open_source(install), ds.InstallSource)
    assert isinstance(ds.open_source(install / "Homeworld.big"), ds.BigSource)
    plain = tmp_path / "plain"
    plain.mkdir()
    assert isinstance(ds.open_source(plain), ds.FolderSource)
    with pytest.raises(MissingFileError, match="--data"):
        ds.open_source(tmp_path / "nothing")
    demo = tmp_path / "demo"
    make_big(demo / "HomeworldDL.big", {"R1\\A.shp": b"demo A"})
    assert ds.open_source(demo).find("R1/A.shp").read_bytes() == b"demo A"


# ----------------------------------------------------------------------------- ship arguments


def test_parse_archive_arg(tmp_path):
    p = make_big(tmp_path / "Mod.big", SHIP)
    sp, rel = ds.parse_ship_arg(f"{p}:r1/foo.SHP", [])
    assert rel == "R1\\Foo.shp"  # the stored spelling
    assert sp.require(rel, "ship").display == "Mod.big:R1\\Foo.shp"
    mesh = ds.join(ds.parent(rel), "Foo\\Rl0\\LOD0\\Foo.geo")
    assert sp.require(mesh, "mesh").read_bytes() == SHIP["R1\\Foo\\Rl0\\LOD0\\Foo.geo"]
    upper = make_big(tmp_path / "OTHER.BIG", SHIP)  # ".BIG:" in any case
    sp, rel = ds.parse_ship_arg(f"{upper}:R1\\Foo.lod", None)
    assert sp.find(rel).display == "OTHER.BIG:R1\\Foo.lod"
    with pytest.raises(UsageError, match="name a file inside"):
        ds.parse_ship_arg(f"{p}:", [])
    with pytest.raises(UsageError, match="is an archive"):
        ds.parse_ship_arg(str(p), [])
    with pytest.raises(MissingFileError, match="no such archive"):
        ds.parse_ship_arg(f"{tmp_path / 'Nope.big'}:R1/Foo.shp", [])


def test_parse_plain_path(tmp_path):
    for name, data in SHIP.items():
        put(tmp_path / "mod", name.lower(), data)
    sp, rel = ds.parse_ship_arg(str(tmp_path / "mod" / "r1" / "foo.shp"), [])
    assert rel == "r1\\foo.shp"  # relative to the data root: the race folder's parent
    race = ds.parent(rel)
    res = sp.require(ds.join(race, "Foo\\Rl0\\LOD0\\Foo.geo"), "mesh")
    assert res.loose_path == tmp_path / "mod" / "r1" / "foo" / "rl0" / "lod0" / "foo.geo"
    assert res.read_bytes() == SHIP["R1\\Foo\\Rl0\\LOD0\\Foo.geo"]


def test_parse_plain_path_in_cwd(tmp_path, monkeypatch):
    put(tmp_path, "R1/Foo.shp", b"x")
    monkeypatch.chdir(tmp_path / "R1")
    sp, rel = ds.parse_ship_arg("Foo.shp", [])
    assert rel == "R1\\Foo.shp" and sp.find(rel).read_bytes() == b"x"


def test_data_sources_come_first_but_the_named_file_is_the_named_one(tmp_path):
    arc = make_big(tmp_path / "Homeworld.big", SHIP)
    mod = tmp_path / "mod"
    put(mod, "R1/Foo/Rl0/LOD0/Foo.geo", b"modded mesh")
    put(mod, "R1/Foo.shp", b"modded ship")
    # archive ship, --data mod: the mod's mesh overrides the archive's, the .shp is the archive's
    sp, rel = ds.parse_ship_arg(f"{arc}:R1/Foo.shp", [str(mod)])
    assert sp.require(rel, "ship").read_bytes() == SHIP["R1\\Foo.shp"]
    assert sp.require("R1\\Foo\\Rl0\\LOD0\\Foo.geo", "mesh").read_bytes() == b"modded mesh"
    # loose ship, --data archive: the named loose .shp, the archive fills in what the mod lacks
    sp, rel = ds.parse_ship_arg(str(mod / "R1" / "Foo.shp"), [str(arc)])
    assert rel == "R1\\Foo.shp" and sp.require(rel, "ship").read_bytes() == b"modded ship"
    assert sp.require("R1\\Foo.lod", "lod").display == "Homeworld.big:R1\\Foo.lod"
    assert sp.describe() == f"{mod}, {arc}"


def test_parse_relative_path_with_data_only(tmp_path, install):
    sp, rel = ds.parse_ship_arg("R1/C.shp", [str(install)])
    assert rel == "R1\\C.shp" and sp.require(rel, "ship").display == "Homeworld.big:R1\\C.shp"
    with pytest.raises(MissingFileError, match="no such file"):
        ds.parse_ship_arg(str(tmp_path / "R1" / "Nope.shp"), [])
    with pytest.raises(UsageError, match="is a folder"):
        ds.parse_ship_arg(str(install), [])
    with pytest.raises(UsageError, match="relative"):
        ds.parse_ship_arg("../x.shp", [str(install)])


def test_loose_ship_in_an_install_folder_falls_back_to_its_archives(install):
    put(install, "R1/New.shp", b"new ship")
    sp, rel = ds.parse_ship_arg(str(install / "R1" / "New.shp"), [])
    assert sp.require(rel, "ship").read_bytes() == b"new ship"
    assert sp.require("R1\\C.shp", "other").display == "Homeworld.big:R1\\C.shp"


# ----------------------------------------------------------------------------- a real ship, archive vs loose


def test_load_ship_from_archive_and_loose(tmp_path):
    import madview.ship as ship
    from tools import demo_fleet as demo

    files = demo.ship_files(demo.build_kestrel())
    rels = {k.replace("/", "\\"): v for k, v in files.items()}
    shp = next(k for k in rels if k.lower().endswith(".shp"))
    arc = make_big(tmp_path / "Fleet.big", rels)
    loose = tmp_path / "loose"
    for k, v in rels.items():
        put(loose, k.lower() if k.endswith(".geo") else k, v)  # mixed case on disk
    a = ship.load_ship(f"{arc}:{shp.lower()}")
    b = ship.load_ship(str(loose.joinpath(*shp.split("\\"))))
    assert a.objects == b.objects and len(a.lods) == len(b.lods)
    assert a.files["shp"] == f"Fleet.big:{shp}"
    assert all(v.startswith("Fleet.big:") for v in a.files.values())
    assert a.watch == [] and b.watch  # hot reload watches loose files only
    assert a.mad is not None and [t.name for t in a.mad.tracks] == [t.name for t in b.mad.tracks]


# ----------------------------------------------------------------------------- the archive's own letter case


def test_archive_part_is_matched_in_any_letter_case(tmp_path):
    p = make_big(tmp_path / "Homeworld.big", SHIP)
    assert ds.resolve_archive(str(tmp_path / "homeworld.BIG")) == str(p)
    assert ds.resolve_archive(str(p)) == str(p)
    assert ds.split_archive_arg(f"{tmp_path / 'HOMEWORLD.big'}:R1/Foo.shp") == (str(p), "R1/Foo.shp")
    sp, rel = ds.parse_ship_arg(f"{tmp_path / 'homeworld.BIG'}:r1/foo.shp", [])
    assert rel == "R1\\Foo.shp" and sp.require(rel).display == "Homeworld.big:R1\\Foo.shp"


def test_archive_part_prefers_the_exact_spelling(tmp_path):
    a = make_big(tmp_path / "Mod.big", {"R1\\A.shp": b"exact"})
    make_big(tmp_path / "MOD.BIG", {"R1\\A.shp": b"other"})
    if len(os.listdir(tmp_path)) < 2:
        pytest.skip("a case-insensitive disk")
    assert ds.resolve_archive(str(a)) == str(a)
    assert ds.resolve_archive(str(tmp_path / "mod.big")) == str(
        tmp_path / "MOD.BIG"
    )  # sorted: upper case first


def test_archive_part_not_found_is_a_clear_error(tmp_path):
    make_big(tmp_path / "Homeworld.big", SHIP)
    make_big(tmp_path / "Update.big", SHIP)
    with pytest.raises(MissingFileError) as e:
        ds.parse_ship_arg(f"{tmp_path / 'Homewrld.big'}:R1/Foo.shp", [])
    msg = str(e.value)
    assert "no such archive" in msg and "'Homewrld.big' in any letter case" in msg
    assert "Homeworld.big, Update.big" in msg
    with pytest.raises(MissingFileError, match="no folder"):
        ds.parse_ship_arg(f"{tmp_path / 'nowhere' / 'Homeworld.big'}:R1/Foo.shp", [])
    assert ds.resolve_archive(str(tmp_path / "nowhere" / "x.big")) is None
    assert ds.resolve_archive(str(tmp_path) + os.sep) is None
