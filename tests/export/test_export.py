"""madview export: glTF round trip against the game's evaluation, hierarchy, materials, textures, OBJ/STL, CLI.

The round trip reads each exported file back with pygltflib (and trimesh), evaluates every node's
transform from the glTF samplers with this file's own small evaluator (LINEAR: lerp for
translation/scale, glTF's slerp for rotation), composes world matrices down the node tree, turns
them back into the game frame (the inverse of the root node's rotation) and compares them with
``madview.scenario.frames`` — what ``madview pose`` prints.

Tolerances (measured figures in the comments of each test):

* at the sample times: rotation block within 1e-5 (absolute), translation within 1e-5 x the
  extent (the largest |translation| of the objects' world matrices, at least 1): float32 storage
  of quaternions and translations, composed in float64 here and in float32 by the game. Measured
  at every key of the demo fleet: 9e-8 and 6e-8;
* between samples, at 30 keys/s: LINEAR is a chord of the game's spline, so the error is larger
  but bounded (2e-2 rotation, 2e-2 x extent translation; measured 5e-4 to 1.3e-2 on the demo
  Kestrel, whose damaged clips jolt) and shrinks 3.4-4x when the rate doubles (second-order
  convergence to the game's curve).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pygltflib  # noqa: E402
import pytest
import trimesh  # noqa: E402

from madview.cli import main  # noqa: E402
from madview.export.gltf import (  # noqa: E402
    GAME_TO_GLTF,
    ROOT_ROTATION,
    export_gltf,
    sample_times,
    validate_gltf,
    validator_available,
)
from madview.export.mesh import export_pose_mesh  # noqa: E402
from madview.gltfmath import quat_to_matrix  # noqa: E402
from madview.scenario import Scenario, frames  # noqa: E402
from madview.ship import load_ship  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SHIPS_DIR = REPO / "assets" / "ships" / "R1"
SHIPS = ["Kestrel", "Halberd", "Bastion", "Lantern"]

ROT_TOL = 1e-5
TRANS_TOL = 1e-5  # x the ship's extent
BETWEEN_TOL = 2e-2


def _ship_path(name: str) -> Path:
    p = SHIPS_DIR / f"{name}.shp"
    assert p.exists(), f"demo ship {p} missing"
    return p


# ---------------------------------------------------------------------------- a small glTF evaluator


def _accessor(g, blob: bytes, i: int) -> np.ndarray:
    a = g.accessors[i]
    v = g.bufferViews[a.bufferView]
    n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a.type]
    assert a.componentType == 5126
    off = (v.byteOffset or 0) + (a.byteOffset or 0)
    arr = np.frombuffer(blob, np.float32, a.count * n, off).reshape(a.count, n)
    return arr[:, 0] if n == 1 else arr


def _slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    """glTF 2.0's spherical linear interpolation (Appendix: interpolation)."""
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    d = float(np.dot(a, b))
    s = 1.0 if d >= 0 else -1.0
    ang = np.arccos(min(1.0, abs(d)))
    if ang < 1e-9:
        q = (1 - u) * a + s * u * b
    else:
        q = (np.sin(ang * (1 - u)) * a + s * np.sin(ang * u) * b) / np.sin(ang)
    return q / np.linalg.norm(q)


def _sample(times: np.ndarray, values: np.ndarray, t: float, path: str) -> np.ndarray:
    if t <= times[0]:
        return values[0].astype(np.float64)
    if t >= times[-1]:
        return values[-1].astype(np.float64)
    k = int(np.searchsorted(times, t, side="right")) - 1
    u = (t - float(times[k])) / (float(times[k + 1]) - float(times[k]))
    if path == "rotation":
        return _slerp(values[k], values[k + 1], u)
    return (1 - u) * values[k].astype(np.float64) + u * values[k + 1].astype(np.float64)


def _trs(t, q, s) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(np.asarray(q, np.float64)) * np.asarray(s, np.float64)[None, :]
    m[:3, 3] = t
    return m


class GltfEval:
    """Node transforms of a loaded glTF at any time of one of its animations."""

    def __init__(self, g):
        self.g = g
        self.blob = g.binary_blob()
        self.parent = {}
        for i, n in enumerate(g.nodes):
            for c in n.children or []:
                self.parent[c] = i

    def _rest(self, n):
        if n.matrix is not None:
            return np.asarray(n.matrix, np.float64).reshape(4, 4).T
        return n.translation or [0, 0, 0], n.rotation or [0, 0, 0, 1], n.scale or [1, 1, 1]

    def local(self, anim: int | None, t: float) -> list[np.ndarray]:
        trs = [self._rest(n) for n in self.g.nodes]
        trs = [list(x) if isinstance(x, tuple) else x for x in trs]
        if anim is not None:
            a = self.g.animations[anim]
            for ch in a.channels:
                smp = a.samplers[ch.sampler]
                assert smp.interpolation == "LINEAR"
                times = _accessor(self.g, self.blob, smp.input)
                vals = _accessor(self.g, self.blob, smp.output)
                k = {"translation": 0, "rotation": 1, "scale": 2}[ch.target.path]
                node = trs[ch.target.node]
                assert not isinstance(node, np.ndarray), "an animated node must not have a matrix"
                node[k] = _sample(times, vals, t, ch.target.path)
        return [x if isinstance(x, np.ndarray) else _trs(*x) for x in trs]

    def world(self, anim: int | None, t: float) -> list[np.ndarray]:
        loc = self.local(anim, t)
        out: list[np.ndarray | None] = [None] * len(loc)

        def w(i):
            if out[i] is None:
                p = self.parent.get(i)
                out[i] = loc[i] if p is None else w(p) @ loc[i]
            return out[i]

        return [w(i) for i in range(len(loc))]

    def key_times(self, anim: int) -> np.ndarray:
        a = self.g.animations[anim]
        return _accessor(self.g, self.blob, a.samplers[0].input)


def _game_worlds(ev: GltfEval, anim: int | None, t: float, n_obj: int) -> np.ndarray:
    """The glTF's world matrices of the ship's objects (nodes 1..O), back in the game frame."""
    w = ev.world(anim, t)
    back = np.linalg.inv(GAME_TO_GLTF)
    return np.stack([back @ w[p + 1] for p in range(n_obj)])


def _extent(world: np.ndarray) -> float:
    return max(1.0, float(np.abs(world[..., :3, 3]).max()))


# ---------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """{ship name: (ship, path of its .glb, ExportResult)} for the demo fleet, every animation."""
    out = {}
    d = tmp_path_factory.mktemp("glb")
    for name in SHIPS:
        ship = load_ship(_ship_path(name))
        path = d / f"{name}.glb"
        res = export_gltf(ship, path)
        out[name] = (ship, path, res)
    return out


def _load(path: Path):
    return pygltflib.GLTF2().load(str(path))


# ---------------------------------------------------------------------------- round trip


@pytest.mark.parametrize("name", SHIPS)
def test_world_matrices_at_sample_times_match_madview_pose(exported, name):
    ship, path, res = exported[name]
    g = _load(path)
    ev = GltfEval(g)
    assert [a.name for a in g.animations] == [a.name for a in ship.mad.animations]
    worst_r = worst_t = 0.0
    for ai, a in enumerate(g.animations):
        times = ev.key_times(ai)
        assert times[0] == 0.0
        dur = float(np.float32(ship.mad.animations[ai].end) - np.float32(ship.mad.animations[ai].start))
        assert abs(float(times[-1]) - dur) < 1e-6
        pick = sorted(set([0, 1, len(times) // 3, len(times) // 2, len(times) - 2, len(times) - 1]))
        ts = [float(times[k]) for k in pick]
        want = np.stack([f.pose.world for f in frames(ship, Scenario(anim=a.name), ts)]).astype(np.float64)
        ext = _extent(want)
        for k, t in enumerate(ts):
            got = _game_worlds(ev, ai, t, len(ship.objects))
            worst_r = max(worst_r, float(np.abs(got[:, :3, :3] - want[k][:, :3, :3]).max()))
            worst_t = max(worst_t, float(np.abs(got[:, :3, 3] - want[k][:, :3, 3]).max()) / ext)
    # measured at every key of the demo fleet: rotation <= 9e-8, translation <= 6e-8 x extent
    assert worst_r <= ROT_TOL, worst_r
    assert worst_t <= TRANS_TOL, worst_t


@pytest.mark.parametrize("name", ["Kestrel", "Lantern"])
def test_between_samples_linear_follows_the_game_curve(exported, tmp_path, name):
    """Midway between keys: a bounded chord error that shrinks ~4x when the key rate doubles."""
    ship, path, _res = exported[name]
    errs: dict[float, list[float]] = {}
    for fps, p in ((30.0, path), (60.0, tmp_path / f"{name}60.glb")):
        if fps != 30.0:
            export_gltf(ship, p, fps=fps)
        ev = GltfEval(_load(p))
        errs[fps] = []
        for ai in range(len(ev.g.animations)):
            times = ev.key_times(ai).astype(np.float64)
            mids = list((times[:-1] + times[1:]) / 2)
            want = np.stack(
                [f.pose.world for f in frames(ship, Scenario(anim=ev.g.animations[ai].name), mids)]
            )
            ext = _extent(want)
            worst = 0.0
            for k, t in enumerate(mids):
                got = _game_worlds(ev, ai, t, len(ship.objects))
                worst = max(
                    worst,
                    float(np.abs(got[:, :3, :3] - want[k][:, :3, :3]).max()),
                    float(np.abs(got[:, :3, 3] - want[k][:, :3, 3]).max()) / ext,
                )
            errs[fps].append(worst)
    # measured at 30 keys/s: Kestrel 5e-4 (Wings_Open) to 1.3e-2 (Wings_Close_Damaged, a sharp jolt);
    # Lantern below 1e-4. At 60 keys/s each is 3.4x to 4x smaller.
    assert max(errs[30.0]) <= BETWEEN_TOL, errs
    for e30, e60 in zip(errs[30.0], errs[60.0]):
        assert e60 <= e30 / 3 or e30 < 1e-6, errs


@pytest.mark.parametrize("name", SHIPS)
def test_rest_pose_and_untargeted_nodes(exported, name):
    ship, path, _res = exported[name]
    g = _load(path)
    ev = GltfEval(g)
    rest = frames(ship, Scenario(), [0.0])[0].pose.world.astype(np.float64)
    got = _game_worlds(ev, None, 0.0, len(ship.objects))
    assert np.abs(got - rest).max() <= TRANS_TOL * _extent(rest)
    # only the objects an animation moves are targeted; everything else keeps its rest TRS
    for a in g.animations:
        f = frames(ship, Scenario(anim=a.name), [0.0])[0]
        targeted = {ch.target.node - 1 for ch in a.channels}
        assert targeted == set(np.flatnonzero(f.pose.animated).tolist())
        paths = {(ch.target.node, ch.target.path) for ch in a.channels}
        for o in targeted:
            assert (o + 1, "translation") in paths and (o + 1, "rotation") in paths


def test_rotations_keep_sign_continuity(exported):
    ship, path, _res = exported["Lantern"]  # the spinning dish turns through 360 degrees
    g = _load(path)
    ev = GltfEval(g)
    n = 0
    for a in g.animations:
        for ch in a.channels:
            if ch.target.path == "rotation":
                q = _accessor(g, ev.blob, a.samplers[ch.sampler].output).astype(np.float64)
                assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-6)
                assert (np.einsum("ij,ij->i", q[1:], q[:-1]) >= 0).all()
                n += 1
    assert n


# ---------------------------------------------------------------------------- structure


@pytest.mark.parametrize("name", SHIPS)
def test_hierarchy_names_materials_textures(exported, name):
    ship, path, res = exported[name]
    g = _load(path)
    assert g.nodes[0].name == ship.name
    assert g.scenes[g.scene].nodes == [0]
    assert np.allclose(g.nodes[0].rotation, ROOT_ROTATION)
    n_obj = len(ship.objects)
    assert [n.name for n in g.nodes[1 : 1 + n_obj]] == list(ship.objects)
    parent = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}
    for p, par in enumerate(ship.parents):
        assert parent[p + 1] == (int(par) + 1 if par >= 0 else 0)
    # every other mesh level follows under a node of its own, its objects in pre-order below it
    from madview.ship import level_objects

    others = {lv: names for lv, names in level_objects(ship).items() if lv != ship.lod_index}
    assert all(i <= n_obj for i in g.nodes[0].children)
    groups = g.scenes[1].nodes if others else []  # a second scene: viewers show the first one only
    assert len(g.scenes) == 1 + bool(others)
    assert [g.nodes[i].name for i in groups] == [f"{ship.name} LOD{lv}" for lv in sorted(others)]
    for i, lv in zip(groups, sorted(others)):
        assert g.nodes[i].extras == {"homeworld": {"level": lv}}
        assert np.allclose(g.nodes[i].rotation, ROOT_ROTATION)
        assert [n.name for n in g.nodes[i + 1 : i + 1 + len(others[lv])]] == others[lv]
    # every object with triangles has one mesh named after it, with one primitive per material
    from madview.model import SceneData

    sd = SceneData.from_ship(ship)
    with_tris = sorted({m.object for m in sd.meshes})
    assert [i - 1 for i, n in enumerate(g.nodes[: 1 + n_obj]) if n.mesh is not None] == with_tris
    for o in with_tris:
        mesh = g.meshes[g.nodes[o + 1].mesh]
        assert mesh.name == ship.objects[o]
        assert len(mesh.primitives) == len({m.material for m in sd.meshes if m.object == o})
        for pr in mesh.primitives:
            assert pr.attributes.POSITION is not None and pr.attributes.NORMAL is not None
            assert pr.attributes.TEXCOORD_0 is not None
    used = sorted({m.material for m in sd.meshes})  # the shown level's come first
    assert len(g.materials) == res.materials and (len(used) == res.materials or others)
    assert [m.name for m in g.materials[: len(used)]] == [sd.materials[i].name for i in used]
    for gm, i in zip(g.materials, used):
        dm = sd.materials[i]
        assert bool(gm.doubleSided) == dm.two_sided
        assert gm.extras["homeworld"]["flags"] == dm.flags
        assert np.allclose(gm.pbrMetallicRoughness.baseColorFactor[:3], dm.diffuse[:3])
        assert (gm.pbrMetallicRoughness.baseColorTexture is not None) == dm.textured
        if dm.self_illum:
            assert gm.emissiveFactor and max(gm.emissiveFactor) > 0
            assert (gm.emissiveTexture is not None) == dm.textured
        else:
            assert not gm.emissiveFactor or max(gm.emissiveFactor) == 0
    # textures: one embedded PNG per .lif, named after it
    blob = g.binary_blob()
    assert len(g.images) == res.textures and (len(sd.textures) == res.textures or others)
    assert {im.name for im in g.images[: len(sd.textures)]} == set(sd.textures)
    for im in g.images:
        v = g.bufferViews[im.bufferView]
        assert im.mimeType == "image/png"
        assert blob[v.byteOffset : v.byteOffset + 8] == b"\x89PNG\r\n\x1a\n"


def test_textures_carry_the_team_colours(tmp_path):
    import io

    from PIL import Image

    ship = load_ship(_ship_path("Kestrel"))
    imgs = {}
    for tag, (b, s) in {"red": ((255, 0, 0), (0, 255, 0)), "blue": ((0, 0, 255), (255, 255, 0))}.items():
        p = tmp_path / f"{tag}.glb"
        export_gltf(ship, p, base=b, stripe=s)
        g = _load(p)
        blob = g.binary_blob()
        for im in g.images:
            v = g.bufferViews[im.bufferView]
            imgs[(tag, im.name)] = np.asarray(
                Image.open(io.BytesIO(blob[v.byteOffset : v.byteOffset + v.byteLength]))
            )
    from madview.model import team_textures

    team = [n for n, lif in ship.textures.items() if lif is not None and (lif.flags & 0x30)]
    assert team, "the demo Kestrel has team-coloured textures"
    for n in team:
        assert not np.array_equal(imgs[("red", n)], imgs[("blue", n)])
        want = team_textures({n: ship.textures[n]}, (255, 0, 0), (0, 255, 0))[n]
        got = imgs[("red", n)]
        assert np.array_equal(got, want[..., : got.shape[2]])


def test_second_library_trimesh_reads_the_same_scene(exported):
    ship, path, _res = exported["Halberd"]
    scene = trimesh.load(str(path), force="scene")
    rest = frames(ship, Scenario(), [0.0])[0].pose.world.astype(np.float64)
    # trimesh names the node frames after the glTF nodes: the object's world matrix in glTF's frame
    for p, name in enumerate(ship.objects):
        if name not in scene.graph.nodes:
            continue
        m, _ = scene.graph.get(name)
        assert np.abs(m - GAME_TO_GLTF @ rest[p]).max() <= TRANS_TOL * _extent(rest)
    # what trimesh draws is the default scene: the shown level (the others are in a second scene)
    tris = sum(len(scene.geometry[scene.graph[n][1]].faces) for n in scene.graph.nodes_geometry)
    from madview.model import SceneData

    assert tris == SceneData.from_ship(ship).triangle_count


def test_gltf_with_side_files(tmp_path):
    ship = load_ship(_ship_path("Kestrel"))
    out = tmp_path / "k.gltf"
    res = export_gltf(ship, out, anims=["wings_open"])
    names = sorted(p.name for p in res.files)
    assert "k.bin" in names and "k_Hull.png" in names and names[0].endswith((".bin", ".gltf", ".png"))
    doc = json.loads(out.read_text())
    assert doc["buffers"][0]["uri"] == "k.bin"
    assert all("uri" in im and "bufferView" not in im for im in doc["images"])
    g = pygltflib.GLTF2().load(str(out))
    assert [a.name for a in g.animations] == ["Wings_Open"]
    with pytest.warns(UserWarning, match="orphaned"):  # pygltflib's note: the .bin stays on disk
        g.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    ev = GltfEval(g)
    t = float(ev.key_times(0)[10])
    want = frames(ship, Scenario(anim="Wings_Open"), [t])[0].pose.world
    assert np.abs(_game_worlds(ev, 0, t, len(ship.objects)) - want).max() <= TRANS_TOL * _extent(want)
    scene = trimesh.load(str(out), force="scene")
    assert len(scene.geometry) >= 3


def test_fps_and_subset(tmp_path):
    ship = load_ship(_ship_path("Kestrel"))
    res = export_gltf(ship, tmp_path / "k60.glb", anims=["Wings_Close", "WINGS_OPEN"], fps=60)
    assert [a.name for a in res.animations] == ["Wings_Close", "Wings_Open"]
    assert [a.samples for a in res.animations] == [91, 91]  # 1.5 s at 60 keys/s, both ends
    assert list(sample_times(1.5, 30.0)[[0, -1]]) == [0.0, 1.5]
    assert len(sample_times(2.0 + 1 / 90, 30.0)) == 62  # an end between frames is a key of its own
    assert len(sample_times(0.0, 30.0)) == 1


def test_static_pose(tmp_path):
    ship = load_ship(_ship_path("Kestrel"))
    res = export_gltf(ship, tmp_path / "pose.glb", pose=("Wings_Open", 0.75))
    assert res.pose == "Wings_Open@0.75" and not res.animations
    g = _load(tmp_path / "pose.glb")
    assert not g.animations
    want = frames(ship, Scenario(anim="Wings_Open"), [0.75])[0].pose.world
    rest = frames(ship, Scenario(), [0.0])[0].pose.world
    got = _game_worlds(GltfEval(g), None, 0.0, len(ship.objects))
    assert np.abs(got - want).max() <= TRANS_TOL * _extent(want)
    assert np.abs(want - rest).max() > 1e-2  # the pose really differs from rest


def test_bare_mad_exports_empties_with_animations(tmp_path):
    mad = SHIPS_DIR / "Kestrel.mad"
    assert mad.exists(), f"demo {mad} missing"
    ship = load_ship(mad)
    res = export_gltf(ship, tmp_path / "markers.glb")
    g = _load(tmp_path / "markers.glb")
    assert not g.meshes and len(g.nodes) == len(ship.objects) + 1
    assert len(g.animations) == len(ship.mad.animations) == len(res.animations)
    ev = GltfEval(g)
    t = float(ev.key_times(0)[5])
    want = frames(ship, Scenario(anim=g.animations[0].name), [t])[0].pose.world
    assert np.abs(_game_worlds(ev, 0, t, len(ship.objects)) - want).max() <= TRANS_TOL * _extent(want)


def test_shear_is_reported_and_kept_where_possible(tmp_path):
    ship = load_ship(_ship_path("Halberd"))
    f = frames(ship, Scenario(anim="Gun_Open"), [0.0])[0]
    still = int(np.flatnonzero(~f.pose.animated)[-1])
    moving = int(np.flatnonzero(f.pose.animated)[0])
    shear = np.eye(4, dtype=np.float32)
    shear[0, 1] = 0.25
    ship.rest = ship.rest.copy()
    ship.rest[still] = ship.rest[still] @ shear
    ship.rest[moving] = ship.rest[moving] @ shear
    res = export_gltf(ship, tmp_path / "shear.glb")
    text = " ".join(res.warnings)
    assert f"{ship.objects[still]!r}" in text and "exact matrix" in text
    assert f"{ship.objects[moving]!r}" in text and "nearest rotation and scale" in text
    g = _load(tmp_path / "shear.glb")
    assert g.nodes[still + 1].matrix is not None and g.nodes[moving + 1].matrix is None
    rest = frames(ship, Scenario(), [0.0])[0].pose.world
    got = _game_worlds(GltfEval(g), None, 0.0, len(ship.objects))
    assert np.abs(got[still] - rest[still]).max() <= TRANS_TOL * _extent(rest)


def test_rest_scale_is_dropped_while_animated(tmp_path):
    """The animated matrix replaces the rest matrix, scale included (PLAYBACK.md §2): a scale channel."""
    ship = load_ship(_ship_path("Halberd"))
    f = frames(ship, Scenario(anim="Gun_Open"), [0.0])[0]
    moving = int(np.flatnonzero(f.pose.animated)[0])
    ship.rest = ship.rest.copy()
    ship.rest[moving, :3, :3] *= 2.0
    export_gltf(ship, tmp_path / "scaled.glb", anims=["Gun_Open"])
    g = _load(tmp_path / "scaled.glb")
    assert np.allclose(g.nodes[moving + 1].scale, [2, 2, 2])
    assert (moving + 1, "scale") in {(c.target.node, c.target.path) for c in g.animations[0].channels}
    ev = GltfEval(g)
    rest = frames(ship, Scenario(), [0.0])[0].pose.world
    assert np.abs(_game_worlds(ev, None, 0.0, len(ship.objects)) - rest).max() <= TRANS_TOL * _extent(rest)
    for t in ev.key_times(0)[[0, 7, -1]]:
        want = frames(ship, Scenario(anim="Gun_Open"), [float(t)])[0].pose.world
        got = _game_worlds(ev, 0, float(t), len(ship.objects))
        assert np.abs(got - want).max() <= TRANS_TOL * _extent(want)


def test_lod_choice(tmp_path):
    ship0 = load_ship(_ship_path("Kestrel"))
    ship1 = load_ship(_ship_path("Kestrel"), lod=1)
    assert len(ship0.lods) >= 2, "the demo Kestrel should have two levels of detail"
    r0 = export_gltf(ship0, tmp_path / "l0.glb")
    r1 = export_gltf(ship1, tmp_path / "l1.glb")
    assert r1.triangles < r0.triangles
    assert _load(tmp_path / "l1.glb").extras["homeworld"]["lod"] == 1


# ---------------------------------------------------------------------------- OBJ / STL


def test_obj_and_stl_of_a_pose(tmp_path):
    ship = load_ship(_ship_path("Kestrel"))
    res = export_pose_mesh(ship, tmp_path / "k.obj", pose=("Wings_Open", 0.5))
    assert (tmp_path / "k.mtl").exists() and any(p.suffix == ".png" for p in res.files)
    text = (tmp_path / "k.obj").read_text()
    assert "mtllib k.mtl" in text and "\nvn " in text and "\nvt " in text and "o Wing(1)" in text
    scene = trimesh.load(str(tmp_path / "k.obj"), force="scene")
    from madview.model import SceneData

    sd = SceneData.from_ship(ship)
    assert sum(len(g.faces) for g in scene.geometry.values()) == sd.triangle_count
    # the vertices are the posed triangles, in glTF's frame
    world = frames(ship, Scenario(anim="Wings_Open"), [0.5])[0].pose.world.astype(np.float64)
    pts = np.concatenate(
        [
            (GAME_TO_GLTF @ world[m.object] @ np.c_[m.positions, np.ones(m.count)].T).T[:, :3]
            for m in sd.meshes
        ]
    )
    got = np.concatenate([g.vertices for g in scene.geometry.values()])
    assert np.allclose(got.min(0), pts.min(0), atol=1e-4) and np.allclose(got.max(0), pts.max(0), atol=1e-4)
    res = export_pose_mesh(ship, tmp_path / "k.stl")
    assert res.pose == "rest" and res.files == [tmp_path / "k.stl"]
    stl = trimesh.load(str(tmp_path / "k.stl"))
    assert len(stl.faces) == sd.triangle_count


# ---------------------------------------------------------------------------- CLI


def test_cli_export_refuses_to_overwrite(tmp_path, capsys):
    ship = str(_ship_path("Kestrel"))
    out = tmp_path / "k.glb"
    assert main(["export", ship, "-o", str(out)]) == 0
    first = out.read_bytes()
    captured = capsys.readouterr()
    assert "wrote" in captured.out and "animation Wings_Open: 46 keys" in captured.out
    assert main(["export", ship, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already exists" in err[0] and "--force" in err[0]
    assert out.read_bytes() == first
    assert main(["export", ship, "-o", str(out), "--force", "--anim", "Wings_Close", "--fps", "10"]) == 0
    assert [a.name for a in _load(out).animations] == ["Wings_Close"]
    # a .gltf refuses too when one of its side files is there
    (tmp_path / "s.bin").write_bytes(b"x")
    assert main(["export", ship, "-o", str(tmp_path / "s.gltf")]) == 2
    assert "s.bin already exists" in capsys.readouterr().err
    assert not (tmp_path / "s.gltf").exists()


def test_cli_export_errors_are_one_line(tmp_path, capsys):
    ship = str(_ship_path("Kestrel"))
    for args, words in (
        (["-o", str(tmp_path / "a.fbx")], ".glb, .gltf, .obj or .stl"),
        (["-o", str(tmp_path / "a.glb"), "--anim", "Nope"], "no animation 'Nope'"),
        (["-o", str(tmp_path / "a.glb"), "--pose", "Wings_Open"], "ANIM@SECONDS"),
        (["-o", str(tmp_path / "a.stl"), "--anim", "Wings_Open"], "--anim is for glTF"),
        (["-o", str(tmp_path / "a.glb"), "--team-colors", "red"], "--team-colors"),
        (["-o", str(tmp_path / "a.glb"), "--fps", "0"], "--fps"),
        (["-o", str(tmp_path / "nodir" / "a.glb")], "does not exist"),
    ):
        assert main(["export", ship, *args]) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (args, err)


def test_cli_pose_obj(tmp_path, capsys):
    ship = str(_ship_path("Halberd"))
    assert main(["export", ship, "-o", str(tmp_path / "h.obj"), "--pose", "gun_open@1"]) == 0
    assert "pose Gun_Open@1" in capsys.readouterr().out


# ---------------------------------------------------------------------------- Khronos validator


@pytest.mark.linux  # the npm validator, installed by make setup
@pytest.mark.parametrize("name", SHIPS)
def test_khronos_validator_is_clean(exported, name, tmp_path):
    # make setup installs it (npm install -g gltf-validator): missing is a failure, not a skip
    assert validator_available(), "Khronos glTF validator not installed: run make setup (needs node/npm)"
    _ship, path, _res = exported[name]
    rep = validate_gltf(path)
    assert rep.errors == 0 and rep.warnings == 0, rep.summary()
    if name == "Kestrel":
        res = export_gltf(_ship, tmp_path / "k.gltf", validate=True)
        assert res.validation.ok and res.validation.warnings == 0, res.validation.summary()


# ---------------------------------------------------------------------------- f3d


_F3D_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import f3d
    msgs = []
    f3d.Log.set_verbose_level(f3d.Log.WARN)
    f3d.Log.forward(lambda level, text: msgs.append((str(level), text)))
    eng = f3d.Engine.create_egl()
    eng.window.size = (320, 240)
    eng.options["scene.animation.indices"] = [0]
    eng.scene.add(sys.argv[1])
    an = eng.scene.animation
    lo, hi = an.get_time_range()
    out = {"count": an.count(), "names": list(an.get_names()), "range": [lo, hi], "images": []}
    for t in (lo, hi):
        an.load_time(t)
        img = eng.window.render_to_image()
        a = np.frombuffer(bytes(img.content), np.uint8).reshape(img.height, img.width, img.channel_count)
        np.save(sys.argv[2] + f"_{len(out['images'])}.npy", a)
        out["images"].append(sys.argv[2] + f"_{len(out['images'])}.npy")
    out["messages"] = msgs
    print("F3D_RESULT " + json.dumps(out))
    """
)


@pytest.mark.linux  # f3d's EGL engine (Mesa)
def test_f3d_loads_the_export_and_plays_it(exported, tmp_path):
    """f3d (PyPI ``f3d``) loads the .glb headless (EGL) without errors; two animation times differ.

    Run in a child process: f3d's VTK makes its own EGL context, kept apart from any moderngl
    context of this test session.
    """
    # a dev dependency: missing is a failure. Only looked up here: f3d's libraries need their own
    # libssl, which this process may already hold an older one of (asyncio imports ssl, and
    # anyio's pytest plugin imports asyncio); the child process loads f3d itself
    assert importlib.util.find_spec("f3d") is not None, "f3d is not installed (pip install f3d)"

    ship, path, _res = exported["Kestrel"]
    p = subprocess.run(
        [sys.executable, "-c", _F3D_SCRIPT, str(path), str(tmp_path / "frame")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    line = next((ln for ln in p.stdout.splitlines() if ln.startswith("F3D_RESULT ")), None)
    assert p.returncode == 0 and line, p.stderr[-2000:]
    out = json.loads(line[len("F3D_RESULT ") :])
    errors = [m for m in out["messages"] if "ERROR" in m[0].upper()]
    assert not errors, errors
    assert out["count"] == len(ship.mad.animations)
    assert out["names"] == [a.name for a in ship.mad.animations]
    assert out["range"][0] == pytest.approx(0.0) and out["range"][1] == pytest.approx(1.5, abs=1e-5)
    a, b = (np.load(f) for f in out["images"])
    assert a.shape == b.shape and a.std() > 1  # something was drawn
    changed = (np.abs(a.astype(int) - b.astype(int)).max(-1) > 16).mean()
    assert changed > 0.002, changed  # the wings moved


def test_no_stray_files(tmp_path):
    ship = load_ship(_ship_path("Lantern"))
    export_gltf(ship, tmp_path / "l.gltf")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert all(n.startswith("l") for n in names), names  # no temporaries left, all named after the file


def test_obj_textures_are_prefixed_with_the_output_name(tmp_path):
    ship = str(_ship_path("Kestrel"))
    assert main(["export", ship, "-o", str(tmp_path / "a.obj")]) == 0
    assert main(["export", ship, "-o", str(tmp_path / "b.obj"), "--team-colors", "ff0000,00ff00"]) == 0
    a_png = sorted(p.name for p in tmp_path.glob("a_*.png"))
    b_png = sorted(p.name for p in tmp_path.glob("b_*.png"))
    assert a_png and len(a_png) == len(b_png)
    mtl = (tmp_path / "a.mtl").read_text()
    referenced = {ln.split(" ", 1)[1].strip() for ln in mtl.splitlines() if ln.startswith("map_Kd ")}
    assert referenced and referenced <= set(a_png)
    assert "map_Kd b_" not in mtl
    loaded = trimesh.load(tmp_path / "a.obj")
    assert any(
        getattr(g.visual, "material", None) is not None and g.visual.material.image is not None
        for g in loaded.geometry.values()
    )


def test_export_loads_no_gl_and_nothing_of_render(tmp_path):
    """export/ writes its files through madview.safefile: a glTF and an OBJ export import no
    moderngl (nor glfw, imgui) and no module of madview.render."""
    code = textwrap.dedent(
        f"""
        import sys
        import madview.export
        from madview.export.gltf import export_gltf
        from madview.export.mesh import export_pose_mesh
        from madview.ship import load_ship
        ship = load_ship({str(_ship_path("Kestrel"))!r})
        export_gltf(ship, {str(tmp_path / "k.glb")!r})
        export_gltf(ship, {str(tmp_path / "k.gltf")!r})
        export_pose_mesh(ship, {str(tmp_path / "k.obj")!r})
        bad = [m for m in sys.modules if m.split(".")[0] in ("moderngl", "glfw", "imgui_bundle")
               or m == "madview.render" or m.startswith("madview.render.")]
        print("BAD", bad)
        """
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "BAD []" in r.stdout, r.stdout
    assert (tmp_path / "k.glb").stat().st_size > 0 and (tmp_path / "k.obj").stat().st_size > 0
