"""Test-side glTF scenes made with pygltflib, and glTF's own sampling rules written independently
of madview.importer (glTF 2.0 spec, "Animation samplers")."""

from __future__ import annotations

import math

import numpy as np
import pygltflib as gl

# glTF frame -> game frame, written from the two frames' definitions (game: x up, y right, z forward;
# glTF: +Y up, +Z forward, so game right = glTF -X)
GLTF_TO_GAME = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def quat(axis, deg):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    h = math.radians(deg) / 2
    return np.array([*(a * math.sin(h)), math.cos(h)])


def qmat(q):
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def slerp(a, b, u):
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = float(np.dot(a, b))
    if d < 0:
        b, d = -b, -d
    if d > 0.9999999:
        q = a + (b - a) * u
    else:
        th = math.acos(d)
        q = (math.sin((1 - u) * th) * a + math.sin(u * th) * b) / math.sin(th)
    return q / np.linalg.norm(q)


def sample(times, values, interp, path, t):
    """One channel at time t. values: (k, w), or (k, 3, w) for CUBICSPLINE."""
    times = np.asarray(times, float)
    if t <= times[0]:
        return values[0][1] if interp == "CUBICSPLINE" else values[0]
    if t >= times[-1]:
        return values[-1][1] if interp == "CUBICSPLINE" else values[-1]
    i = int(np.searchsorted(times, t, side="right") - 1)
    dt = times[i + 1] - times[i]
    u = (t - times[i]) / dt
    if interp == "STEP":
        return values[i]
    if interp == "CUBICSPLINE":
        p0, m0 = values[i][1], values[i][2] * dt
        p1, m1 = values[i + 1][1], values[i + 1][0] * dt
        v = (
            (2 * u**3 - 3 * u**2 + 1) * p0
            + (u**3 - 2 * u**2 + u) * m0
            + (-2 * u**3 + 3 * u**2) * p1
            + (u**3 - u**2) * m1
        )
        return v / np.linalg.norm(v) if path == "rotation" else v
    if path == "rotation":
        return slerp(values[i], values[i + 1], u)
    return values[i] * (1 - u) + values[i + 1] * u


def trs(t, q, s=(1, 1, 1)):
    m = np.eye(4)
    m[:3, :3] = qmat(q) * np.asarray(s, float)[None, :]
    m[:3, 3] = t
    return m


class SceneMaker:
    """Nodes with a small box mesh each, and animations with explicit samplers."""

    def __init__(self):
        self.g = gl.GLTF2(asset=gl.Asset(version="2.0"), scenes=[gl.Scene(nodes=[])], scene=0)
        self.blob = bytearray()
        self.nodes = []  # (name, parent, t, q)
        self.anims = []  # (name, [(node, path, times, values, interp)])
        self.g.materials = [
            gl.Material(
                name="Hull",
                pbrMetallicRoughness=gl.PbrMetallicRoughness(baseColorFactor=[0.8, 0.7, 0.6, 1.0]),
            )
        ]

    def _acc(self, arr, kind, target=None, bounds=False):
        arr = np.ascontiguousarray(arr)
        comp = 5126 if arr.dtype == np.float32 else 5125
        while len(self.blob) % 4:
            self.blob.append(0)
        off = len(self.blob)
        self.blob += arr.tobytes()
        self.g.bufferViews.append(
            gl.BufferView(buffer=0, byteOffset=off, byteLength=arr.nbytes, target=target)
        )
        a = gl.Accessor(
            bufferView=len(self.g.bufferViews) - 1, componentType=comp, count=arr.shape[0], type=kind
        )
        if bounds:
            flat = arr.reshape(arr.shape[0], -1)
            a.min = [float(v) for v in flat.min(0)]
            a.max = [float(v) for v in flat.max(0)]
        self.g.accessors.append(a)
        return len(self.g.accessors) - 1

    def box_mesh(self, size=1.0):
        s = size / 2
        c = np.array([[x, y, z] for x in (-s, s) for y in (-s, s) for z in (-s, s)], np.float32)
        faces = np.array(
            [
                [0, 1, 3],
                [0, 3, 2],
                [4, 6, 7],
                [4, 7, 5],
                [0, 4, 5],
                [0, 5, 1],
                [2, 3, 7],
                [2, 7, 6],
                [0, 2, 6],
                [0, 6, 4],
                [1, 5, 7],
                [1, 7, 3],
            ],
            np.uint32,
        )
        pos = c[faces.reshape(-1)]
        fn = np.cross(pos[1::3] - pos[0::3], pos[2::3] - pos[0::3])
        fn /= np.linalg.norm(fn, axis=1, keepdims=True)
        nrm = np.repeat(fn, 3, axis=0).astype(np.float32)
        uv = np.tile(np.array([[0, 0], [1, 0], [1, 1]], np.float32), (12, 1))
        idx = np.arange(36, dtype=np.uint32)
        prim = gl.Primitive(
            attributes=gl.Attributes(
                POSITION=self._acc(pos, "VEC3", 34962, True),
                NORMAL=self._acc(nrm, "VEC3", 34962),
                TEXCOORD_0=self._acc(uv, "VEC2", 34962),
            ),
            indices=self._acc(idx, "SCALAR", 34963),
            material=0,
        )
        self.g.meshes.append(gl.Mesh(primitives=[prim]))
        return len(self.g.meshes) - 1

    def node(self, name, parent=None, t=(0, 0, 0), q=(0, 0, 0, 1), mesh=True):
        nd = gl.Node(
            name=name, translation=[float(v) for v in t], rotation=[float(v) for v in q], children=[]
        )
        if mesh:
            nd.mesh = self.box_mesh(0.5)
        self.g.nodes.append(nd)
        i = len(self.g.nodes) - 1
        if parent is None:
            self.g.scenes[0].nodes.append(i)
        else:
            self.g.nodes[parent].children.append(i)
        self.nodes.append((name, parent, np.array(t, float), np.array(q, float)))
        return i

    def animation(self, name, channels):
        """channels: (node, path, times, values, interp); CUBICSPLINE values (k, 3, w)."""
        anim = gl.Animation(name=name, channels=[], samplers=[])
        for node, path, times, values, interp in channels:
            v = np.asarray(values, np.float32)
            w = v.shape[-1]
            inp = self._acc(np.asarray(times, np.float32), "SCALAR", bounds=True)
            out = self._acc(v.reshape(-1, w), {3: "VEC3", 4: "VEC4"}[w])
            anim.samplers.append(gl.AnimationSampler(input=inp, output=out, interpolation=interp))
            anim.channels.append(
                gl.AnimationChannel(
                    sampler=len(anim.samplers) - 1, target=gl.AnimationChannelTarget(node=node, path=path)
                )
            )
        self.g.animations.append(anim)
        self.anims.append(
            (name, [(n, p, np.asarray(t, float), np.asarray(v, float), i) for n, p, t, v, i in channels])
        )

    def save(self, path):
        self.g.buffers = [gl.Buffer(byteLength=len(self.blob))]
        self.g.set_binary_blob(bytes(self.blob))
        self.g.save_binary(str(path))
        return path

    def local(self, anim_name, node, t):
        """The glTF's own local matrix of ``node`` at time t of animation ``anim_name``."""
        _, _, tr, q = self.nodes[node]
        sc = np.ones(3)
        for name, chans in self.anims:
            if name != anim_name:
                continue
            for n, path, times, values, interp in chans:
                if n != node:
                    continue
                v = sample(times, values, interp, path, t)
                if path == "translation":
                    tr = v
                elif path == "rotation":
                    q = v
                else:
                    sc = v
        return trs(tr, q, sc)

    def duration(self, anim_name):
        for name, chans in self.anims:
            if name == anim_name:
                return max(float(c[2][-1]) for c in chans)
        raise KeyError(anim_name)
