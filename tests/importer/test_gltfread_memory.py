"""What ``gltfread.load`` keeps: primitives that name the same accessors share one set of
read-only arrays, and ``import`` builds the same objects from them as from distinct ones."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from madview.importer import build, gltfread


def _scene(tmp_path, meshes):
    """A .gltf with one triangle's positions (accessor 0), its indices (accessor 1) and a second
    copy of the positions (accessor 2); ``meshes`` lists each mesh's (POSITION, indices)."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    idx = np.array([0, 1, 2, 0], np.uint16).tobytes()  # padded to 4 bytes
    data = pos + idx + pos
    views = [
        {"buffer": 0, "byteOffset": 0, "byteLength": 36},
        {"buffer": 0, "byteOffset": 36, "byteLength": 6},
        {"buffer": 0, "byteOffset": 44, "byteLength": 36},
    ]
    vec3 = {"componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}
    acc = [
        {"bufferView": 0, **vec3},
        {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
        {"bufferView": 2, **vec3},
    ]
    prims = [{"attributes": {"POSITION": p}, **({"indices": i} if i is not None else {})} for p, i in meshes]
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(meshes)))}],
        "nodes": [{"name": f"N{k}", "mesh": k, "translation": [k, 0, 0]} for k in range(len(meshes))],
        "meshes": [{"primitives": [p]} for p in prims],
        "buffers": [
            {
                "byteLength": len(data),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(),
            }
        ],
        "bufferViews": views,
        "accessors": acc,
    }
    path = tmp_path / "shared.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_primitives_naming_the_same_accessors_share_read_only_arrays(tmp_path):
    path = _scene(tmp_path, [(0, 1), (0, 1), (2, 1), (0, None)])
    s = gltfread.load(path)
    a, b, c, d = (m[0] for m in s.meshes)
    assert a.positions is b.positions and a.triangles is b.triangles
    assert c.positions is not a.positions and np.array_equal(c.positions, a.positions)
    assert d.triangles is not a.triangles and np.array_equal(d.triangles, a.triangles)
    for arr in (a.positions, a.triangles, c.positions, d.triangles):
        assert not arr.flags.writeable
    with pytest.raises(ValueError):
        a.positions[0, 0] = 5.0  # one mesh's edit would move the other's: refused


def test_shared_and_distinct_accessors_import_the_same_objects(tmp_path):
    from madview.formats import geo

    out = {}
    for tag, meshes in (("shared", [(0, 1), (0, 1)]), ("distinct", [(0, 1), (2, 1)])):
        (tmp_path / tag).mkdir()
        path = _scene(tmp_path / tag, meshes)
        res = build.import_scene(path, tmp_path / tag / "out", name="Twin")
        assert res.objects == 2 and res.triangles == 2
        out[tag] = geo.read(tmp_path / tag / "out" / "R1" / "Twin" / "Rl0" / "LOD0" / "Twin.geo")
    assert out["shared"].objects == out["distinct"].objects
    assert [o.name for o in out["shared"].objects] == ["N0", "N1"]
    assert out["shared"].objects[1].local_matrix[:3, 3].tolist() != [0, 0, 0]
