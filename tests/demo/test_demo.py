"""The demo fleet: deterministic, committed, loadable, and authored by the rules of PLAYBACK.md §6."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from madview.formats import geo as geo_fmt
from madview.formats import lif as lif_fmt
from madview.formats import lod as lod_fmt
from madview.formats import mad as mad_fmt
from madview.formats import shp as shp_fmt
from tests import support
from tools import demo_fleet as demo

REPO = Path(__file__).resolve().parents[2]
ASSETS = REPO / "assets" / "ships"
SHIPS = demo.SHIP_NAMES
OPEN_ENDS_ON_REST = ("gun", "dock", "special")  # the door is the other way round


_local = support.spec_local  # PLAYBACK.md §2, written out in the tests


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fleet")
    demo.generate(out)
    return out


class ShipData:
    def __init__(self, root: Path, name: str):
        race = root / demo.RACE
        self.name = name
        self.shp = shp_fmt.read(race / f"{name}.shp")
        self.lod = lod_fmt.read(race / f"{name}.lod")
        self.mad = mad_fmt.read(race / f"{name}.mad")
        self.geo_paths = [race / lv.mesh_file.replace("\\", "/") for lv in self.lod.levels if lv.mesh_file]
        self.geos = [geo_fmt.read(p) for p in self.geo_paths]
        g = self.geos[0]
        self.order = g.preorder()
        self.names = [g.objects[i].name for i in self.order]
        pos = {gi: k for k, gi in enumerate(self.order)}
        self.parents = np.array(
            [pos[g.objects[i].parent] if g.objects[i].parent >= 0 else -1 for i in self.order]
        )
        self.rest = np.stack([g.objects[i].local_matrix for i in self.order]).astype(np.float64)

    def rest_of(self, name: str) -> np.ndarray:
        return self.rest[self.names.index(name)]

    def world(self, local: np.ndarray) -> np.ndarray:
        w = np.zeros_like(local)
        for i, p in enumerate(self.parents):  # pre-order: parents come first
            w[i] = local[i] if p < 0 else w[p] @ local[i]
        return w

    def local_at_key(self, anim_index: int, at_start: bool) -> dict[str, np.ndarray]:
        a = self.mad.animations[anim_index]
        t = np.float32(a.start if at_start else a.end)
        out = {}
        for tr in self.mad.tracks:
            if tr.takes_part(anim_index):
                (k,) = np.flatnonzero(tr.times == t)
                out[tr.name] = _local(tr.values[k])
        return out


@pytest.fixture(scope="module")
def ships(generated) -> dict[str, ShipData]:
    return {n: ShipData(generated, n) for n in SHIPS}


# ----------------------------------------------------------------------------- generator


def test_generator_is_deterministic(tmp_path, generated):
    other = tmp_path / "again"
    demo.generate(other)
    a, b = _tree(generated), _tree(other)
    assert sorted(a) == sorted(b)
    differ = [k for k in a if a[k] != b[k]]
    assert not differ, f"files differ between two runs: {differ}"


def test_committed_assets_match_a_fresh_generation(generated):
    fresh = _tree(generated)
    assert ASSETS.is_dir(), "assets/ships is missing: run `make assets` and commit it"
    committed = {
        k: v
        for k, v in _tree(ASSETS).items()
        if any(k == f"{demo.RACE}/{n}{ext}" for n in SHIPS for ext in (".shp", ".lod", ".mad"))
        or any(k.startswith(f"{demo.RACE}/{n}/") for n in SHIPS)
    }
    missing = sorted(set(fresh) - set(committed))
    extra = sorted(set(committed) - set(fresh))
    stale = sorted(k for k in fresh if k in committed and committed[k] != fresh[k])
    assert not (missing or extra or stale), (
        f"assets/ships is out of date (run `make assets` and commit): missing {missing}, "
        f"not generated any more {extra}, different {stale}"
    )


def test_layout_is_the_games(generated):
    files = set(_tree(generated))
    for n in SHIPS:
        for ext in (".shp", ".lod", ".mad"):
            assert f"R1/{n}{ext}" in files
        assert f"R1/{n}/Rl0/LOD0/{n}.geo" in files
    assert any(f"R1/{n}/Rl0/LOD1/{n}.geo" in files for n in SHIPS), "at least one ship has several LODs"


def test_default_ship_path_is_the_fighter():
    from madview.resources import default_ship_path

    p = default_ship_path()
    assert p.name == "Kestrel.shp" and p.parent.name == "R1"
    assert p.is_file()


# ----------------------------------------------------------------------------- loading


@pytest.mark.parametrize("name", SHIPS)
def test_every_file_reads_cleanly(ships, generated, name):
    s = ships[name]
    assert not s.shp.findings, [str(f) for f in s.shp.findings]
    assert not s.lod.findings, [str(f) for f in s.lod.findings]
    assert not getattr(s.mad, "findings", []), [str(f) for f in s.mad.findings]
    assert s.shp.lod_file == f"{name}.lod" and s.shp.bind_animations
    for g, path in zip(s.geos, s.geo_paths):
        assert not g.findings, [str(f) for f in g.findings]
        assert [o.name for o in g.objects] == [s.geos[0].objects[i].name for i in range(len(g.objects))]
        # every texture sits beside its mesh, named as the game looks for it
        beside = {p.name.lower(): p for p in path.parent.iterdir()}
        for m in g.materials:
            if m.texture:
                p = beside.get(m.texture.upper().lower() + ".lif")
                assert p is not None, f"{path}: texture {m.texture} missing"
                lif = lif_fmt.read(p)
                assert not lif.findings, [str(f) for f in lif.findings]
                assert lif.to_rgba().shape == (lif.height, lif.width, 4)


@pytest.mark.parametrize("name", SHIPS)
def test_ship_loader_opens_it(generated, name):
    from madview.ship import load_ship

    ship = load_ship(generated / "R1" / f"{name}.shp")
    serious = [str(f) for f in ship.findings if f.severity in ("error", "warning")]
    assert not serious
    assert (ship.track_object >= 0).all(), "every track binds to a mesh object"


@pytest.mark.parametrize("name", SHIPS)
def test_meshes_are_good_to_look_at(ships, name):
    s = ships[name]
    g = s.geos[0]
    tris = sum(len(o.polygons) for o in g.objects)
    assert 300 <= tris <= 6000, tris
    flags = [m.flags for m in g.materials]
    assert len(g.materials) >= 4
    assert any(f & 2 for f in flags), "a smooth material"
    assert any(not f & 2 for f in flags), "a flat material"
    assert any(f & 64 for f in flags), "a self-illuminated material"
    assert any(f & 48 for f in flags), "team colour"
    for o in g.objects:
        v = o.vertices
        n = o.normals
        assert (v["normal"] >= o.n_face_normals).all() and (v["normal"] < len(n)).all()
        assert np.allclose(np.linalg.norm(n["n"], axis=1), 1.0, atol=1e-4)
        # vertex normals agree with their faces (no flipped or inside-out parts)
        fn = n["n"][o.polygons["face_normal"]]
        vn = n["n"][v["normal"][o.polygons["v"]]]
        assert np.einsum("pk,pjk->pj", fn, vn).min() > 0.2, o.name
        uv = o.polygons["uv"]
        assert uv.min() >= 0.0 and uv.max() <= 1.0
    # instanced parts carry (n), as in shipped data
    assert any("(" in nm for nm in s.names) or name == "Lantern"
    # rest matrices are pure rotation + translation
    for m in s.rest:
        r = m[:3, :3]
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-6) and np.allclose(m[3], (0, 0, 0, 1))


def test_textures_cover_team_colour_and_alpha(generated):
    lifs = [lif_fmt.read(p) for p in generated.rglob("*.lif")]
    paletted_team = [t for t in lifs if not t.alpha and t.flags & 0x10 and t.flags & 0x20]
    assert paletted_team, "a paletted texture with base and stripe team colour"
    for t in paletted_team:
        assert t.team0.max() > 0 and t.team1.max() > 0
    rgba = [t for t in lifs if t.alpha]
    assert rgba and any((t.data[..., 3] < 255).any() and (t.data[..., 3] > 0).any() for t in rgba)


def test_frigate_hierarchy_is_deep(ships):
    s = ships["Halberd"]
    depth = np.zeros(len(s.names), int)
    for i, p in enumerate(s.parents):
        depth[i] = 0 if p < 0 else depth[p] + 1
    assert depth.max() >= 3
    i = s.names.index("Barrel(1)")
    chain = []
    while i >= 0:
        chain.append(s.names[i])
        i = s.parents[i]
    assert chain == ["Barrel(1)", "Turret(1)", "TurretRing(1)", "Halberd"]


# ----------------------------------------------------------------------------- .shp against .mad


@pytest.mark.parametrize("name", SHIPS)
def test_shp_names_only_animations_the_mad_has(ships, name):
    s = ships[name]
    have = {a.name.lower() for a in s.mad.animations}
    named = []
    for groups in s.shp.anims.values():
        for g in groups.groups:
            named += g
    si = s.shp.start_info
    if si is not None:
        named += [n for n, on in ((si.placed_name, si.placed), (si.built_name, si.built)) if on and n]
    assert named
    missing = [n for n in named if n.lower() not in have]
    assert not missing, f"{name}.shp names {missing}, not in the .mad"


def test_each_ship_shows_its_animation_kind(ships):
    k = ships["Kestrel"].shp
    assert k.anims["dock"].open == ["Wings_Open"] and k.anims["dock"].damaged_open == ["Wings_Open_Damaged"]
    assert k.anims["dock"].damaged_close == ["Wings_Close_Damaged"]
    assert 0 < k.wing_threshold < 1
    assert k.start_info.built and k.start_info.built_name == "Wings_Open" and not k.start_info.placed
    h = ships["Halberd"].shp
    assert h.anims["gun"].damaged_open and h.anims["gun"].damaged_close and 0 < h.gun_threshold < 1
    b = ships["Bastion"].shp
    assert b.anims["door"].open == ["Door_Open"] and b.anims["door"].close == ["Door_Close"]
    lt = ships["Lantern"]
    assert lt.shp.anims["special"].open == ["Dish_Spin"]
    assert lt.mad.animations[lt.mad.find_animation("Dish_Spin")].loop


# ----------------------------------------------------------------------------- authoring rules


@pytest.mark.parametrize("name", SHIPS)
def test_authoring_rules(ships, name):
    mad = ships[name].mad
    anims = mad.animations
    assert 0 < len(anims) <= 32
    names = [a.name for a in anims]
    assert len({n.lower() for n in names}) == len(names) and all(names)
    # windows one frame apart on the timeline, at fps 30
    assert mad.fps == 30.0
    order = sorted(anims, key=lambda a: a.start)
    for a, b in zip(order, order[1:]):
        frames = round(float(a.end) * 30), round(float(b.start) * 30)
        assert frames[1] - frames[0] == 1, (a.name, b.name)
    for a in anims:
        for t in (a.start, a.end):
            assert np.float32(t) == mad_fmt.frame_time(round(t * 30), 30)
    last_end = np.float32(anims[-1].end)
    for tr in mad.tracks:
        t = tr.times
        assert (np.diff(t) > 0).all(), tr.name
        assert t[0] == np.float32(-1.0) and t[-1] == np.float32(last_end + np.float32(1.0))
        assert np.array_equal(tr.values[0], tr.values[1]) and np.array_equal(tr.values[-1], tr.values[-2])
        assert np.abs(tr.tcb).max() <= 1.0
        assert tr.animation_bits, f"{tr.name} takes part in nothing"
        for i, a in enumerate(anims):
            if tr.takes_part(i):
                assert (t == np.float32(a.start)).any(), f"{tr.name}: no key at the start of {a.name}"
                assert (t == np.float32(a.end)).any(), f"{tr.name}: no key at the end of {a.name}"
    # every track binds to an object of every LOD (case-sensitive)
    for g in ships[name].geos:
        objs = {o.name for o in g.objects}
        assert {tr.name for tr in mad.tracks} <= objs


@pytest.mark.parametrize("name", SHIPS)
def test_clips_meet_the_rest_pose(ships, name):
    """Gun/Dock/Special: open ends on rest, close starts on it; the door: open starts, close ends on it."""
    s = ships[name]
    checked = 0
    for kind, groups in s.shp.anims.items():
        opens = groups.open + groups.damaged_open
        closes = groups.close + groups.damaged_close
        for anim_names, open_clip in ((opens, True), (closes, False)):
            for an in anim_names:
                i = s.mad.find_animation(an)
                at_start = (not open_clip) if kind in OPEN_ENDS_ON_REST else open_clip
                keys = s.local_at_key(i, at_start)
                assert keys
                for obj, m in keys.items():
                    err = np.abs(m - s.rest_of(obj)).max()
                    assert err < 1e-6, f"{an} {'starts' if at_start else 'ends'} off rest for {obj} by {err}"
                    checked += 1
                # and the other end is somewhere else (the clip moves something), except a full turn
                other = s.local_at_key(i, not at_start)
                moved = max(np.abs(m - s.rest_of(o)).max() for o, m in other.items())
                assert moved > 1e-3 or s.mad.animations[i].loop
    assert checked


def test_wings_move_in_wings_open(ships):
    s = ships["Kestrel"]
    i = s.mad.find_animation("Wings_Open")
    worlds = []
    for at_start in (True, False):
        local = s.rest.copy()
        for obj, m in s.local_at_key(i, at_start).items():
            local[s.names.index(obj)] = m
        worlds.append(s.world(local))
    for wing in ("Wing(1)", "Wing(2)"):
        k = s.names.index(wing)
        assert np.abs(worlds[0][k] - worlds[1][k]).max() > 0.5
        # folded = wings swung up: the wing's span axis (local y) points mostly up (+x) at the start
        assert abs(worlds[0][k][0, 1]) > 0.9 and abs(worlds[1][k][0, 1]) < 0.1
    # the fuselage does not move
    assert np.array_equal(worlds[0][0], worlds[1][0])


def test_wings_open_with_the_animation_code(ships):
    import madview.anim.pose as pose_mod

    s = ships["Kestrel"]
    rig = pose_mod.Rig(s.mad, s.names, s.parents, s.rest.astype(np.float32))
    i = s.mad.find_animation("Wings_Open")
    a = s.mad.animations[i]
    p0, p1 = rig.pose(i, a.start), rig.pose(i, a.end)
    assert p0.valid.all() and p1.valid.all()
    for wing in ("Wing(1)", "Wing(2)"):
        k = s.names.index(wing)
        assert np.abs(p0.world[k] - p1.world[k]).max() > 0.5
        assert np.abs(p1.local[k] - s.rest[k]).max() < 1e-6
    # the damaged variant jerks: the left wing's swing reverses at least once on the way
    j = s.mad.find_animation("Wings_Open_Damaged")
    d = s.mad.animations[j]
    taus = np.linspace(d.start, d.end, 200)
    k = s.names.index("Wing(2)")
    ups = np.array([rig.pose(j, t).world[k][0, 1] for t in taus])
    steps = np.diff(ups)
    assert (steps > 1e-4).any() and (steps < -1e-4).any()


def test_dish_turns_a_full_circle_per_loop(ships):
    s = ships["Lantern"]
    i = s.mad.find_animation("Dish_Spin")
    a = s.mad.animations[i]
    assert a.loop
    tr = next(t for t in s.mad.tracks if t.name == "Dish")
    k0 = int(np.flatnonzero(tr.times == np.float32(a.start))[0])
    k1 = int(np.flatnonzero(tr.times == np.float32(a.end))[0])
    turn = float(tr.values[k1, 3]) - float(tr.values[k0, 3])
    assert abs(abs(turn) - 2 * math.pi) < 1e-5
    # the dish turns about the mast (x only) and the loop seam matches
    assert np.array_equal(tr.values[k0, [0, 1, 2, 4, 5]], tr.values[k1, [0, 1, 2, 4, 5]])
    assert np.abs(_local(tr.values[k0]) - _local(tr.values[k1])).max() < 1e-6
    # the damaged spin is a full circle too
    j = s.mad.find_animation("Dish_Spin_Damaged")
    d = s.mad.animations[j]
    assert d.loop
    kd0 = int(np.flatnonzero(tr.times == np.float32(d.start))[0])
    kd1 = int(np.flatnonzero(tr.times == np.float32(d.end))[0])
    assert abs(abs(float(tr.values[kd1, 3]) - float(tr.values[kd0, 3])) - 2 * math.pi) < 1e-5


def test_dish_spins_at_constant_speed(ships):
    import madview.anim.tcb as tcb

    s = ships["Lantern"]
    i = s.mad.find_animation("Dish_Spin")
    a = s.mad.animations[i]
    ts = tcb.TrackSet.from_mad(s.mad)
    taus = np.linspace(a.start, a.end, 121)
    values, valid = tcb.evaluate(ts, a.start, taus, i)
    assert valid.all()
    h = values[:, 0, 3].astype(np.float64)
    assert abs((h[-1] - h[0]) - 2 * math.pi) < 1e-5
    speed = np.diff(h) / np.diff(taus)
    assert np.allclose(speed, 2 * math.pi / (a.end - a.start), rtol=1e-3), "no slow-down at the loop seam"


def test_door_opens_outwards(ships):
    s = ships["Bastion"]
    i = s.mad.find_animation("Door_Open")
    end = s.local_at_key(i, at_start=False)
    for door in ("HangarDoor(1)", "HangarDoor(2)"):
        rest = s.rest_of(door)
        # opened, the door's plane has swung from facing forward (+z) to facing up or down
        assert abs(rest[2, 2]) > 0.99 and abs(end[door][2, 2]) < 0.2
