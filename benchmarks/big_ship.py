"""Big test ships for the benchmarks, made at benchmark time with this project's own writers.

``make_big_ship(out, triangles)`` takes the demo fighter (Kestrel, LOD0, its materials, textures
and clips), splits every triangle into four (shared edge midpoints, so a closed surface keeps
about half a vertex per triangle) until the ship has at least ``triangles`` triangles, cuts
objects that pass GEO's 65,535 vertices into chunks (child objects at identity under the part,
so the clips still move them), and writes ``<out>/R1/Big<N>.shp`` with its .lod/.mad/.geo/.lif
through ``tools.demo_fleet.ship_files`` (the fleet's writer). Nothing here is committed: the
benchmarks call it into a temporary folder.

    python benchmarks/big_ship.py OUT_DIR [TRIANGLES ...]
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

MAX_VERTS = 65535


def _demo():
    from tools import demo_fleet

    return demo_fleet


def subdivide(mesh, count: int | None = None):
    """One 1-to-4 split of the first ``count`` triangles (default all): edge midpoints shared
    between neighbours; the other triangles are kept as they are (after the split ones)."""
    from tools.meshgen import Mesh

    count = len(mesh.tri) if count is None else max(0, min(int(count), len(mesh.tri)))
    keep_tri, keep_uv, keep_mat = mesh.tri[count:], mesh.uv[count:], mesh.mat[count:]
    tri = mesh.tri[:count]
    n = len(mesh.pos)
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])  # (3m, 2)
    key = np.sort(edges, axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    mid = n + inv.reshape(3, -1).T  # (m, 3): midpoints of edges 01, 12, 20
    pos = np.concatenate([mesh.pos, (mesh.pos[uniq[:, 0]] + mesh.pos[uniq[:, 1]]) / 2])
    nrm = None
    if mesh.nrm is not None:
        nm = mesh.nrm[uniq[:, 0]] + mesh.nrm[uniq[:, 1]]
        nm /= np.maximum(np.linalg.norm(nm, axis=1, keepdims=True), 1e-12)
        nrm = np.concatenate([mesh.nrm, nm])
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, bc, ca = mid[:, 0], mid[:, 1], mid[:, 2]
    # a triangle's four children stay together (chunks cut by triangle ranges keep their vertices local)
    new_tri = np.stack(
        [np.stack(t, 1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))], 1
    ).reshape(-1, 3)
    uv = mesh.uv[:count]
    uab, ubc, uca = (uv[:, 0] + uv[:, 1]) / 2, (uv[:, 1] + uv[:, 2]) / 2, (uv[:, 2] + uv[:, 0]) / 2
    new_uv = np.stack(
        [
            np.stack(t, 1)
            for t in ((uv[:, 0], uab, uca), (uab, uv[:, 1], ubc), (uca, ubc, uv[:, 2]), (uab, ubc, uca))
        ],
        1,
    ).reshape(-1, 3, 2)
    return Mesh(
        pos,
        np.concatenate([new_tri, keep_tri]),
        np.concatenate([new_uv, keep_uv]),
        np.concatenate([np.repeat(mesh.mat[:count], 4), keep_mat]),
        nrm,
    )


def _chunks(mesh, limit: int = MAX_VERTS):
    """Split a mesh into pieces of at most ``limit`` vertices (triangles kept in order)."""
    from tools.meshgen import Mesh

    if len(mesh.pos) <= limit:
        return [mesh]
    out, start, m = [], 0, len(mesh.tri)
    step = max(1, limit // 3)
    while start < m:
        end = min(m, start + step)
        # grow the piece while its vertices fit
        while end < m:
            nxt = min(m, end + step)
            if len(np.unique(mesh.tri[start:nxt])) > limit:
                break
            end = nxt
        t = mesh.tri[start:end]
        used, local = np.unique(t, return_inverse=True)
        out.append(
            Mesh(
                mesh.pos[used],
                local.reshape(-1, 3),
                mesh.uv[start:end],
                mesh.mat[start:end],
                None if mesh.nrm is None else mesh.nrm[used],
            )
        )
        start = end
    return out


def big_model(triangles: int):
    demo = _demo()
    base = demo.build_kestrel()
    parts = base.lods[0]
    total = sum(p.mesh.n_tris for p in parts)
    levels = 0
    while total * 4 ** (levels + 1) <= triangles:
        levels += 1
    # the last level splits only part of the triangles, so the ship lands close to ``triangles``
    frac = max(0.0, (triangles / (total * 4**levels) - 1.0) / 3.0)
    name = f"Big{triangles // 1000}k" if triangles < 1_000_000 else f"Big{triangles // 1_000_000}M"
    out_parts = []
    for p in parts:
        m = p.mesh
        for _ in range(levels):
            m = subdivide(m)
        if frac > 0:
            m = subdivide(m, round(frac * m.n_tris))
        pieces = _chunks(m)
        out_parts.append(dataclasses.replace(p, mesh=pieces[0], instance_of=None))
        for j, piece in enumerate(pieces[1:], 1):
            out_parts.append(demo.Part(f"{p.name}_{j}", piece, demo.Pose(), p.name))
    # children after their parents (pre-order is what the GEO writer wants): parts then chunks by owner
    order = []
    for p in out_parts:
        if p.parent is None or p.parent in {q.name for q in order}:
            order.append(p)
    rest = [p for p in out_parts if p not in order]
    order += rest
    shp = [line.replace("Kestrel", name) for line in base.shp_lines]
    # every material smooth (GEO flag 2), as a dense scanned or sculpted mesh is: one vertex per
    # position, about half a vertex per triangle
    mats = [dataclasses.replace(m, flags=m.flags | 2) for m in base.materials]
    return dataclasses.replace(
        base, name=name, lods=[order], lod_ranges=base.lod_ranges[:1], shp_lines=shp, materials=mats
    )


def make_big_ship(out: str | Path, triangles: int) -> Path:
    """Write a ship of at least ``triangles`` triangles under ``out``; returns its .shp path."""
    demo = _demo()
    model = big_model(triangles)
    out = Path(out)
    shp = None
    for rel, data in demo.ship_files(model).items():
        p = out / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
        if rel.endswith(".shp"):
            shp = p
    assert shp is not None
    return shp


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print(__doc__)
        return 2
    out = Path(argv[0])
    for n in [int(a) for a in argv[1:]] or [1_000_000]:
        shp = make_big_ship(out, n)
        print(shp)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
