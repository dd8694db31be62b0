"""A hand-made hostile input for each category of issue 19: linear text parsing with caps, one-line
OS errors, escaped control characters, bounded memory for LZSS and deep hierarchies."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from madview.formats import geo, lzss, shp

ROOT = Path(__file__).resolve().parents[2]


def test_100k_token_shp_line_parses_at_once():
    line = b"MadGunAnims 1, " + b" ".join(b"n%d" % i for i in range(100_000)) + b", 0, 0, 0\n"
    data = b"LODFile a.lod\nBindAnimations 1\n" + line
    t = time.perf_counter()
    s = shp.read(data)
    took = time.perf_counter() - t
    # a hang guard, not a benchmark: the quadratic reading took minutes on this input
    assert took < 10, took
    codes = {f.code for f in s.findings}
    assert "SHP_TOO_MANY_TOKENS" in codes and "SHP_GROUP_EXTRA" in codes
    assert all(len(f.message) < 2000 for f in s.findings)  # a megabyte value is clipped in messages


def test_long_line_and_many_lines_are_capped():
    s = shp.read(b"LODFile a.lod\nmaxhealth " + b"9" * (3 << 20) + b"\n" + b"armour 3\n" * 150_000)
    codes = [f.code for f in s.findings]
    assert "SCRIPT_LONG_LINE" in codes and "SCRIPT_TOO_MANY_LINES" in codes
    assert len(s.script.entries) <= 100_000


def test_esc_bytes_from_a_file_are_escaped(tmp_path, cli):
    ship = tmp_path / "Evil.shp"
    ship.write_bytes(b"LODFile Evil\x1b[2J\rX.lod\nBindAnimations 1\n")
    rc, out, err = cli("render", ship, "-o", tmp_path / "a.png")
    assert rc == 2, err
    assert "\x1b" not in err and "\r" not in err and err.count("\n") == 1
    assert "\\x1b[2J\\r" in err
    rc, out, err = cli("info", ship)
    assert "\x1b" not in out and "\\x1b" in out


@pytest.mark.parametrize(
    "cmd",
    [
        ["info", "{p}.shp"],
        ["check", "{p}.shp"],
        ["pose", "{p}.shp"],
        ["render", "{p}.shp", "-o", "x.png"],
        ["export", "{p}.shp", "-o", "x.glb"],
        ["extract", "{p}.big", "-o", "out"],
        ["info", "--data", "{p}", "R1/A.shp"],
        ["export", "assets/ships/R1/Kestrel.shp", "-o", "{p}.glb"],
        ["extract", "x.big", "-o", "{p}"],
    ],
)
def test_over_long_path_is_one_line_exit_2(tmp_path, cli, cmd):
    long = str(tmp_path / ("n" * 300))
    if "x.big" in cmd:
        from madview.formats.big import write_archive

        (tmp_path / "x.big").write_bytes(write_archive([("R1\\a.txt", b"x")]))
    args = [a.replace("{p}", long).replace("x.big", str(tmp_path / "x.big")) for a in cmd]
    rc, out, err = cli(*args, cwd=ROOT)
    assert rc == 2, (rc, err)
    assert err.count("\n") == 1 and "internal error" not in err and "Traceback" not in err, err


def test_argument_errors_are_one_line_with_a_hint(cli):
    rc, out, err = cli("render", "--bogus")
    assert rc == 2 and err.count("\n") == 1 and "usage:" not in err and "--help" in err, err


def test_permission_and_directory_errors_name_the_path(tmp_path, cli):
    d = tmp_path / "Dir.shp"
    d.mkdir()
    rc, out, err = cli("info", d)
    assert rc == 2 and str(d.name) in err and err.count("\n") == 1


#: the child's own peak resident memory, in MB: VmHWM belongs to the process's memory since its exec
#: (ru_maxrss would also count the forked copy of this big pytest process)
PEAK = """
def peak_mb():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
"""


def _peak_mb(code: str) -> tuple[float, str]:
    code = PEAK + textwrap.dedent(code)
    p = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=900,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert p.returncode == 0, p.stderr
    return float(p.stdout.split()[-1]), p.stdout


@pytest.mark.linux  # the child's peak memory from /proc/self/status
def test_128_mib_lzss_expansion_within_the_memory_bound():
    """Measured with the kernel's resident-memory high-water mark (what ``resource`` reports for a
    process started afresh)."""
    # 8 literals, then matches of 17 zero bytes: a 16 MiB stream that expands to 128 MiB
    mb, out = _peak_mb("""
        from madview.formats import lzss
        k = 986_895
        stream = lzss.pack_tokens([0] * 8)[:9] + lzss.pack_tokens([(1, 17)] * 8)[:17] * k + bytes(2)
        out = lzss.decode(stream, 8 + 136 * k)
        assert len(out) == 8 + 136 * k and out.count(0) == len(out)
        print(peak_mb())
    """)
    bound = 64 + 4 * 128 * 1.048576  # MB: 64 MB + 4 x the largest file (the 128 MiB written)
    assert mb <= bound, f"peak {mb:.0f} MB > {bound:.0f} MB"


def _chain(n: int) -> bytes:
    verts = np.zeros(3, geo.VERTEX_DTYPE)
    verts["pos"] = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    verts["normal"] = [1, 2, 3]
    normals = np.zeros(4, geo.NORMAL_DTYPE)
    normals["n"] = (0, 0, 1)
    polys = np.zeros(1, geo.POLYGON_DTYPE)
    polys["v"] = [(0, 1, 2)]
    m = np.eye(4, dtype=np.float32)
    m[2, 3] = 0.01
    objs = [
        geo.GeoObject(f"P{i}", verts, normals, 1, polys, m, parent=i - 1, child=i + 1 if i + 1 < n else -1)
        for i in range(n)
    ]
    mats = [geo.GeoMaterial("hull", (1, 2, 3, 255), (4, 5, 6, 255), (7, 8, 9, 255), 1.0, None, 0)]
    return geo.write(geo.GeoFile(objs, mats, name="Chain"))


def _command_peak_mb(argv: list[str]) -> float:
    """Peak resident memory (MB) of ``madview ARGV`` run in a fresh process (its stdout dropped)."""
    mb, _ = _peak_mb(f"""
        import io, contextlib
        from madview import cli
        with contextlib.redirect_stdout(io.StringIO()):
            assert cli.main({argv!r}) == 0
        print(peak_mb())
    """)
    return mb


def _within_bound(tmp_path, argv_for, written=()) -> None:
    """Issue 19's bound, 64 MB + 4 x the largest file read or written, on what a command uses for
    its input: its peak on the 20,000-deep chain minus its peak on a one-object chain (the
    interpreter, numpy and madview's modules, and for ``render`` Mesa's context and framebuffers:
    the same for every input; a one-object ``render`` alone peaks at ~160 MB)."""
    small, big = tmp_path / "One.geo", tmp_path / "Chain.geo"
    small.write_bytes(_chain(1))
    if not big.exists():
        big.write_bytes(_chain(20_000))
    base = _command_peak_mb(argv_for(small, "one"))
    mb = _command_peak_mb(argv_for(big, "chain"))
    outs = [f for f in tmp_path.iterdir() if f.name.startswith("chain")]
    largest = max(f.stat().st_size for f in [big, *outs]) / 1e6
    bound = 64 + 4 * largest
    assert mb - base <= bound, f"{argv_for(big, 'chain')[0]}: {mb:.0f} MB - {base:.0f} MB > {bound:.0f} MB"


@pytest.mark.linux  # the child's peak memory from /proc/self/status
def test_20000_deep_chain_info_and_world_matrices(tmp_path, cli):
    p = tmp_path / "Chain.geo"
    p.write_bytes(_chain(20_000))
    _, out = _peak_mb(f"""
        import io, contextlib
        from madview import cli
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert cli.main(["info", {str(p)!r}]) == 0
        text = buf.getvalue()
        assert "[depth 19999] P19999" in text and max(map(len, text.splitlines())) < 200
        print(peak_mb())
    """)
    _within_bound(tmp_path, lambda f, tag: ["info", str(f)])
    from madview.anim.pose import depth_levels, world_matrices

    parents = np.arange(-1, 19_999)
    local = np.tile(np.eye(4, dtype=np.float32), (20_000, 1, 1))
    local[:, 0, 3] = 1
    assert len(depth_levels(parents)) == 19_999
    assert world_matrices(parents, local)[-1, 0, 3] == 20_000


@pytest.mark.linux  # the child's peak memory from /proc/self/status
@pytest.mark.parametrize("command", ["render", "check", "pose"])
def test_20000_deep_chain_render_check_pose_within_the_memory_bound(tmp_path, command):
    if command == "render":
        argv = lambda f, tag: ["render", str(f), "-o", str(tmp_path / f"{tag}.png"), "--force"]  # noqa: E731
    elif command == "check":
        argv = lambda f, tag: ["check", str(f)]  # noqa: E731
    else:
        argv = lambda f, tag: ["pose", str(f), "--time", "0"]  # noqa: E731
    _within_bound(tmp_path, argv)


def _glb_json(path: Path) -> dict:
    import json
    import struct

    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<III", data)
    n, kind = struct.unpack_from("<II", data, 12)
    assert (magic, version, length, kind) == (0x46546C67, 2, len(data), 0x4E4F534A)
    return json.loads(data[20 : 20 + n])


@pytest.mark.linux  # the child's peak memory from /proc/self/status
@pytest.mark.parametrize("ext", [".glb", ".gltf"])
def test_20000_deep_chain_exports_valid_gltf_within_the_memory_bound(tmp_path, ext):
    """``madview export`` writes the glTF itself (no trimesh/pygltflib round trip): a 20,000-deep
    chain took over 300 s before; now it is seconds, and its peak memory is measured like ``info``'s."""
    import json

    from madview.export.gltf import validate_gltf, validator_available

    out = tmp_path / f"chain{ext}"
    _within_bound(tmp_path, lambda f, tag: ["export", str(f), "-o", str(tmp_path / f"{tag}{ext}"), "--force"])
    doc = _glb_json(out) if ext == ".glb" else json.loads(out.read_text())
    nodes = doc["nodes"]
    assert len(nodes) == 20_001 and doc["scenes"][doc["scene"]]["nodes"] == [0]
    # nested, not flat: each node's only child is the next one, down 20,000 levels
    depth, n = 0, 0
    while nodes[n].get("children"):
        assert nodes[n]["children"] == [n + 1]
        n, depth = n + 1, depth + 1
    assert depth == 20_000 and [nd["name"] for nd in nodes[1:3]] == ["P0", "P1"]
    assert all(nd["mesh"] == i for i, nd in enumerate(nodes[1:]))
    assert np.allclose(nodes[20_000]["translation"], [0, 0, 0.01])
    # one part repeated: its vertex data is stored once
    assert len(doc["accessors"]) == 4 and len(doc["meshes"]) == 20_000
    assert validator_available(), "Khronos glTF validator not installed: run make setup (needs node/npm)"
    rep = validate_gltf(out)
    assert rep.errors == 0 and rep.warnings == 0, rep.summary()


@pytest.mark.linux  # the child's peak memory from /proc/self/status
def test_20000_deep_chain_glb_imports_back_within_the_memory_bound(tmp_path):
    """``madview import`` walks the node tree with a stack (it hit Python's recursion limit, exit 3),
    and within issue 19's bound: its peak on the chain's .glb minus its peak on a one-object .glb,
    against 64 MB + 4 x the largest file read or written (it held the glTF's JSON, its scene and
    the .geo objects at once: 113 MB over, bound 86)."""
    from madview.export.gltf import export_gltf
    from madview.ship import load_ship

    for n, stem in ((1, "One"), (20_000, "Chain")):
        (tmp_path / f"{stem}.geo").write_bytes(_chain(n))
        export_gltf(load_ship(tmp_path / f"{stem}.geo"), tmp_path / f"{stem.lower()}.glb")
    base = _command_peak_mb(["import", str(tmp_path / "one.glb"), "-o", str(tmp_path / "one")])
    mb = _command_peak_mb(["import", str(tmp_path / "chain.glb"), "-o", str(tmp_path / "data")])
    files = [tmp_path / "chain.glb", *(f for f in (tmp_path / "data").rglob("*") if f.is_file())]
    largest = max(f.stat().st_size for f in files) / 1e6
    bound = 64 + 4 * largest
    assert mb - base <= bound, f"import: {mb:.0f} MB - {base:.0f} MB > {bound:.0f} MB"
    ship = load_ship(tmp_path / "Chain.geo")
    back = load_ship(tmp_path / "data" / "R1" / "Chain.shp")
    assert list(back.objects) == list(ship.objects)
    assert np.array_equal(np.asarray(back.parents), np.asarray(ship.parents))
    assert np.abs(np.asarray(back.rest) - np.asarray(ship.rest)).max() < 1e-6


@pytest.mark.parametrize(
    "children, roots",
    [([[1], []], [0, 1]), ([[1], [0]], [0])],  # a root that is also a child; a cycle through the root
    ids=["root-is-a-child", "cycle"],
)
def test_import_reaches_a_node_twice_once(tmp_path, cli, children, roots):
    import json

    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": [{"name": n, "children": c} for n, c in zip("AB", children)],
    }
    (tmp_path / "twice.gltf").write_text(json.dumps(doc))
    rc, out, err = cli("import", tmp_path / "twice.gltf", "-o", tmp_path / "data", timeout=60)
    assert rc == 0, err
    assert "is reached twice from the scene's roots: imported once" in err
    assert "2 objects" in out


def test_lzss_streams_across_segments(monkeypatch):
    rng = np.random.default_rng(4)
    data = bytes(rng.integers(0, 3, 50_000).astype(np.uint8)) + rng.bytes(20_000) + bytes(30_000)
    stream = lzss.encode(data)
    monkeypatch.setattr(lzss, "_SEG", 97)
    assert lzss.decode(stream, len(data)) == data


def test_viewer_reload_error_is_one_line_naming_the_path(tmp_path):
    from madview.ui.reload import Reloader

    long = tmp_path / ("n" * 300)

    def load():
        return open(long, "rb")

    r = Reloader(load, [], start=False)
    r._do_load([])
    res = r.poll()
    assert res is not None and str(long) in res.error and "File name too long" in res.error
    assert "\n" not in res.error

    def evil():
        raise ValueError("bad \x1b[2J\rname")

    r = Reloader(evil, [], start=False)
    r._do_load([])
    err = r.poll().error
    assert "\x1b" not in err and "\\x1b[2J\\r" in err


def test_info_json_is_strict_for_an_overflowing_number(tmp_path, cli):
    # found by make fuzz: baseScalar 7777...7 reads as inf in a C float; --json printed Infinity
    p = tmp_path / "Inf.lod"
    p.write_text("baseScalar " + "7" * 60 + "\ntype0 Mesh\npMeshFile0 x.geo\n")
    rc, out, err = cli("info", p, "--json")
    assert rc == 0, err
    import json

    d = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON token {c}"))
    assert d["base_scalar"] is None
