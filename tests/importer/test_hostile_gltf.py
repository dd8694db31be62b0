"""``madview import`` on malformed and hostile glTF (issue 28 items 4 and 5): every problem is one
line naming the JSON path (exit 2), never an internal error; side files are read only when they
are regular files inside the scene's folder, and no further than the byteLength declared."""

from __future__ import annotations

import json
import math
import os
import re
import struct
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

from madview.cli import main
from madview.errors import FormatError
from madview.importer import gltfread
from tests import support

KESTREL = support.DEMO_SHIPS / "Kestrel.shp"


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[dict, bytes]:
    """The demo Kestrel as madview exports it: (its glTF JSON, its binary buffer)."""
    glb = tmp_path_factory.mktemp("kestrel") / "Kestrel.glb"
    assert main(["export", str(KESTREL), "-o", str(glb)]) == 0
    raw = glb.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20 : 20 + n])
    m = struct.unpack_from("<I", raw, 20 + n)[0]
    return doc, raw[28 + n : 28 + n + m]


def write_glb(path: Path, doc: dict, blob: bytes) -> Path:
    js = json.dumps(doc).encode()  # Python writes NaN / Infinity as the tokens its reader takes
    js += b" " * (-len(js) % 4)
    blob = blob + b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(blob), 0x004E4942) + blob
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)
    return path


def _set(doc, where: str, value) -> None:
    """Set the value at a JSON path like ``materials[0].extras.homeworld.specular[0]``."""
    keys: list = []
    for name, idx in re.findall(r"([A-Za-z_]\w*)|\[(\d+)\]", where):
        keys.append(name if name else int(idx))
    obj = doc
    for k in keys[:-1]:
        obj = obj[k]
    obj[keys[-1]] = value


def _import(tmp_path, capsys, path) -> tuple[int, str]:
    rc = main(["import", str(path), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    return rc, err


def _rotation_sampler(doc) -> tuple[int, int]:
    """(animation, sampler) of the first rotation channel."""
    for ai, a in enumerate(doc["animations"]):
        for ch in a["channels"]:
            if ch["target"]["path"] == "rotation":
                return ai, ch["sampler"]
    raise AssertionError("no rotation channel")


def _accessor_like(doc, **fields) -> int:
    return next(i for i, a in enumerate(doc["accessors"]) if all(a.get(k) == v for k, v in fields.items()))


HW = "materials[0].extras.homeworld"

# (id, path, value, the message expected after "Kestrel.glb: ")
CASES = [
    ("specular over 255", f"{HW}.specular[0]", 5126, f"{HW}.specular[0]: 5126 is not 0..255"),
    ("ambient negative", f"{HW}.ambient[1]", -1, f"{HW}.ambient[1]: -1 is not 0..255"),
    ("diffuse NaN", f"{HW}.diffuse[0]", math.nan, f"{HW}.diffuse[0]: nan is not an integer"),
    ("specular inf", f"{HW}.specular[2]", math.inf, f"{HW}.specular[2]: inf is not an integer"),
    ("colour too short", f"{HW}.diffuse", [1, 2], f"{HW}.diffuse: has 2 elements, expected 3 or 4"),
    ("flags 1e12", f"{HW}.flags", 1e12, f"{HW}.flags: 1000000000000.0 is not an integer"),
    ("flags 10**12", f"{HW}.flags", 10**12, f"{HW}.flags: 1000000000000 is not 0..65535"),
    ("mesh 0.5", "nodes[1].mesh", 0.5, "nodes[1].mesh: 0.5 is not an index into meshes"),
    (
        "material 0.5",
        "meshes[0].primitives[0].material",
        0.5,
        "meshes[0].primitives[0].material: 0.5 is not an index into materials",
    ),
    ("count inf", "accessors[1].count", math.inf, "accessors[1].count: inf is not an integer"),
    ("count -1e308", "accessors[1].count", -1e308, "accessors[1].count: -1e+308 is not an integer"),
    ("count -1", "accessors[1].count", -1, "accessors[1].count: -1 is not 1..4294967295"),
    (
        "scene root 2**31",
        "scenes[0].nodes",
        [2147483648],
        "scenes[0].nodes[0]: 2147483648 is not an index into nodes (it has 8)",  # 2 levels, 3 objects each, 2 roots,
    ),
    (
        "1000-element rotation",
        "nodes[2].rotation",
        [0.0] * 1000,
        "nodes[2].rotation: has 1000 elements, expected 4",
    ),
    (
        "translation of 2",
        "nodes[2].translation",
        [1.0, 2.0],
        "nodes[2].translation: has 2 elements, expected 3",
    ),
    ("scale a string", "nodes[2].scale", "big", "nodes[2].scale: 'big' is not a list"),
    ("matrix of 15", "nodes[2].matrix", [0.0] * 15, "nodes[2].matrix: has 15 elements, expected 16"),
    ("asset a string", "asset", "x", "asset: 'x' is not an object"),
    (
        "translation 1e300",
        "nodes[2].translation",
        [1e300, 0.0, 0.0],
        "nodes[2]: 'Wing(1)': its transform is not finite or does not fit in 32-bit floats",
    ),
    (
        "matrix 1e300",
        "nodes[0].matrix",
        [1e300] * 16,
        "nodes[0]: 'Kestrel': its transform is not finite",
    ),
    ("nodes a number", "nodes", 3.5, "nodes: 3.5 is not a list"),
    (
        "NUL in a name",
        "materials[0].name",
        "Hull\0x",
        "materials[0].name: 'Hull\\x00x' holds a NUL character",
    ),
    ("glTF 1.0", "asset.version", "1.0", "asset.version: '1.0': expected 2.0"),
    ("extras ship a number", "extras.homeworld.ship", 7, "extras.homeworld.ship: 7 is not a string"),
    (
        "loop a string",
        "animations[0].extras.homeworld.loop",
        "yes",
        "animations[0].extras.homeworld.loop: 'yes'",
    ),
]


@pytest.mark.parametrize("path,value,expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_malformed_field_is_one_line_naming_its_json_path(exported, tmp_path, capsys, path, value, expected):
    doc, blob = exported
    doc = json.loads(json.dumps(doc))
    _set(doc, path, value)
    rc, err = _import(tmp_path, capsys, write_glb(tmp_path / "Kestrel.glb", doc, blob))
    assert rc == 2, err
    assert err.count("\n") == 1 and "internal error" not in err and "well-formed" not in err, err
    assert err.startswith(f"madview: Kestrel.glb: {expected}"), err
    assert not (tmp_path / "out").exists()  # validated before anything is built or written


def _use_cases(doc) -> list[tuple[str, object, str]]:
    """Accessors whose type or count does not match their use: (id, mutate(doc), expected)."""
    ai, si = _rotation_sampler(doc)
    s = doc["animations"][ai]["samplers"][si]
    vec3 = _accessor_like(doc, type="VEC3", componentType=5126)
    vec2 = _accessor_like(doc, type="VEC2")
    scalar_f = s["input"]
    spath = f"animations[{ai}].samplers[{si}]"
    return [
        (
            "quaternion as VEC3",
            lambda d: _set(d, f"{spath}.output", vec3),
            f"{spath}.output: accessors[{vec3}] is VEC3; rotation (animations[{ai}].channels[",
        ),
        (
            "quaternion count",
            lambda d: _set(d, f"accessors[{s['output']}].count", d["accessors"][s["output"]]["count"] - 1),
            f"{spath}.output: accessors[{s['output']}] has ",
        ),
        (
            "key times as VEC2",
            lambda d: _set(d, f"{spath}.input", vec2),
            f"{spath}.input: accessors[{vec2}] is VEC2; input takes SCALAR",
        ),
        (
            "indices as floats",
            lambda d: _set(d, "meshes[0].primitives[0].indices", scalar_f),
            f"meshes[0].primitives[0].indices: accessors[{scalar_f}] has componentType 5126",
        ),
        (
            "positions as VEC2",
            lambda d: _set(d, "meshes[0].primitives[0].attributes.POSITION", vec2),
            f"meshes[0].primitives[0].attributes.POSITION: accessors[{vec2}] is VEC2; POSITION takes VEC3",
        ),
        (
            "normals of another count",
            lambda d: _set(d, "meshes[0].primitives[0].attributes.NORMAL", 7),
            "meshes[0].primitives[0].attributes.NORMAL: accessors[7] has ",
        ),
        (
            "accessor past its view",
            lambda d: _set(d, "accessors[0].count", 10**6),
            "accessors[0]: 1000000 elements of 4 bytes",
        ),
        (
            "view past its buffer",
            lambda d: _set(d, "bufferViews[0].byteLength", 10**8),
            "bufferViews[0]: ends at byte 100000000, past the end of buffers[0]",
        ),
        (
            "buffer past the BIN chunk",
            lambda d: _set(d, "buffers[0].byteLength", 10**9),
            "buffers[0].byteLength: 1000000000 is more than the .glb's BIN chunk holds",
        ),
        (
            "zeros without a view",
            lambda d: d["accessors"][0].update(bufferView=None, count=10**9),
            "accessors[0].count: 1000000000 SCALAR elements without a bufferView",
        ),
        (
            "two parents",
            lambda d: _set(d, "nodes[2].children", [3]),
            "nodes[2].children[0]: 3 is already a child of nodes[1]",
        ),
        ("sparse", lambda d: _set(d, "accessors[1].sparse", {"count": 1}), "accessors[1].sparse: sparse"),
    ]


def test_accessor_type_and_count_against_their_use(exported, tmp_path, capsys):
    doc0, blob = exported
    for name, mutate, expected in _use_cases(doc0):
        doc = json.loads(json.dumps(doc0))
        mutate(doc)
        rc, err = _import(tmp_path, capsys, write_glb(tmp_path / "Kestrel.glb", doc, blob))
        assert rc == 2, (name, err)
        assert err.count("\n") == 1 and "internal error" not in err, (name, err)
        assert err.startswith(f"madview: Kestrel.glb: {expected}"), (name, err)


def test_values_in_the_buffers_are_checked_as_they_are_decoded(exported, tmp_path, capsys):
    """What the JSON cannot show: an index past the vertices, a NaN key, times going back."""
    doc, blob = exported
    acc = doc["accessors"]
    views = doc["bufferViews"]

    def at(i):  # byte offset of accessor i's first element in the blob
        return (views[acc[i]["bufferView"]].get("byteOffset") or 0) + (acc[i].get("byteOffset") or 0)

    ai, si = _rotation_sampler(doc)
    s = doc["animations"][ai]["samplers"][si]
    cases = [
        (
            at(0),
            struct.pack("<I", 999999),
            "meshes[0].primitives[0].indices: accessors[0] holds vertex index 999999",
        ),
        (at(s["output"]), struct.pack("<f", math.nan), f"animations[{ai}].samplers[{si}].output: accessors["),
        (at(s["input"]) + 4, struct.pack("<f", -5.0), f"animations[{ai}].samplers["),
    ]
    for off, patch, expected in cases:
        b = bytearray(blob)
        b[off : off + len(patch)] = patch
        rc, err = _import(tmp_path, capsys, write_glb(tmp_path / "Kestrel.glb", doc, bytes(b)))
        assert rc == 2 and err.startswith(f"madview: Kestrel.glb: {expected}"), err


# ---------------------------------------------------------------------------- URIs


def _gltf_with_files(folder: Path, doc: dict, blob: bytes, buffer_uri: str = "Kestrel.bin") -> Path:
    """A .gltf whose buffer is the file ``buffer_uri`` (the blob written as Kestrel.bin beside it)."""
    folder.mkdir(parents=True, exist_ok=True)
    doc = json.loads(json.dumps(doc))
    doc["buffers"][0]["uri"] = buffer_uri
    (folder / "Kestrel.bin").write_bytes(blob)
    p = folder / "Kestrel.gltf"
    p.write_text(json.dumps(doc))
    return p


def test_a_buffer_file_beside_the_scene_imports(exported, tmp_path, capsys):
    doc, blob = exported
    rc, err = _import(tmp_path, capsys, _gltf_with_files(tmp_path / "scene", doc, blob))
    assert rc == 0, err


def test_uris_outside_the_scene_folder_are_refused(exported, tmp_path, capsys):
    doc, blob = exported
    outside = tmp_path / "outside.bin"
    outside.write_bytes(blob)  # a good buffer: only where it lies is wrong
    scene = tmp_path / "scene"
    cases = [
        ("../outside.bin", "climbs out of the scene's folder"),
        ("sub/../../outside.bin", "climbs out of the scene's folder"),
        ("..%2Foutside.bin", "climbs out of the scene's folder"),
        (outside.as_posix(), "is an absolute path"),
        ("/dev/zero", "is an absolute path"),
        ("file:///dev/zero", "is not a relative file name"),
        ("C:/Windows/win.ini", "is not a relative file name"),
        ("%00x.bin", "holds a NUL character"),
    ]
    if hasattr(os, "symlink"):
        scene.mkdir(parents=True, exist_ok=True)
        try:
            (scene / "link.bin").symlink_to(outside)
            cases.append(("link.bin", "leads outside the scene's folder (a symbolic link"))
        except OSError:  # Windows without the right to make links
            pass
    for uri, why in cases:
        rc, err = _import(tmp_path, capsys, _gltf_with_files(scene, doc, blob, uri))
        assert rc == 2 and "buffers[0].uri:" in err and why in err, (uri, err)
        assert err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_a_folder_is_not_read_as_a_buffer(exported, tmp_path, capsys):
    doc, blob = exported
    (tmp_path / "scene" / "data").mkdir(parents=True)
    rc, err = _import(tmp_path, capsys, _gltf_with_files(tmp_path / "scene", doc, blob, "data"))
    assert rc == 2 and "buffers[0].uri:" in err, err
    assert "not a regular file" in err or "cannot be read" in err, err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system (Windows)")
def test_a_fifo_is_refused_without_blocking(exported, tmp_path):
    doc, blob = exported
    scene = _gltf_with_files(tmp_path / "scene", doc, blob, "pipe.bin")
    os.mkfifo(scene.parent / "pipe.bin")
    # a subprocess with a timeout: reading the FIFO would block forever (no writer)
    p = subprocess.run(
        [sys.executable, "-m", "madview", "import", str(scene), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=support.ROOT,
    )
    assert p.returncode == 2, p.stderr
    assert "buffers[0].uri: 'pipe.bin' is not a regular file" in p.stderr, p.stderr


def test_reads_no_more_than_the_declared_byte_length(exported, tmp_path):
    """A buffer file 256 MiB long (sparse) whose glTF declares the Kestrel's 100 KB: the bytes
    beyond are never read (Python's allocations stay under 8 MiB)."""
    doc, blob = exported
    scene = _gltf_with_files(tmp_path / "scene", doc, blob)
    with open(scene.parent / "Kestrel.bin", "r+b") as f:
        f.truncate(256 << 20)
    tracemalloc.start()
    try:
        s = gltfread.load(scene)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(s.nodes) == len(doc["nodes"])
    assert peak < 8 << 20, peak


def test_image_uris_follow_the_same_rules(exported, tmp_path):
    """An image's URI outside the folder is not read: a warning, the material drawn in its colour."""
    doc, blob = exported
    doc = json.loads(json.dumps(doc))
    doc["images"][0].pop("bufferView")
    doc["images"][0]["uri"] = "/dev/zero"
    (tmp_path / "evil").mkdir()
    s = gltfread.load(write_glb(tmp_path / "evil" / "Kestrel.glb", doc, blob))
    assert s.images[0].rgba is None
    assert any("images[0].uri: '/dev/zero' is an absolute path" in w for w in s.warnings), s.warnings


def test_data_uris_are_still_read(exported, tmp_path):
    import base64

    doc, blob = exported
    doc = json.loads(json.dumps(doc))
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    p = tmp_path / "Kestrel.gltf"
    p.write_text(json.dumps(doc))
    assert len(gltfread.load(p).nodes) == len(doc["nodes"])


def test_the_api_raises_format_error_with_the_path(exported, tmp_path):
    doc, blob = exported
    doc = json.loads(json.dumps(doc))
    doc["nodes"][1]["mesh"] = 0.5
    with pytest.raises(FormatError) as e:
        gltfread.load(write_glb(tmp_path / "K.glb", doc, blob))
    assert e.value.field == "nodes[1].mesh:" and "0.5 is not an index into meshes" in e.value.message


def test_team_colour_masks_beside_the_scene_follow_the_same_rules(exported, tmp_path):
    """A mask PNG beside the scene is read; one that an image's name leads outside the folder
    to is not (a warning says why)."""
    from PIL import Image

    from madview.formats import lif
    from madview.importer.build import import_scene

    doc, blob = exported
    doc = json.loads(json.dumps(doc))
    scene = tmp_path / "scene"
    scene.mkdir()
    (tmp_path / "masks").mkdir()
    mask = Image.new("RGBA", (8, 8), (255, 255, 255, 255))
    mask.save(scene / "Trim_base.png")
    mask.save(tmp_path / "masks" / "Glow_base.png")
    doc["images"][2]["name"] = "../masks/Glow"
    res = import_scene(write_glb(scene / "Kestrel.glb", doc, blob), tmp_path / "out")
    assert any("team-colour mask: '../masks/Glow_base.png' climbs out" in w for w in res.warnings), (
        res.warnings
    )
    tex = res.out_dir / "R1" / "Kestrel" / "Rl0" / "LOD0"
    assert lif.read((tex / "TRIM.lif").read_bytes()).team0 is not None  # the mask beside it: used
    glow = next(p for p in tex.glob("*.lif") if p.stem.lower().endswith("glow"))
    assert lif.read(glow.read_bytes()).team0 is None


def test_a_name_that_is_not_latin1_is_renamed(exported, tmp_path):
    from madview.formats import geo
    from madview.importer.build import import_scene

    doc, blob = exported
    doc = json.loads(json.dumps(doc))
    doc["materials"][0]["name"] = "Hüll✓"
    res = import_scene(write_glb(tmp_path / "Kestrel.glb", doc, blob), tmp_path / "out")
    assert any("'Hüll✓' is named 'Hüll_'" in w for w in res.warnings), res.warnings
    g = geo.read((res.out_dir / "R1" / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo").read_bytes())
    assert "Hüll_" in [m.name for m in g.materials]


# ---------------------------------------------------------------------------- writes (issue 28 item 8)


@pytest.mark.skipif(not hasattr(os, "symlink"), reason="no symbolic links")
def test_import_does_not_write_through_a_linked_race_folder(exported, tmp_path, capsys):
    """OUT/R1 a link to a folder outside OUT: refused as extract refuses it, nothing written."""
    doc, blob = exported
    outside = tmp_path / "outside"
    outside.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / "R1").symlink_to(outside, target_is_directory=True)
    src = write_glb(tmp_path / "Kestrel.glb", doc, blob)
    rc = main(["import", str(src), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert f"{out / 'R1'} leads outside {out} (a symbolic link)" in err, err
    assert list(outside.iterdir()) == []
    # a link to a folder inside OUT is a folder like any other
    (out / "R1").unlink()
    (out / "real").mkdir()
    (out / "R1").symlink_to(out / "real", target_is_directory=True)
    assert main(["import", str(src), "-o", str(out)]) == 0
    assert (out / "real" / "Kestrel.shp").is_file()


def test_key_times_asking_for_millions_of_frames_are_refused(exported, tmp_path, capsys):
    """A last key time of 1e6 s (or 1e30) would sample 30 million frames: refused at once."""
    doc, blob = exported
    acc, views = doc["accessors"], doc["bufferViews"]
    s = doc["animations"][0]["samplers"][0]
    i = s["input"]
    off = (views[acc[i]["bufferView"]].get("byteOffset") or 0) + (acc[i].get("byteOffset") or 0)
    for t in (1e6, 1e30):
        b = bytearray(blob)
        struct.pack_into("<f", b, off + 4 * (acc[i]["count"] - 1), t)
        rc, err = _import(tmp_path, capsys, write_glb(tmp_path / "Kestrel.glb", doc, bytes(b)))
        assert rc == 2 and err.count("\n") == 1, err
        assert "animations[0] 'Wings_Open': key times 0.." in err and "import takes at most 10,000" in err, (
            err
        )


def test_json_nested_too_deep_is_one_line(tmp_path, capsys):
    p = tmp_path / "deep.gltf"
    p.write_text('{"asset": {"version": "2.0"}, "extras": ' + "[" * 200_000 + "]" * 200_000 + "}")
    rc, err = _import(tmp_path, capsys, p)
    assert rc == 2 and err.count("\n") == 1, err
    assert "deep.gltf: is not a glTF 2.0 file: its JSON nests too deep to parse" in err, err
