"""The viewer on the game clock against ``pose --clock``, through a script's ``state PATH``
(issue 28 item 1), and script errors (item 11), under Xvfb."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHARED = ("tick", "time", "animation", "anim_time", "paused", "status")


def _madview(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "madview", *args], capture_output=True, text=True, cwd=REPO, timeout=timeout
    )


def _rows(ship):
    r = _madview("pose", str(ship), "--clock", "16", "--open", "gun", "--json")
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


def _shared(doc):
    return {k: doc[k] for k in SHARED}


def test_stepping_the_game_clock_in_the_viewer_matches_pose_row_by_row(xdisplay, gun_ship, tmp_path):
    rows = _rows(gun_ship)
    assert len(rows) == 46
    out = tmp_path / "states"
    out.mkdir()
    lines = ["select clock 16", "key SPACE", f"state {out / 's000.json'}", "button open:gun"]
    for k in range(1, len(rows) + 1):  # one tick past where the game stops: it stays stopped
        lines += ["key RIGHT", f"state {out / f's{k:03d}.json'}"]
    # the three: End, ten steps from the request, scrubbing, each on a tick
    lines += ["button first", f"state {out / 'home.json'}"]  # at rest where the game stopped: tick 0
    lines += ["key HOME", "key HOME", "key END", f"state {out / 'end.json'}"]
    lines += ["key HOME", "key HOME"] + ["key RIGHT"] * 10 + [f"state {out / 'ten.json'}"]
    lines += ["slider time 2.7333", "frames 1", f"state {out / 'scrub.json'}", "quit"]
    script = tmp_path / "steps.txt"
    script.write_text("\n".join(lines) + "\n")
    r = _madview(str(gun_ship), "--script", str(script), "--size", "640x400", "--no-vsync", "--no-watch")
    assert r.returncode == 0, r.stderr
    seen = [json.loads((out / f"s{k:03d}.json").read_text()) for k in range(len(rows) + 1)]
    for k, row in enumerate(rows):
        assert _shared(seen[k]) == _shared(row), k
    assert seen[-1]["tick"] == len(rows) and seen[-1]["status"] == rows[-1]["status"]
    assert seen[-1]["clip"] is None and seen[44]["clip_time"] == 2.6875
    assert all(s["clock"] == 16.0 and not s["running"] for s in seen[1:])
    home = json.loads((out / "home.json").read_text())
    assert home["tick"] == 0 and home["start_pending"]
    end = json.loads((out / "end.json").read_text())
    assert _shared(end) == _shared(rows[45])  # from tick 0 (no clip shown): where the game stops
    ten = json.loads((out / "ten.json").read_text())
    assert _shared(ten) == _shared(rows[10])
    scrub = json.loads((out / "scrub.json").read_text())
    assert _shared(scrub) == _shared(rows[44])


def test_a_script_error_on_its_last_line_before_quit_exits_2(xdisplay, tiny_ship, tmp_path):
    """Issue 28 item 11: an unknown widget pressed just before quit used to exit 0."""
    script = tmp_path / "typo.txt"
    script.write_text("button open:dock\nbutton opne:dock\nquit\n")
    r = _madview(str(tiny_ship), "--script", str(script), "--size", "640x400", "--no-vsync", "--no-watch")
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "'opne:dock'" in lines[0] and "open:dock" in lines[0]
    # and a state file that already exists is not overwritten without --force
    taken = tmp_path / "taken.json"
    taken.write_text("mine")
    script.write_text(f"state {taken}\nquit\n")
    r = _madview(str(tiny_ship), "--script", str(script), "--size", "640x400", "--no-vsync", "--no-watch")
    assert r.returncode == 2 and taken.read_text() == "mine"
    r = _madview(
        str(tiny_ship), "--script", str(script), "--size", "640x400", "--no-vsync", "--no-watch", "--force"
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(taken.read_text())["ship"] == "Moth"
