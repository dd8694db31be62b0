"""render --watch and snapshot compare --watch: a save makes them run again (Linux: SIGINT ends them)."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from tests import support

FLEET = support.DEMO_SHIPS


def _copy(tmp_path: Path, name: str = "Kestrel") -> Path:
    race = tmp_path / "R1"
    race.mkdir()
    for f in FLEET.glob(f"{name}.*"):
        shutil.copy2(f, race / f.name)
    shutil.copytree(FLEET / name, race / name)
    return race / f"{name}.shp"


class Watched:
    """The command in a subprocess, its stderr lines collected as they come."""

    def __init__(self, *args, cwd):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "madview", *map(str, args)],
            cwd=cwd,
            env=support.cli_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line)

    def said(self, text: str) -> bool:
        return any(text in ln for ln in self.lines)

    def wait(self, pred, timeout=90.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred():
                return
            if self.proc.poll() is not None:
                self._reader.join(5)
                raise AssertionError(f"exited early ({self.proc.returncode}): {''.join(self.lines)}")
            time.sleep(0.05)
        raise AssertionError(f"not reached in time; stderr: {''.join(self.lines)}")

    def stop(self) -> int:
        self.proc.send_signal(signal.SIGINT)
        self.proc.wait(30)
        self._reader.join(5)
        return self.proc.returncode


def test_render_watch_renders_again_after_a_save(tmp_path):
    shp = _copy(tmp_path)
    out = tmp_path / "k.png"
    w = Watched("render", shp, "-o", out, "--size", "96x64", "--samples", "0", "--watch", cwd=tmp_path)
    try:
        w.wait(lambda: w.said("watching"))  # the first image is written, the watch is on
        first = out.read_bytes()
        # a weaker stripe colour written into the .lod changes the picture
        lod = shp.with_suffix(".lod")
        lod.write_text(lod.read_text().replace("stripeScalar 1", "stripeScalar 0.2"))
        w.wait(lambda: w.said("Kestrel.lod changed: done again"))
    finally:
        rc = w.stop()
    assert rc == 0, w.lines
    assert out.read_bytes() != first


def test_snapshot_compare_watch_compares_again(tmp_path):
    shp = _copy(tmp_path)
    spec = tmp_path / "snap.toml"
    spec.write_text('[defaults]\nsize = "64x48"\n\n[[view]]\nname = "k"\nship = "R1/Kestrel.shp"\n')
    base = tmp_path / "base"
    r = support.run_madview("snapshot", "record", spec, "-o", base, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    w = Watched("snapshot", "compare", spec, base, "--watch", cwd=tmp_path)
    try:
        w.wait(lambda: w.said("watching"))  # the first comparison passed, the watch is on
        assert not (base / "_failures").exists()
        lod = shp.with_suffix(".lod")
        lod.write_text(lod.read_text().replace("stripeScalar 1", "stripeScalar 0.2"))
        w.wait(lambda: w.said("Kestrel.lod changed: done again"))
    finally:
        rc = w.stop()
    assert rc == 1  # the last comparison failed: the stripe changed
    assert any((base / "_failures").glob("*.png"))
