"""madview.ship.load_ship: .shp -> .lod -> .geo/.peo, .mad beside the .shp, textures beside the mesh.

Every file is found case-insensitively with either slash; a bare .geo has no animation, a bare
.mad is markers; tracks bind by exact name; missing files are one clear error.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from madview import resources
from madview.anim.pose import Rig
from madview.errors import MadviewError, MissingFileError
from madview.findings import ERROR, WARNING
from madview.formats import geo as geo_fmt
from madview.formats import mad as mad_fmt
from madview.ship import load_ship

R1 = resources.assets_dir() / "ships" / "R1"


def copy_ship(name: str, root: Path, rename=lambda s: s) -> Path:
    """Copy ``R1/<name>.shp/.lod/.mad`` and ``R1/<name>/...`` under ``root``, each path component
    passed through ``rename``; returns the copied .shp."""
    race = root / rename("R1")
    race.mkdir(parents=True, exist_ok=True)
    for ext in (".shp", ".lod", ".mad"):
        src = R1 / f"{name}{ext}"
        if src.exists():
            shutil.copyfile(src, race / rename(src.name))
    for src in sorted((R1 / name).rglob("*")):
        rel = src.relative_to(R1)
        dst = race.joinpath(*(rename(p) for p in rel.parts))
        if src.is_dir():
            dst.mkdir(parents=True, exist_ok=True)
        else:
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
    return race / rename(f"{name}.shp")


def codes(ship, code=None):
    return [f for f in ship.findings if code is None or f.code == code]


@pytest.fixture(scope="module")
def kestrel():
    return load_ship(R1 / "Kestrel.shp")


# --------------------------------------------------------------------------- the demo ships


def test_kestrel_loads_whole(kestrel):
    s = kestrel
    assert s.name == "Kestrel"
    assert s.shp is not None and s.lod is not None and s.mad is not None
    assert s.objects == ["Kestrel", "Wing(1)", "Wing(2)"]
    assert s.parents.tolist() == [-1, 0, 0]
    assert s.rest.shape == (3, 4, 4) and s.rest.dtype == np.float32
    assert len(s.lods) == 2 and s.lod_index == 0 and s.geo is s.lods[0]
    # every track binds to the object of the same name
    assert [s.objects[i] for i in s.track_object] == [t.name for t in s.mad.tracks]
    # textures beside the mesh, all found
    assert set(s.textures) == {m.texture for m in s.geo.materials if m.texture}
    assert all(v is not None for v in s.textures.values())
    assert not [f for f in s.findings if f.severity in (ERROR, WARNING)], [str(f) for f in s.findings]
    for role in ("shp", "lod", "geo", "mad"):
        assert role in s.files
    assert Path(s.files["geo"]).parts[-3:] == ("Rl0", "LOD0", "Kestrel.geo")


def test_rest_matrices_are_the_geo_local_matrices(kestrel):
    geo = geo_fmt.read(R1 / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo")
    by_name = {o.name: np.asarray(o.local_matrix, np.float32) for o in geo.objects}
    for i, name in enumerate(kestrel.objects):
        np.testing.assert_array_equal(kestrel.rest[i], by_name[name])


def test_lod_argument_picks_the_level():
    s = load_ship(R1 / "Kestrel.shp", lod=1)
    assert s.lod_index == 1 and s.geo is s.lods[1]
    assert "LOD1" in s.files["geo1"]


def test_halberd_hierarchy_four_levels():
    s = load_ship(R1 / "Halberd.shp")
    depth = []
    for i in range(len(s.objects)):
        d, p = 0, int(s.parents[i])
        while p >= 0:
            assert p < i, "preorder: a parent comes before its children"
            d, p = d + 1, int(s.parents[p])
        depth.append(d)
    assert max(depth) == 3  # Halberd > TurretRing > Turret > Barrel
    assert s.objects[0] == "Halberd"
    barrel = s.objects.index("Barrel(1)")
    chain = []
    p = barrel
    while p >= 0:
        chain.append(s.objects[p])
        p = int(s.parents[p])
    assert chain == ["Barrel(1)", "Turret(1)", "TurretRing(1)", "Halberd"]


# --------------------------------------------------------------------------- case-insensitive paths


def test_every_component_in_another_case(tmp_path, kestrel):
    shp = copy_ship("Kestrel", tmp_path, str.swapcase)
    # r1/kESTREL/rL0/lod0/kESTREL.GEO, hull.LIF ...: nothing on disk is spelled as the files say
    assert (tmp_path / "r1" / "kESTREL" / "rL0" / "lod0" / "kESTREL.GEO").is_file()
    assert (tmp_path / "r1" / "kESTREL" / "rL0" / "lod0" / "hull.LIF").is_file()
    assert not (tmp_path / "R1").exists()
    s = load_ship(shp)
    assert s.objects == kestrel.objects
    np.testing.assert_array_equal(s.rest, kestrel.rest)
    assert len(s.lods) == 2
    assert s.mad is not None and [t.name for t in s.mad.tracks] == ["Wing(1)", "Wing(2)"]
    assert Path(s.files["mad"]).name == "kESTREL.MAD"
    assert Path(s.files["geo"]).name == "kESTREL.GEO"
    assert all(v is not None for v in s.textures.values()), s.texture_files
    assert Path(s.texture_files["Hull"]).name == "hull.LIF"
    assert not [f for f in s.findings if f.severity in (ERROR, WARNING)], [str(f) for f in s.findings]


@pytest.mark.parametrize(
    "mesh0",
    [
        "Kestrel\\Rl0\\LOD0\\Kestrel.geo",  # as shipped: backslashes
        "KESTREL\\rl0\\lod0\\kestrel.GEO",  # backslashes, other case
        "Kestrel/Rl0/LOD0/Kestrel.geo",  # forward slashes
        ".\\Kestrel\\Rl0\\LOD0\\Kestrel.geo",
    ],
)
def test_lod_mesh_paths(tmp_path, mesh0):
    shp = copy_ship("Kestrel", tmp_path)
    lod = shp.with_suffix(".lod")
    text = lod.read_text()
    assert "pMeshFile0 Kestrel\\Rl0\\LOD0\\Kestrel.geo" in text
    lod.write_text(text.replace("Kestrel\\Rl0\\LOD0\\Kestrel.geo", mesh0))
    s = load_ship(shp)
    assert s.lod.levels[0].mesh_file == mesh0
    assert s.objects == ["Kestrel", "Wing(1)", "Wing(2)"]
    assert Path(s.files["geo"]).parts[-3:] == ("Rl0", "LOD0", "Kestrel.geo")


def test_lod_file_with_crlf_and_other_case(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    lod = shp.with_suffix(".lod")
    lod.write_bytes(lod.read_bytes().replace(b"\r\n", b"\n").replace(b"\n", b"\r\n"))
    lod.rename(lod.with_name("KESTREL.LOD"))
    s = load_ship(shp)
    assert Path(s.files["lod"]).name == "KESTREL.LOD"
    assert len(s.lods) == 2


def test_shp_reached_through_data(tmp_path, monkeypatch):
    data = tmp_path / "data"
    copy_ship("Kestrel", data)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    for arg in ("R1/Kestrel.shp", "r1\\kestrel.SHP"):
        s = load_ship(arg, data=[data])
        assert s.objects == ["Kestrel", "Wing(1)", "Wing(2)"]
        assert s.mad is not None
        assert str(data) in s.files["geo"]
        assert all(v is not None for v in s.textures.values())


def test_data_folder_overrides_the_ships_own_mesh(tmp_path):
    """--data comes before the ship's own folder: a mod's mesh wins."""
    base = tmp_path / "base"
    shp = copy_ship("Kestrel", base)
    mod = tmp_path / "mod"
    geo_src = R1 / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo"
    g = geo_fmt.read(geo_src)
    g.objects[0].name = "ModHull"
    dst = mod / "r1" / "kestrel" / "rl0" / "lod0" / "kestrel.geo"
    dst.parent.mkdir(parents=True)
    dst.write_bytes(geo_fmt.write(g))
    s = load_ship(shp, data=[mod])
    assert s.objects[0] == "ModHull"
    assert str(mod) in s.files["geo"]


# --------------------------------------------------------------------------- missing files


def test_missing_mesh_names_what_and_where(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    (tmp_path / "R1" / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo").unlink()
    with pytest.raises(MissingFileError) as ei:
        load_ship(shp)
    msg = str(ei.value)
    assert "\n" not in msg
    assert "R1/Kestrel/Rl0/LOD0/Kestrel.geo" in msg  # what was looked for, with / as on disk
    assert "\\" not in msg  # no game-style backslashes (the file's own value included)
    assert str(tmp_path) in msg  # where
    assert "pMeshFile0" in msg


def test_missing_file_names_the_real_folder_searched(tmp_path, monkeypatch):
    """A ship named relative to the current folder: the message says the folder, not '.'."""
    copy_ship("Kestrel", tmp_path)
    (tmp_path / "R1" / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo").unlink()
    monkeypatch.chdir(tmp_path)
    with pytest.raises(MissingFileError) as ei:
        load_ship("R1/Kestrel.shp")
    msg = str(ei.value)
    assert "(looked" in msg and " in .)" not in msg and "in .;" not in msg
    assert f"in {tmp_path})" in msg or f"in {tmp_path.resolve()})" in msg
    monkeypatch.chdir(tmp_path / "R1")
    with pytest.raises(MissingFileError) as ei:
        load_ship("Nope.shp", data=["."])
    msg = str(ei.value)
    assert "Nope.shp" in msg and "\\" not in msg and "(looked in .)" not in msg
    assert str(tmp_path / "R1") in msg or str((tmp_path / "R1").resolve()) in msg


def test_missing_mesh_on_the_command_line(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    (tmp_path / "R1" / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo").unlink()
    r = subprocess.run(
        [sys.executable, "-m", "madview", "pose", str(shp), "--anim", "Wings_Open"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, r.stderr
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert "Kestrel.geo" in lines[0] and str(tmp_path) in lines[0]


def test_missing_lower_lod_is_a_finding(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    (tmp_path / "R1" / "Kestrel" / "Rl0" / "LOD1" / "Kestrel.geo").unlink()
    s = load_ship(shp)
    assert len(s.lods) == 1
    f = codes(s, "MESH_MISSING")
    assert len(f) == 1 and f[0].severity == ERROR and "pMeshFile1" in f[0].message
    # ... but asking for that level is an error
    with pytest.raises(MissingFileError, match="pMeshFile1"):
        load_ship(shp, lod=1)


def test_missing_lod_file(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    shp.with_suffix(".lod").unlink()
    with pytest.raises(MissingFileError) as ei:
        load_ship(shp)
    assert "R1/Kestrel.lod" in str(ei.value) and "LODFile" in str(ei.value)


def test_missing_texture_is_a_warning(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    (tmp_path / "R1" / "Kestrel" / "Rl0" / "LOD0" / "HULL.lif").unlink()
    s = load_ship(shp)
    assert s.objects == ["Kestrel", "Wing(1)", "Wing(2)"]
    assert s.textures["Hull"] is None
    assert all(v is not None for k, v in s.textures.items() if k != "Hull")
    f = codes(s, "TEXTURE_MISSING")
    assert len(f) == 1 and f[0].severity == WARNING
    assert "'Hull'" in f[0].message and "HULL.lif" in f[0].message


def test_missing_mad_with_bind_animations(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    shp.with_suffix(".mad").unlink()
    s = load_ship(shp)
    assert s.mad is None
    f = codes(s, "MAD_MISSING")
    assert len(f) == 1 and f[0].severity == ERROR and "Kestrel.mad" in f[0].message


def test_mad_without_bind_animations(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    shp.write_text(shp.read_text().replace("BindAnimations TRUE", ""))
    s = load_ship(shp)
    assert s.mad is not None
    assert [f.severity for f in codes(s, "MAD_NOT_BOUND")] == [WARNING]


def test_missing_ship_argument(tmp_path):
    with pytest.raises(MissingFileError):
        load_ship(tmp_path / "Nothing.shp")


def test_wrong_extension(tmp_path):
    p = tmp_path / "ship.txt"
    p.write_text("x")
    with pytest.raises(MadviewError, match="expected a .shp"):
        load_ship(p)


# --------------------------------------------------------------------------- bare files


def test_bare_geo_has_no_animation():
    s = load_ship(R1 / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo")
    assert s.mad is None and s.shp is None
    assert s.objects == ["Kestrel", "Wing(1)", "Wing(2)"]
    assert s.track_object.shape == (0,)
    assert all(v is not None for v in s.textures.values())  # textures beside the mesh
    assert s.findings == []  # objects without tracks are not news


def test_bare_peo(tmp_path):
    g = geo_fmt.read(R1 / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo")
    peo = tmp_path / "race" / "Kestrel.peo"
    peo.parent.mkdir()
    peo.write_bytes(geo_fmt.write(dataclasses.replace(g, identifier="RMF99ba")))
    s = load_ship(peo)
    assert s.geo.identifier == "RMF99ba"
    assert s.objects == ["Kestrel", "Wing(1)", "Wing(2)"]
    assert {f.code for f in s.findings} == {"TEXTURE_MISSING"}  # no .lif files beside it
    assert all(v is None for v in s.textures.values())


def test_bare_mad_is_markers():
    s = load_ship(R1 / "Halberd.mad")
    mad = mad_fmt.read(R1 / "Halberd.mad")
    assert s.markers_only and s.geo is None
    assert s.objects == [t.name for t in mad.tracks]
    assert s.parents.tolist() == [-1] * len(mad.tracks)
    np.testing.assert_array_equal(s.rest, np.tile(np.eye(4, dtype=np.float32), (len(mad.tracks), 1, 1)))
    assert s.track_object.tolist() == list(range(len(mad.tracks)))
    assert not codes(s, "TRACK_UNBOUND")


# --------------------------------------------------------------------------- binding


def _rename_track(shp: Path, old: str, new: str) -> None:
    madp = shp.with_suffix(".mad")
    mad = mad_fmt.read(madp)
    for t in mad.tracks:
        if t.name == old:
            t.name = new
    madp.write_bytes(mad_fmt.write(mad))


def test_track_differing_only_in_case_is_unbound_with_a_hint(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    _rename_track(shp, "Wing(1)", "wing(1)")
    s = load_ship(shp)
    assert s.track_object.tolist() == [-1, 2]
    f = codes(s, "TRACK_UNBOUND")
    assert len(f) == 1
    assert f[0].severity == WARNING  # it takes part in animations
    assert f[0].objects == ["wing(1)"]
    assert "'Wing(1)'" in f[0].message and "case" in f[0].message


def test_track_with_no_object_at_all(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    _rename_track(shp, "Wing(2)", "Antenna")
    s = load_ship(shp)
    assert s.track_object.tolist() == [1, -1]
    (f,) = codes(s, "TRACK_UNBOUND")
    assert "'Antenna'" in f.message and "case" not in f.message


def test_objects_without_tracks_are_not_news(kestrel):
    assert kestrel.track_object.tolist() == [1, 2]  # the hull has no track: it keeps its rest matrix
    assert kestrel.findings == []


# --------------------------------------------------------------------------- findings of the loader, with lines


def _set_bits(shp: Path, name: str, bits: int) -> None:
    madp = shp.with_suffix(".mad")
    mad = mad_fmt.read(madp)
    for t in mad.tracks:
        if t.name == name:
            t.animation_bits = bits
    madp.write_bytes(mad_fmt.write(mad))


@pytest.mark.parametrize("bits", [0, 1 << 4, 1 << 31])
def test_a_track_in_no_animation_does_not_move_its_object(tmp_path, bits):
    shp = copy_ship("Kestrel", tmp_path)
    _set_bits(shp, "Wing(2)", bits)  # bound, but in none of the 4 animations
    s = load_ship(shp)
    assert s.track_object.tolist() == [1, 2]
    rig = Rig.from_ship(s)
    assert not any(rig.binding(i)[2][2] for i in range(len(s.mad.animations)))
    assert rig.binding(0)[2][1]


def test_a_track_in_one_animation_moves_its_object(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    _set_bits(shp, "Wing(2)", 1 << 3)
    s = load_ship(shp)
    rig = Rig.from_ship(s)
    assert [bool(rig.binding(i)[2][2]) for i in range(4)] == [False, False, False, True]


def test_missing_lower_lod_gives_the_pmeshfile_line(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    (tmp_path / "R1" / "Kestrel" / "Rl0" / "LOD1" / "Kestrel.geo").unlink()
    (f,) = codes(load_ship(shp), "MESH_MISSING")
    assert f.file.endswith("Kestrel.lod") and f.line == 11


def test_missing_lod0_mesh_raises_with_a_mesh_missing_finding(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    (tmp_path / "R1" / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo").unlink()
    with pytest.raises(MissingFileError, match=r"Kestrel.lod line 4: pMeshFile0") as e:
        load_ship(shp)
    f = e.value.finding
    assert (f.code, f.severity, f.line) == ("MESH_MISSING", ERROR, 4) and f.file.endswith("Kestrel.lod")


def test_missing_lod_file_carries_the_lodfile_line(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    shp.with_suffix(".lod").unlink()
    with pytest.raises(MissingFileError) as e:
        load_ship(shp)
    f = e.value.finding
    assert (f.code, f.line) == ("FILE_MISSING", 15) and f.file.endswith("Kestrel.shp")


def test_mad_not_bound_gives_the_line_of_the_mad_keys(tmp_path):
    shp = copy_ship("Kestrel", tmp_path)
    shp.write_text(shp.read_text().replace("BindAnimations TRUE", ""))
    (f,) = codes(load_ship(shp), "MAD_NOT_BOUND")
    assert f.line == 19  # MadDockAnims, which the game ignores without BindAnimations
    shp.write_text(shp.read_text().replace("MadDockAnims", "; MadDockAnims").replace("MadStartInfo", "; M"))
    (f,) = codes(load_ship(shp), "MAD_NOT_BOUND")
    assert f.line is None  # nothing in the .shp to point at


def test_ship_loading_reads_every_file_through_the_format_registry(monkeypatch):
    """.shp, .lod, meshes, textures and .mad are read by the formats.FORMATS entries: a format
    registered there in place of one (a new reader) is what load_ship uses."""
    from madview import formats

    seen: list[tuple[str, str]] = []

    class Recording(formats.FileFormat):
        def read(self, source):
            seen.append((self.ext, source.display))
            return super().read(source)

    for ext, f in list(formats.FORMATS.items()):
        monkeypatch.setitem(
            formats.FORMATS, ext, Recording(f.ext, f.kind, f.module_name, f.role, f.description)
        )
    ship = load_ship(R1 / "Kestrel.shp")
    exts = [e for e, _ in seen]
    assert exts[:2] == [".shp", ".lod"] and exts[-1] == ".mad", seen
    assert exts.count(".geo") == len(ship.lods) >= 1 and ".lif" in exts, seen
    assert len(seen) == 3 + len(ship.lods) + sum(1 for t, _ in ship.lod_textures for v in t.values() if v), (
        seen
    )


def test_for_role_picks_the_registered_reader_of_a_role():
    from madview import formats

    assert formats.for_role(formats.MESH, "R1/a.PEO") is formats.FORMATS[".peo"]
    assert formats.for_role(formats.MESH, "R1/a.geo") is formats.FORMATS[".geo"]
    # a LODFile line may name any file: it is read as a LOD all the same
    assert formats.for_role(formats.LOD, "R1/kestrel.txt") is formats.FORMATS[".lod"]
    assert formats.for_role(formats.LOD, "R1/kestrel.mad") is formats.FORMATS[".lod"]
    with pytest.raises(KeyError):
        formats.for_role("sound")
