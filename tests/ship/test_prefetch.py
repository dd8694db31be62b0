"""madview.prefetch: a big mesh file read on a thread while a render starts, handed to the loader
only when it is still that file, unchanged; and the render's guess of where the mesh is."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from madview import prefetch
from madview.commands.render import mesh_file
from tests.support import cli_env

SIZE = prefetch.MIN_SIZE + 12_345


@pytest.fixture(autouse=True)
def _nothing_pending():
    prefetch.drop()
    yield
    prefetch.drop()


def _big(path: Path, fill: int = 7, size: int = SIZE) -> bytes:
    data = bytes([fill]) * (size - 4) + b"tail"
    path.write_bytes(data)
    return data


def test_read_ahead_is_taken_once(tmp_path):
    f = tmp_path / "a.geo"
    data = _big(f)
    before = prefetch.taken
    assert prefetch.start(f)
    assert not prefetch.start(f)  # already being read
    assert prefetch.take(tmp_path / "other.geo") is None
    assert prefetch.take(f) == data
    assert prefetch.taken == before + 1
    assert prefetch.take(f) is None  # handed over: the next read is a read


def test_another_spelling_of_the_same_file_takes_it(tmp_path):
    f = tmp_path / "a.geo"
    data = _big(f)
    (tmp_path / "sub").mkdir()
    assert prefetch.start(f)
    assert prefetch.take(tmp_path / "sub" / ".." / "a.geo") == data


@pytest.mark.parametrize("change", ["rewritten", "replaced", "removed", "touched", "shorter"])
def test_a_file_changed_after_the_read_ahead_is_read_again(tmp_path, change):
    f = tmp_path / "a.geo"
    _big(f)
    assert prefetch.start(f)
    for fetch in list(prefetch._pending.values()):
        fetch.thread.join()  # the read ahead is done; then the file changes
    st = f.stat()
    if change == "rewritten":  # same size, new bytes (and a new modification time)
        _big(f, fill=9)
        os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 10_000_000))
    elif change == "replaced":  # a new file renamed over the name (a new inode)
        _big(tmp_path / "b.geo", fill=9)
        os.replace(tmp_path / "b.geo", f)
    elif change == "removed":
        f.unlink()
    elif change == "touched":  # the same bytes, but written again: its times moved
        os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 10_000_000))
    else:
        os.truncate(f, SIZE - 100)
    assert prefetch.take(f) is None


def test_small_files_missing_files_and_folders_are_not_read_ahead(tmp_path):
    small = tmp_path / "s.geo"
    small.write_bytes(b"x" * 100)
    assert not prefetch.start(small)
    assert not prefetch.start(tmp_path / "missing.geo")
    assert not prefetch.start(tmp_path)
    assert prefetch._pending == {}


def test_drop_lets_go_of_what_nobody_took(tmp_path):
    f = tmp_path / "a.geo"
    _big(f)
    assert prefetch.start(f)
    prefetch.drop()
    assert prefetch._pending == {}
    assert prefetch.take(f) is None


def test_the_loaders_resource_takes_the_read_ahead(tmp_path):
    from madview.datasource import Resource

    f = tmp_path / "a.geo"
    data = _big(f)
    before = prefetch.taken
    assert prefetch.start(f)
    assert Resource(str(f), "a.geo", None, loose_path=f).read_bytes() == data
    assert prefetch.taken == before + 1
    assert Resource(str(f), "a.geo", None, loose_path=f).read_bytes() == data  # read as usual


def test_mesh_file_guess_follows_the_loose_layout(tmp_path):
    race = tmp_path / "R1"
    lod0 = race / "defender" / "rl0" / "Lod0"  # the case differs from the .shp's: still found
    lod0.mkdir(parents=True)
    (lod0 / "Defender.geo").write_bytes(b"g" * 300)
    (lod0 / "Small.PEO").write_bytes(b"p" * 10)
    (lod0 / "HULL.lif").write_bytes(b"t" * 5000)
    (race / "defender" / "rl0" / "LOD1").mkdir()
    (race / "defender" / "rl0" / "LOD1" / "Defender.geo").write_bytes(b"g" * 30)
    shp = race / "Defender.shp"
    shp.write_text("[Defender]\n")
    assert mesh_file(str(shp), 0) == str(lod0 / "Defender.geo")
    assert mesh_file(str(shp), 1) == str(race / "defender" / "rl0" / "LOD1" / "Defender.geo")
    assert mesh_file(str(shp), 2) is None
    assert mesh_file(str(race / "Other.shp"), 0) is None
    assert mesh_file(str(tmp_path / "nowhere" / "X.shp"), 0) is None


def _render(ship: Path, out: Path, prefetching: bool) -> tuple[bytes, str]:
    probe = (
        "import sys; from madview.cli import main; from madview import prefetch\n"
        "rc = main(sys.argv[1:]); print('TAKEN', prefetch.taken); sys.exit(rc)\n"
    )
    env = cli_env()
    env[prefetch.ENV] = "1" if prefetching else "0"
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            probe,
            "render",
            str(ship),
            "-o",
            str(out),
            "--size",
            "160x90",
            "--backend",
            "egl",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=180,
    )
    assert r.returncode == 0, r.stderr
    return out.read_bytes(), next(ln for ln in r.stdout.splitlines() if ln.startswith("TAKEN "))


def test_a_render_reads_its_mesh_ahead_and_draws_the_same(tmp_path):
    """A demo ship copied with its mesh padded past MIN_SIZE (a .geo's trailing bytes are not
    read): the render takes the read-ahead bytes, and its PNG is the one without it."""
    import shutil

    from madview.resources import assets_dir

    src = assets_dir() / "ships" / "R1"
    race = tmp_path / "R1"
    race.mkdir()
    for f in src.glob("Kestrel.*"):
        shutil.copy(f, race / f.name)
    shutil.copytree(src / "Kestrel", race / "Kestrel")
    geo = mesh_file(str(race / "Kestrel.shp"), 0)
    assert geo is not None
    with open(geo, "ab") as fh:
        fh.write(b"\0" * prefetch.MIN_SIZE)
    a, taken_a = _render(race / "Kestrel.shp", tmp_path / "a.png", True)
    b, taken_b = _render(race / "Kestrel.shp", tmp_path / "b.png", False)
    assert (taken_a, taken_b) == ("TAKEN 1", "TAKEN 0")
    assert a == b
