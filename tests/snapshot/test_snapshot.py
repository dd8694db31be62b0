"""madview snapshot: SPEC parsing, record, compare (pass, a moved wing, a missing baseline), archives, the CLI.

Renders are small (160x90) and share one headless context per module. These tests FAIL (not
skip) without a GL context, like the project's other render tests.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from madview.errors import MadviewError
from madview.formats import big as big_fmt
from madview.formats import mad as mad_fmt
from madview.qa import snapshot
from madview.qa.imagecompare import compare_images, load_image
from madview.safefile import OutputExistsError
from tests import support

ROOT = Path(__file__).resolve().parents[2]
FLEET = ROOT / "assets" / "ships" / "R1"

SPEC = """
[defaults]
size = "160x90"

[[view]]
name = "kestrel"
ship = "R1/Kestrel.shp"
anim = "Wings_Open"
times = [0, "end"]

[[view]]
name = "kestrel-built"
ship = "R1/Kestrel.shp"
start = "built"
"""


def copy_ship(dst_root: Path, name: str = "Kestrel") -> Path:
    """The demo ship's files (shp, lod, mad, mesh folder) under dst_root/R1/."""
    r1 = dst_root / "R1"
    r1.mkdir(parents=True, exist_ok=True)
    for ext in (".shp", ".lod", ".mad"):
        shutil.copy2(FLEET / f"{name}{ext}", r1 / f"{name}{ext}")
    shutil.copytree(FLEET / name, r1 / name, dirs_exist_ok=True)
    return r1 / f"{name}.shp"


def move_wing(mad_path: Path, track: str = "Wing(1)", pitch: float = -1.0) -> None:
    """Change the first real key (and its padding key) of one wing's track: the folded wing opens a bit."""
    mad = mad_fmt.read(mad_path.read_bytes())
    t = next(t for t in mad.tracks if t.name == track)
    values = np.array(t.values, np.float32)
    assert values[1, 4] != np.float32(pitch)
    values[0:2, 4] = pitch  # p (pitch) of the padding key and the key at t=0
    t.values = values
    mad_path.write_bytes(mad_fmt.write(mad))


@pytest.fixture(scope="module")
def renderer():
    with snapshot.SnapshotRenderer("auto", 4) as r:
        yield r


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """Two copies of the Kestrel with the same SPEC beside each: the original and one with a moved wing."""
    top = tmp_path_factory.mktemp("fleet")
    orig, mod = top / "orig", top / "mod"
    copy_ship(orig)
    shp = copy_ship(mod)
    move_wing(shp.with_suffix(".mad"))
    for d in (orig, mod):
        (d / "spec.toml").write_text(SPEC)
    return orig, mod


@pytest.fixture(scope="module")
def recorded(fleet, renderer, tmp_path_factory):
    orig, _ = fleet
    out = tmp_path_factory.mktemp("rec") / "base"
    res = snapshot.record(snapshot.load_spec(orig / "spec.toml"), out, renderer=renderer)
    return out, res


run_cli = support.run_madview


# ----------------------------------------------------------------------------- record / compare


def test_record_writes_images_manifest_and_contact_sheet(recorded):
    out, res = recorded
    names = sorted(p.name for p in res.images)
    assert names == ["kestrel-0.000s.png", "kestrel-built.png", "kestrel-end.png"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["madview"] and man["backend"] in ("egl", "osmesa") and man["spec"] == "spec.toml"
    assert man["tolerance"] == {"threshold": 16, "max_fraction": 0.0005}
    by_file = {e["file"]: e for e in man["images"]}
    assert set(by_file) == set(names)
    import hashlib

    for name, e in by_file.items():
        assert e["sha256"] == hashlib.sha256((out / name).read_bytes()).hexdigest()
        assert e["size"] == [160, 90] and e["ship"] == "R1/Kestrel.shp" and e["backend"] == man["backend"]
    end = by_file["kestrel-end.png"]
    assert end["view"] == "kestrel" and end["time"] == "end" and end["seconds"] == pytest.approx(1.5)
    assert end["scenario"] == {"label": "Wings_Open", "anim": "Wings_Open"}
    assert by_file["kestrel-built.png"]["scenario"]["start"] == "built"
    assert load_image(out / "kestrel-end.png").shape == (90, 160, 4)
    sheet = load_image(res.contact)
    assert sheet.shape[0] > 90 and sheet.shape[1] > 3 * 160
    # the wings move between t=0 and the end: the two images differ
    assert not compare_images(load_image(out / "kestrel-0.000s.png"), load_image(out / "kestrel-end.png")).ok


def test_compare_after_record_passes(fleet, recorded, renderer, tmp_path):
    orig, _ = fleet
    out, _ = recorded
    res = snapshot.compare(snapshot.load_spec(orig / "spec.toml"), out, tmp_path / "fail", renderer=renderer)
    assert res.ok, snapshot.format_table(res)
    assert [r.status for r in res.rows] == ["PASS"] * 3
    assert all(r.max_diff == 0 for r in res.rows)  # same driver, same pixels
    assert res.contact is None and not (tmp_path / "fail").exists()  # nothing written when all pass
    table = snapshot.format_table(res)
    assert "all 3 image(s) match" in table and "FAIL" not in table


def _wing_box(ship_dir: Path, size=(160, 90)) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1) of Wing(1) at t=0 in both the original and the moved pose,
    projected with the camera snapshot uses (framed over the whole Wings_Open clip)."""
    from madview.model import SceneData
    from madview.render.camera import OrbitCamera
    from madview.scenario import Scenario, frames
    from madview.ship import load_ship

    sc = Scenario(anim="Wings_Open")
    boxes = []
    cam = None
    for d in ship_dir:
        ship = load_ship(d / "R1" / "Kestrel.shp")
        scene = SceneData.from_ship(ship)
        over = sorted(set(snapshot._clip_samples(ship, sc)) | {0.0, 1.5})
        span = np.stack([f.pose.world for f in frames(ship, sc, over)])
        if cam is None:
            cam = OrbitCamera().frame_bounds(*scene.bounds(span), aspect=size[0] / size[1])
        world = frames(ship, sc, [0.0])[0].pose.world
        i = ship.objects.index("Wing(1)")
        lo, hi = scene.local_bounds[i]
        corners = np.array(
            [[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        clip = (cam.view_projection(size[0] / size[1]) @ (world[i].astype(np.float64) @ corners.T)).T
        ndc = clip[:, :3] / clip[:, 3:4]
        px = (ndc[:, 0] + 1) / 2 * size[0]
        py = (1 - ndc[:, 1]) / 2 * size[1]
        boxes.append((px.min(), py.min(), px.max(), py.max()))
    b = np.array(boxes)
    return (
        int(np.floor(b[:, 0].min())),
        int(np.floor(b[:, 1].min())),
        int(np.ceil(b[:, 2].max())),
        int(np.ceil(b[:, 3].max())),
    )


def test_moved_wing_fails_with_a_diff_around_the_wing(fleet, recorded, renderer, tmp_path):
    orig, mod = fleet
    out, _ = recorded
    fail = tmp_path / "fail"
    res = snapshot.compare(snapshot.load_spec(mod / "spec.toml"), out, fail, renderer=renderer)
    assert not res.ok
    status = {r.file: r.status for r in res.rows}
    # t=0 shows the moved key; the end key is unchanged and the camera (framed over the clip) holds still
    assert status == {"kestrel-0.000s.png": "FAIL", "kestrel-end.png": "PASS", "kestrel-built.png": "FAIL"}
    row = next(r for r in res.rows if r.file == "kestrel-0.000s.png")
    assert row.fraction > 0.0005 and row.max_diff > 16
    for p in (row.actual, row.expected, row.diff):
        assert p is not None and p.is_file() and p.parent == fail
    assert row.diff.name == "kestrel-0.000s.diff.png"
    assert compare_images(
        load_image(row.actual), renderer.render(snapshot.load_spec(mod / "spec.toml").views[0])[0][2]
    ).ok
    diff = load_image(row.diff)
    magenta = (diff[..., 0] == 255) & (diff[..., 1] == 0) & (diff[..., 2] == 255)
    ys, xs = np.nonzero(magenta)
    assert len(xs) > 10
    x0, y0, x1, y1 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
    assert (x1 - x0) * (y1 - y0) < 0.25 * 160 * 90, "the change is local, not the whole image"
    wx0, wy0, wx1, wy1 = _wing_box((orig, mod))
    assert wx0 < x1 and x0 < wx1 and wy0 < y1 and y0 < wy1, "the diff overlaps the wing"
    m = 3  # edge pixels of antialiasing
    inside = (xs >= wx0 - m) & (xs < wx1 + m) & (ys >= wy0 - m) & (ys < wy1 + m)
    assert inside.mean() > 0.95, "the changed pixels lie around the moved wing"
    # the built pose is Wings_Open paused at its start: framed on that clip, its diff is the same
    built = next(r for r in res.rows if r.file == "kestrel-built.png")
    assert np.array_equal(load_image(built.diff), diff)
    # a person's view of it: stored | new | diff for each failure
    assert res.contact == fail / "contact.png"
    sheet = load_image(res.contact)
    assert sheet.shape[1] > 3 * 160 and sheet.shape[0] > 2 * 90
    table = snapshot.format_table(res)
    assert "FAILED: 2 differ of 3 image(s)" in table and str(row.diff) in table
    # fixed again: the next compare passes and removes the old failure files
    res2 = snapshot.compare(snapshot.load_spec(orig / "spec.toml"), out, fail, renderer=renderer)
    assert res2.ok and not row.diff.exists() and not (fail / "contact.png").exists()


def test_missing_baseline_is_a_failure(fleet, recorded, renderer, tmp_path):
    orig, _ = fleet
    out, _ = recorded
    partial = tmp_path / "partial"
    shutil.copytree(out, partial)
    (partial / "kestrel-end.png").unlink()
    res = snapshot.compare(snapshot.load_spec(orig / "spec.toml"), partial, renderer=renderer)
    assert not res.ok
    row = next(r for r in res.rows if r.file == "kestrel-end.png")
    assert row.status == "MISSING" and row.fraction is None
    assert row.actual == partial / "_failures" / "kestrel-end.actual.png" and row.actual.is_file()
    # a failure folder madview makes keeps itself out of version control
    assert (partial / "_failures" / ".gitignore").read_text().splitlines()[-1] == "*"
    table = snapshot.format_table(res)
    assert "MISSING" in table and "1 have no baseline" in table and "PASS" in table


def test_missing_baseline_cli_exit_1(fleet, recorded, tmp_path):
    orig, _ = fleet
    out, _ = recorded
    partial = tmp_path / "partial"
    shutil.copytree(out, partial)
    (partial / "kestrel-built.png").unlink()
    r = run_cli("snapshot", "compare", orig / "spec.toml", partial, "--out", tmp_path / "f")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].split() == ["VIEW", "TIME", "DIFFERING", "MAX", "RESULT"]
    built = next(ln for ln in lines if ln.startswith("kestrel-built"))
    assert "MISSING" in built and "kestrel-built.png" in built
    assert sum("PASS" in ln for ln in lines) == 2
    assert (tmp_path / "f" / "kestrel-built.actual.png").is_file() and (
        tmp_path / "f" / "contact.png"
    ).is_file()
    # and the JSON form
    r = run_cli("snapshot", "compare", orig / "spec.toml", partial, "--out", tmp_path / "f", "--json")
    assert r.returncode == 1
    doc = json.loads(r.stdout)
    assert doc["ok"] is False and [i["status"] for i in doc["images"]].count("MISSING") == 1


def test_no_stored_folder_is_an_error(fleet, renderer, tmp_path):
    orig, _ = fleet
    with pytest.raises(MadviewError, match="no such folder of recorded images"):
        snapshot.compare(snapshot.load_spec(orig / "spec.toml"), tmp_path / "nothing", renderer=renderer)


def test_size_change_fails(fleet, recorded, renderer, tmp_path):
    orig, _ = fleet
    out, _ = recorded
    spec = snapshot.parse_spec(SPEC.replace('"160x90"', '"162x90"'), orig / "spec.toml")
    res = snapshot.compare(spec, out, tmp_path / "f", renderer=renderer)
    assert [r.status for r in res.rows] == ["FAIL"] * 3
    assert "image size 162x90 differs from the baseline's 160x90" in res.rows[0].message


# ----------------------------------------------------------------------------- overwriting


def test_record_refuses_to_overwrite(fleet, renderer, tmp_path):
    orig, _ = fleet
    spec = snapshot.load_spec(orig / "spec.toml")
    out = tmp_path / "o"
    snapshot.record(spec, out, renderer=renderer)
    before = (out / "kestrel-end.png").read_bytes()
    with pytest.raises(OutputExistsError, match=r"already exists \(and \d+ more\); use --force"):
        snapshot.record(spec, out, renderer=renderer)
    # --force rewrites, and drops images that no view makes any more
    fewer = snapshot.parse_spec(SPEC.split('[[view]]\nname = "kestrel-built"')[0], orig / "spec.toml")
    res = snapshot.record(fewer, out, renderer=renderer, force=True)
    assert (out / "kestrel-end.png").read_bytes() == before
    assert res.removed == [out / "kestrel-built.png"] and not (out / "kestrel-built.png").exists()
    assert [e["file"] for e in json.loads((out / "manifest.json").read_text())["images"]] == [
        "kestrel-0.000s.png",
        "kestrel-end.png",
    ]


@pytest.mark.gl  # renders
def test_record_cli_refuses_then_forces(fleet, tmp_path):
    orig, _ = fleet
    out = tmp_path / "cli"
    r = run_cli("snapshot", "record", orig / "spec.toml", "-o", out)
    assert r.returncode == 0, r.stderr
    assert "wrote 3 image(s)" in r.stdout and (out / "contact.png").is_file()
    r = run_cli("snapshot", "record", orig / "spec.toml", "-o", out)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "already exists" in r.stderr and "--force" in r.stderr
    r = run_cli("snapshot", "record", orig / "spec.toml", "-o", out, "--force")
    assert r.returncode == 0, r.stderr
    r = run_cli("snapshot", "compare", orig / "spec.toml", out)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "all 3 image(s) match" in r.stdout


# ----------------------------------------------------------------------------- archives


def test_ship_inside_an_archive(fleet, recorded, renderer, tmp_path):
    orig, _ = fleet
    out, _ = recorded
    files = {}
    for p in (orig / "R1").rglob("*"):
        if p.is_file():
            files[str(p.relative_to(orig)).replace("/", "\\")] = p.read_bytes()
    (tmp_path / "Fleet.big").write_bytes(big_fmt.write_archive(list(files.items())))
    spec_text = SPEC.replace('ship = "R1/Kestrel.shp"', 'ship = "Fleet.big:r1/kestrel.shp"')
    (tmp_path / "spec.toml").write_text(spec_text)
    spec = snapshot.load_spec(tmp_path / "spec.toml")
    assert spec.views[0].ship == f"{tmp_path / 'Fleet.big'}:r1/kestrel.shp"
    # the archive's ship renders the same pixels as the loose one's baselines
    res = snapshot.compare(spec, out, tmp_path / "f", renderer=renderer)
    assert res.ok, snapshot.format_table(res)
    rec = snapshot.record(spec, tmp_path / "rec", renderer=renderer)
    man = json.loads(rec.manifest.read_text())
    assert man["images"][0]["ship"] == "Fleet.big:r1/kestrel.shp"


# ----------------------------------------------------------------------------- the SPEC


def test_example_spec_parses():
    spec = snapshot.load_spec(ROOT / "examples" / "snapshot.toml")
    names = [v.name for v in spec.views]
    assert len(names) == len(set(names)) >= 4
    assert all(Path(v.ship).is_file() for v in spec.views)
    kinds = {v.scenario.label() for v in spec.views}
    assert "Wings_Open" in kinds and "built" in kinds and any(k.startswith("open:gun@0.3") for k in kinds)
    halberd = next(v for v in spec.views if v.name.startswith("halberd"))
    assert (
        halberd.scenario.action == "open"
        and halberd.scenario.kind == "gun"
        and halberd.scenario.health == 0.3
    )
    assert spec.views[0].size == (320, 180) and spec.views[-1].size == (240, 240)
    assert spec.views[0].camera == (-35.0, 25.0, None)
    assert spec.views[0].base == (0xC0, 0xC0, 0xC8) and spec.views[-1].stripe == (0xC0, 0x40, 0x20)


def test_spec_fields_and_defaults(tmp_path):
    copy_ship(tmp_path)
    spec = snapshot.parse_spec(
        """
[defaults]
size = [200, 100]
camera = [10, 20, 30]
health = 0.25
team_colors = ["#fff", "000000"]
backend = "egl"
samples = 0
grid = false
times = [0.5]

[[view]]
name = "a"
ship = "R1/Kestrel.shp"
close = "Dock"

[[view]]
name = "b"
ship = "R1/Kestrel.shp"
anim = "wings_open"
time = "middle"
size = "64x48"
camera = "1,2"
health = 1
grid = true
frame = "times"
""",
        tmp_path / "s.toml",
    )
    assert spec.backend == "egl" and spec.samples == 0
    a, b = spec.views
    assert a.scenario.action == "close" and a.scenario.kind == "dock" and a.scenario.health == 0.25
    assert a.size == (200, 100) and a.camera == (10.0, 20.0, 30.0) and a.grid is False
    assert a.base == (255, 255, 255) and a.stripe == (0, 0, 0)
    assert [s.stem for s in a.shots] == ["a"] and a.shots[0].time == 0.5
    assert b.size == (64, 48) and b.camera == (1.0, 2.0, None) and b.grid is True and b.frame == "times"
    assert b.scenario.anim == "wings_open" and b.shots == [snapshot.Shot("middle", "middle", "b")]


BAD = [
    ("view = 3\n", "view: expected [[view]] tables"),
    ("[defaults]\nsize = '160x90'\n", "no views"),
    ("[[views]]\nname = 'a'\n", "views: unknown key or table (views are [[view]] tables)"),
    (
        "[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nanim = 'X'\nopen = 'gun'\n",
        "view 1 ('a'): open: give one of anim, open, close, start, not both anim and open",
    ),
    ("[[view]]\nship = 'R1/Kestrel.shp'\n", "view 1: name: missing"),
    (
        "[[view]]\nname = 'a b'\nship = 'R1/Kestrel.shp'\n",
        "view 1 ('a b'): name: 'a b' is not a file-name-safe",
    ),
    ("[[view]]\nname = 'contact'\nship = 'R1/Kestrel.shp'\n", "name: 'contact' is reserved"),
    ("[[view]]\nname = 'a'\n", "view 1 ('a'): ship: missing"),
    ("[[view]]\nname = 'a'\nship = 'R1/Nope.shp'\n", "view 1 ('a'): ship: no such file"),
    ("[[view]]\nname = 'a'\nship = 'Nope.big:R1/x.shp'\n", "ship: no such archive"),
    (
        "[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\ntime = -1\n",
        "view 1 ('a'): time: expected seconds >= 0",
    ),
    (
        "[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\ntimes = [1, 1.0]\n",
        "times: time 1.000s is listed twice",
    ),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\ntimes = []\n", "times: expected a non-empty list"),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\ntime = 'later'\n", "time: expected seconds >= 0"),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nsize = '160by90'\n", "view 1 ('a'): size: expected"),
    (
        "[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nsize = [4, 4]\n",
        "size: width and height must be 8..4096",
    ),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\ncamera = '1,100'\n", "camera: elevation 100 is outside"),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\ncamera = 'a,b'\n", "camera: expected"),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nhealth = 2\n", "health: expected a number 0..1, not 2"),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nhealth = true\n", "health: expected a number 0..1"),
    (
        "[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nteam_colors = 'red,blue'\n",
        "team_colors: 'red' is not a hex",
    ),
    (
        "[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nopen = 'hatch'\n",
        "open: expected one of gun, dock, special, door",
    ),
    (
        "[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nstart = 'late'\n",
        "start: expected one of placed, built",
    ),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\ntme = 1\n", "view 1 ('a'): tme: unknown field"),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\nbackend = 'egl'\n", "backend: unknown field"),
    (
        "[defaults]\nbackend = 'vulkan'\n[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\n",
        "[defaults]: backend: expected one of auto, egl, osmesa",
    ),
    ("[defaults]\nsamples = 3\n", "[defaults]: samples: expected one of 0, 1, 2, 4, 8"),
    (
        "[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\n[[view]]\nname = 'A'\nship = 'R1/Kestrel.shp'\n",
        "view 2 ('A'): name: 'A' is already the name of view 1",
    ),
    (
        "[[view]]\nname = 'a-end'\nship = 'R1/Kestrel.shp'\n[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\n"
        "times = [0, 'end']\n",
        "image a-end.png would also be written by view 1",
    ),
    ("[[view]\nname = 'a'\n", "not valid TOML"),
    ("[[view]]\nname = 'a'\nship = 'R1/Kestrel.shp'\ndata = 'nowhere'\n", "data: no such folder or archive"),
]


@pytest.mark.parametrize("text,message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_spec_is_one_clear_line(tmp_path, text, message):
    copy_ship(tmp_path)
    with pytest.raises(snapshot.SpecError) as ei:
        snapshot.parse_spec(text, tmp_path / "bad.toml")
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith(str(tmp_path / "bad.toml") + ": ")
    assert message in msg


@pytest.mark.gl  # renders
def test_bad_spec_cli_one_line_no_traceback(tmp_path):
    copy_ship(tmp_path)
    cases = {
        "syntax.toml": ("[[view]\n", "not valid TOML"),
        "field.toml": (
            "[[view]]\nname = 'k'\nship = 'R1/Kestrel.shp'\nanim = 'Wings_Open'\ntime = 'soon'\n",
            "view 1 ('k'): time:",
        ),
        "anim.toml": ("[[view]]\nname = 'k'\nship = 'R1/Kestrel.shp'\nanim = 'Nope'\n", "view 'k': "),
    }
    for fname, (text, message) in cases.items():
        (tmp_path / fname).write_text(text)
        r = run_cli("snapshot", "record", tmp_path / fname, "-o", tmp_path / "out")
        assert r.returncode == 2, (fname, r.stdout, r.stderr)
        assert "Traceback" not in r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("madview: ") and message in lines[0], lines
        assert fname in lines[0]
    r = run_cli("snapshot", "compare", tmp_path / "absent.toml", tmp_path)
    assert r.returncode == 2 and "no such SPEC file" in r.stderr and "Traceback" not in r.stderr


def test_time_words_follow_the_clip(fleet, renderer):
    orig, _ = fleet
    spec = snapshot.parse_spec(
        '[[view]]\nname = "k"\nship = "R1/Kestrel.shp"\nanim = "Wings_Open"\n'
        'times = ["start", "middle", "end", 9]\nsize = "64x36"\n',
        orig / "s.toml",
    )
    view = spec.views[0]
    assert renderer.times(renderer.ship(view), view) == pytest.approx([0.0, 0.75, 1.5, 9.0])
    assert [s.stem for s in view.shots] == ["k-start", "k-middle", "k-end", "k-9.000s"]
    imgs = renderer.render(view)
    # past the end a non-looping animation holds its last frame: same picture as "end"
    assert compare_images(imgs[2][2], imgs[3][2]).max_diff == 0


# ----------------------------------------------------------------------------- the recorded camera


def swing_wider(mad_path: Path, track: str = "Wing(1)", pitch: float = 0.6) -> None:
    """Open one wing further at the end of Wings_Open (its key at 1.5 s): the clip reaches wider."""
    mad = mad_fmt.read(mad_path.read_bytes())
    t = next(t for t in mad.tracks if t.name == track)
    values = np.array(t.values, np.float32)
    assert list(t.times[:3]) == [-1.0, 0.0, 1.5] and values[2, 4] != np.float32(pitch)
    values[2, 4] = pitch
    t.values = values
    mad_path.write_bytes(mad_fmt.write(mad))


@pytest.fixture(scope="module")
def wider(tmp_path_factory):
    """A Kestrel whose Wing(1) swings wider than the original's, with the same SPEC."""
    top = tmp_path_factory.mktemp("wider")
    shp = copy_ship(top)
    swing_wider(shp.with_suffix(".mad"))
    (top / "spec.toml").write_text(SPEC)
    return top


def _box_of(ship_dirs, obj: str, time: float, cam, size=(160, 90)) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1) of one object of the Kestrel at ``time`` of Wings_Open in every
    ship of ``ship_dirs``, projected with ``cam``."""
    from madview.model import SceneData
    from madview.scenario import Scenario, frames
    from madview.ship import load_ship

    boxes = []
    for d in ship_dirs:
        ship = load_ship(d / "R1" / "Kestrel.shp")
        scene = SceneData.from_ship(ship)
        world = frames(ship, Scenario(anim="Wings_Open"), [time])[0].pose.world
        i = ship.objects.index(obj)
        lo, hi = scene.local_bounds[i]
        corners = np.array(
            [[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        clip = (cam.view_projection(size[0] / size[1]) @ (world[i].astype(np.float64) @ corners.T)).T
        ndc = clip[:, :3] / clip[:, 3:4]
        px = (ndc[:, 0] + 1) / 2 * size[0]
        py = (1 - ndc[:, 1]) / 2 * size[1]
        boxes.append((px.min(), py.min(), px.max(), py.max()))
    b = np.array(boxes)
    return (
        int(np.floor(b[:, 0].min())),
        int(np.floor(b[:, 1].min())),
        int(np.ceil(b[:, 2].max())),
        int(np.ceil(b[:, 3].max())),
    )


def _magenta(path: Path):
    diff = load_image(path)
    ys, xs = np.nonzero((diff[..., 0] == 255) & (diff[..., 1] == 0) & (diff[..., 2] == 255))
    return xs, ys


def test_manifest_keeps_each_views_camera(recorded, renderer, fleet):
    from madview.render.headless import Framing

    out, _ = recorded
    man = json.loads((out / "manifest.json").read_text())
    assert set(man["views"]) == {"kestrel", "kestrel-built"}
    rec = man["views"]["kestrel"]
    assert rec["size"] == [160, 90] and rec["frame"] == "clip" and rec["camera"] is None and rec["lod"] == 0
    assert rec["ship"] == "R1/Kestrel.shp" and rec["scenario"] == {
        "label": "Wings_Open",
        "anim": "Wings_Open",
    }
    f = Framing.from_json(rec["framing"])
    assert set(rec["framing"]) == {"azimuth", "elevation", "distance", "target", "fov_y", "radius", "bounds"}
    view = snapshot.load_spec(fleet[0] / "spec.toml").views[0]
    assert f.same_as(renderer.frame(view))  # exact round trip through JSON
    # rendering with the recorded framing, with an OrbitCamera, or framed anew: the same pixels
    framed = renderer.render(view)
    again = renderer.render(view, f)
    assert all(np.array_equal(a[2], b[2]) for a, b in zip(framed, again))
    ship = renderer.ship(view)
    from madview.scenario import Scenario

    over = sorted(set(snapshot._clip_samples(ship, Scenario(anim="Wings_Open"))) | {0.0, 1.5})
    img = renderer.headless.images(
        ship, Scenario(anim="Wings_Open"), [0.0], size=(160, 90), camera=f.camera, frame_over_times=over
    )[0]
    assert np.array_equal(img, framed[0][2])
    with pytest.raises(ValueError, match="bounds"):
        Framing.from_json({**rec["framing"], "bounds": [1, 2]})
    with pytest.raises(ValueError, match="distance"):
        Framing.from_json({**rec["framing"], "distance": "far"})


def test_wider_swing_diff_stays_around_the_wing(fleet, recorded, wider, renderer, tmp_path):
    """The edit makes the clip reach further, so a fresh framing would move the camera; compare
    uses the recorded camera, and only the moved wing differs."""
    from madview.render.headless import Framing

    orig, _ = fleet
    out, _ = recorded
    spec = snapshot.load_spec(wider / "spec.toml")
    recorded_framing = Framing.from_json(
        json.loads((out / "manifest.json").read_text())["views"]["kestrel"]["framing"]
    )
    assert not renderer.frame(spec.views[0]).same_as(recorded_framing), "the edit changes the fresh framing"

    fail = tmp_path / "fail"
    res = snapshot.compare(spec, out, fail, renderer=renderer)
    status = {r.file: r.status for r in res.rows}
    # t=0 (folded) and the built pose did not change, and with the recorded camera they still match exactly
    assert status == {"kestrel-0.000s.png": "PASS", "kestrel-end.png": "FAIL", "kestrel-built.png": "PASS"}
    assert all(r.max_diff == 0 for r in res.rows if r.ok)
    assert not any("framed anew" in n for n in res.notes)
    row = next(r for r in res.rows if r.file == "kestrel-end.png")
    assert 0.0005 < row.fraction < 0.05, "a small share of the image changed"
    xs, ys = _magenta(row.diff)
    assert len(xs) > 10
    assert len(xs) / (160 * 90) < 0.05
    wx0, wy0, wx1, wy1 = _box_of((orig, wider), "Wing(1)", 1.5, recorded_framing.camera)
    m = 3  # antialiased edges
    inside = (xs >= wx0 - m) & (xs < wx1 + m) & (ys >= wy0 - m) & (ys < wy1 + m)
    assert inside.mean() > 0.95, "the changed pixels lie where the wing is (before and after)"
    assert (wx1 - wx0) * (wy1 - wy0) < 0.3 * 160 * 90

    # framed anew (--reframe) the camera moves and every image differs nearly everywhere: what the
    # recorded camera avoids
    res = snapshot.compare(spec, out, tmp_path / "fail2", renderer=renderer, reframe=True)
    assert [r.status for r in res.rows] == ["FAIL"] * 3
    assert min(r.fraction for r in res.rows) > 0.1


def test_spec_camera_change_frames_anew(fleet, recorded, renderer, tmp_path):
    orig, _ = fleet
    out, _ = recorded
    spec = snapshot.parse_spec(
        SPEC.replace('size = "160x90"', 'size = "160x90"\ncamera = "-30,25"'), orig / "spec.toml"
    )
    res = snapshot.compare(spec, out, tmp_path / "f", renderer=renderer)
    assert not res.ok
    note = next(n for n in res.notes if "framed anew" in n)
    assert "kestrel (its camera changed since it was recorded)" in note
    assert "note: framed anew" in snapshot.format_table(res)


# ----------------------------------------------------------------------------- an unloadable ship


def _two_ships_spec(top: Path) -> Path:
    copy_ship(top)
    copy_ship(top, "Halberd")
    (top / "spec.toml").write_text(SPEC + '\n[[view]]\nname = "halberd"\nship = "R1/Halberd.shp"\n')
    return top / "spec.toml"


def test_unloadable_ship_is_an_error_row_and_the_rest_are_compared(renderer, tmp_path):
    spec_path = _two_ships_spec(tmp_path)
    out = tmp_path / "rec"
    snapshot.record(snapshot.load_spec(spec_path), out, renderer=renderer)
    mad = tmp_path / "R1" / "Kestrel.mad"
    mad.write_bytes(mad.read_bytes()[:200])  # truncated: the .mad cannot be read
    with snapshot.SnapshotRenderer("auto", 4, headless=renderer.headless) as fresh:  # no cached ships
        res = snapshot.compare(snapshot.load_spec(spec_path), out, tmp_path / "f", renderer=fresh)
    assert not res.ok
    assert [(r.file, r.status) for r in res.rows] == [
        ("kestrel-0.000s.png", "ERROR"),
        ("kestrel-end.png", "ERROR"),
        ("kestrel-built.png", "ERROR"),
        ("halberd.png", "PASS"),
    ]
    err = res.rows[0]
    assert "Kestrel.mad" in err.message and "\n" not in err.message and err.fraction is None
    table = snapshot.format_table(res)
    line = next(ln for ln in table.splitlines() if ln.startswith("kestrel-built"))
    assert "ERROR" in line and "Kestrel.mad" in line
    assert "FAILED: 3 could not be rendered of 4 image(s)" in table
    assert res.contact is not None and res.contact.is_file()
    assert res.json()["images"][0]["status"] == "ERROR"


@pytest.mark.gl  # renders
def test_unloadable_ship_cli_exit_1(tmp_path):
    spec_path = _two_ships_spec(tmp_path)
    out = tmp_path / "rec"
    assert run_cli("snapshot", "record", spec_path, "-o", out).returncode == 0
    (tmp_path / "R1" / "Kestrel.mad").write_bytes(b"not a mad file")
    r = run_cli("snapshot", "compare", spec_path, out)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stdout.splitlines()
    errs = [ln for ln in lines if ln.startswith("kestrel")]
    assert len(errs) == 3 and all("ERROR" in ln and "Kestrel.mad" in ln for ln in errs)
    assert any(ln.startswith("halberd") and "PASS" in ln for ln in lines)
    doc = json.loads(run_cli("snapshot", "compare", spec_path, out, "--json").stdout)
    assert [i["status"] for i in doc["images"]] == ["ERROR", "ERROR", "ERROR", "PASS"]


# ----------------------------------------------------------------------------- --view


def test_select_views_globs_and_errors(fleet):
    spec = snapshot.load_spec(fleet[0] / "spec.toml")
    assert [v.name for v in spec.select(None).views] == ["kestrel", "kestrel-built"]
    assert [v.name for v in spec.select(["KESTREL"]).views] == ["kestrel"]
    assert [v.name for v in spec.select(["*-built"]).views] == ["kestrel-built"]
    assert [v.name for v in spec.select(["kestrel-built", "k*"]).views] == ["kestrel", "kestrel-built"]
    with pytest.raises(
        MadviewError,
        match=r"--view 'halberd\*' matches no view of .*spec.toml "
        r"\(its views: kestrel, kestrel-built\)",
    ):
        spec.select(["kestrel", "halberd*"])


def test_record_one_view_keeps_the_others(fleet, wider, renderer, tmp_path):
    orig, _ = fleet
    out = tmp_path / "rec"
    snapshot.record(snapshot.load_spec(orig / "spec.toml"), out, renderer=renderer)
    before = {p.name: p.read_bytes() for p in out.glob("*.png")}
    man0 = json.loads((out / "manifest.json").read_text())
    # re-recording a view that has images needs --force, naming only that view's files
    with pytest.raises(OutputExistsError, match="kestrel-0.000s.png already exists"):
        snapshot.record(snapshot.load_spec(wider / "spec.toml"), out, renderer=renderer, views=["kestrel"])
    res = snapshot.record(
        snapshot.load_spec(wider / "spec.toml"), out, renderer=renderer, views=["kestrel"], force=True
    )
    assert sorted(p.name for p in res.images) == ["kestrel-0.000s.png", "kestrel-end.png"] and not res.removed
    after = {p.name: p.read_bytes() for p in out.glob("*.png")}
    assert after["kestrel-built.png"] == before["kestrel-built.png"]
    assert after["kestrel-end.png"] != before["kestrel-end.png"]
    man = json.loads((out / "manifest.json").read_text())
    assert [e["file"] for e in man["images"]] == [e["file"] for e in man0["images"]]
    assert man["images"][2] == man0["images"][2]  # kestrel-built's entry untouched
    assert man["views"]["kestrel-built"] == man0["views"]["kestrel-built"]
    assert man["views"]["kestrel"]["framing"] != man0["views"]["kestrel"]["framing"]
    assert load_image(out / "contact.png").shape == load_image(res.contact).shape
    # the re-recorded folder now matches the wider ship everywhere
    res = snapshot.compare(snapshot.load_spec(wider / "spec.toml"), out, tmp_path / "f", renderer=renderer)
    assert res.ok, snapshot.format_table(res)
    # a view that is new to the folder needs no --force
    spec = snapshot.parse_spec(
        SPEC + '\n[[view]]\nname = "extra"\nship = "R1/Kestrel.shp"\n', orig / "spec.toml"
    )
    res = snapshot.record(spec, out, renderer=renderer, views=["extra"])
    man = json.loads((out / "manifest.json").read_text())
    assert [e["file"] for e in man["images"]][-1] == "extra.png" and set(man["views"]) == {
        "kestrel",
        "kestrel-built",
        "extra",
    }


def test_compare_one_view(fleet, recorded, renderer, tmp_path):
    orig, mod = fleet
    out, _ = recorded
    res = snapshot.compare(
        snapshot.load_spec(mod / "spec.toml"), out, tmp_path / "f", renderer=renderer, views=["kestrel-b*"]
    )
    assert [(r.file, r.status) for r in res.rows] == [("kestrel-built.png", "FAIL")]
    assert not any("no view of the SPEC makes" in n for n in res.notes)
    res = snapshot.compare(
        snapshot.load_spec(orig / "spec.toml"), out, tmp_path / "f", renderer=renderer, views=["kestrel"]
    )
    assert res.ok and [r.file for r in res.rows] == ["kestrel-0.000s.png", "kestrel-end.png"]


@pytest.mark.gl  # renders
def test_view_option_cli(fleet, tmp_path):
    orig, mod = fleet
    out = tmp_path / "cli"
    r = run_cli("snapshot", "record", orig / "spec.toml", "-o", out, "--view", "kestrel-built")
    assert r.returncode == 0, r.stderr
    assert "wrote 1 image(s)" in r.stdout and sorted(p.name for p in out.glob("*.png")) == [
        "contact.png",
        "kestrel-built.png",
    ]
    r = run_cli("snapshot", "record", orig / "spec.toml", "-o", out, "--view", "kestrel")
    assert r.returncode == 0, r.stderr
    assert "wrote 2 image(s)" in r.stdout
    r = run_cli("snapshot", "compare", mod / "spec.toml", out, "--view", "kestrel", "--view", "nothing-*")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        f"madview: --view 'nothing-*' matches no view of {mod / 'spec.toml'} (its views: kestrel, kestrel-built)"
    ]
    r = run_cli("snapshot", "record", orig / "spec.toml", "-o", tmp_path / "x", "--view", "zzz")
    assert r.returncode == 2 and "--view 'zzz' matches no view" in r.stderr and not (tmp_path / "x").exists()
    r = run_cli("snapshot", "compare", mod / "spec.toml", out, "--view", "KESTREL")
    assert r.returncode == 1, r.stdout + r.stderr  # the moved key is at t=0 of Wings_Open
    rows = [ln.split()[:2] for ln in r.stdout.splitlines()[1:3]]
    assert rows == [["kestrel", "0.000s"], ["kestrel", "end"]] and "kestrel-built" not in r.stdout
    assert "of 2 image(s)" in r.stdout
    r = run_cli("snapshot", "compare", mod / "spec.toml", out, "--view", "kestrel", "--view", "*-end")
    assert r.returncode == 2 and "--view '*-end' matches no view" in r.stderr
