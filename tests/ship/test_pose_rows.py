"""One ``pose --json`` row schema on both clocks (issue 28 item 12), and what each request did.

The smooth clock used to write ``"status": "playing"`` where the game clock wrote the four
kinds' statuses; every row now has the same keys, in the same order (docs/clock.md "The rows").
"""

from __future__ import annotations

import json

import pytest

from madview import resources
from tests import support
from tests.anim.gameships import full_ship

run = support.run_inprocess
KESTREL = resources.assets_dir() / "ships" / "R1" / "Kestrel.shp"
KEYS = [
    "ship", "clock", "tick", "time", "lod", "lod_type", "distance", "lod_reason", "animation", "anim_time",
    "paused", "ended", "status", "cued", "follow_up", "start_pending", "choice", "requests", "notes", "objects",
]  # fmt: skip
NEW = {"gun": "none", "dock": "none", "special": "none", "door": "closed"}


def rows(capsys, *argv) -> list[dict]:
    rc, out, err = run(capsys, "pose", *map(str, argv), "--json")
    assert rc == 0, err
    return [json.loads(line) for line in out.splitlines()]


@pytest.fixture
def ship(tmp_path):
    return full_ship(tmp_path)


@pytest.mark.parametrize(
    "args",
    [
        ["--time", 0, 0.1],
        ["--anim", "Gun_Open", "--time", 0.1, 9],
        ["--open", "gun", "--time", 0.1, 9],
        ["--start", "built"],
        ["--clock", 16, "--ticks", 3],
        ["--clock", 16, "--ticks", 3, "--request", "1:open:gun"],
        ["--clock", 16, "--ticks", 2, "--anim", "Gun_Open"],
    ],
)
def test_every_row_has_the_same_keys_on_both_clocks(capsys, ship, args):
    for r in rows(capsys, ship, *args):
        assert list(r) == KEYS
        assert set(r["status"]) == {"gun", "dock", "special", "door"}
        assert isinstance(r["paused"], bool) and isinstance(r["ended"], bool)
        assert isinstance(r["requests"], list) and isinstance(r["notes"], list)
        clock = "--clock" in args
        assert (r["clock"] is None, r["tick"] is None) == (not clock, not clock)


def test_the_smooth_clock_states(capsys, ship):
    rest, t = rows(capsys, ship, "--time", 0, 0.1)
    assert rest["status"] == NEW and rest["animation"] is None and rest["anim_time"] is None
    playing, ended = rows(capsys, ship, "--anim", "Gun_Open", "--time", 0.1, 9)
    assert (playing["animation"], playing["paused"], playing["ended"]) == ("Gun_Open", False, False)
    assert playing["anim_time"] == pytest.approx(0.1) and ended["ended"] is True
    assert playing["status"] == NEW  # a clip played by hand changes no status
    opening, opened = rows(capsys, ship, "--open", "gun", "--time", 0.1, 9)
    assert opening["status"] == {**NEW, "gun": "opening"}
    assert opening["cued"] == {"kind": "gun", "action": "open", "animation": "Gun_Open"}
    (req,) = opening["requests"]
    assert (req["tick"], req["action"], req["kind"], req["made"], req["outcome"]) == (
        None,
        "open",
        "gun",
        True,
        "accepted",
    )
    assert "'Gun_Open'" in req["why"]
    assert opened["status"] == {**NEW, "gun": "open"} and opened["animation"] is None
    (built,) = rows(capsys, ship, "--start", "built")
    assert built["paused"] and built["animation"] == "Wings_Open" and "MadStartInfo" in built["choice"]


def test_each_request_says_what_it_did_and_why(capsys, ship):
    rs = rows(
        capsys,
        ship,
        "--clock",
        16,
        "--ticks",
        12,
        "--request",
        "1:open:gun",
        "--request",
        "2:open:gun",
        "--request",
        "3:close:gun",
    )
    assert rs[0]["requests"] == []
    (made,) = rs[1]["requests"]
    assert (made["tick"], made["made"], made["outcome"]) == (1, True, "accepted")
    assert "picked gun open: 'Gun_Open'" in made["why"] and "starts at the next tick" in made["why"]
    assert rs[1]["cued"] == {"kind": "gun", "action": "open", "animation": "Gun_Open"}
    (ignored,) = rs[2]["requests"]
    assert (ignored["made"], ignored["outcome"], ignored["why"]) == (
        False,
        "ignored",
        "open gun ignored: gun is opening",
    )
    (later,) = rs[3]["requests"]
    assert (later["made"], later["outcome"]) == (False, "follow-up")
    assert "follow-up slot holds it" in later["why"]
    assert rs[3]["follow_up"] == {"kind": "gun", "action": "close"}
    # Gun_Open (4 ticks) ends at tick 6: gun open, then the follow-up is made and the slot clears
    assert rs[6]["status"]["gun"] == "closing" and rs[6]["follow_up"] is None
    assert rs[6]["cued"] == {"kind": "gun", "action": "close", "animation": "Gun_Close"}
    assert all(r["requests"] == [] for r in rs[4:])


def test_a_request_for_a_kind_without_clips(capsys):
    rs = rows(capsys, KESTREL, "--clock", 16, "--ticks", 1, "--request", "1:open:gun")
    (r,) = rs[1]["requests"]
    assert (r["made"], r["outcome"]) == (False, "no-clip")
    assert "MadGunAnims" in r["why"] and "nothing happens" in r["why"]
    assert rs[1]["status"] == NEW and rs[1]["cued"] is None
