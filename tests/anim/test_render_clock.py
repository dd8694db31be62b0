"""``madview render --clock HZ --request ...``: one frame per game tick, ending where the game ends."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from madview import cli
from madview.scenario import Scenario, TickRequest, game_end_tick
from madview.ship import load_ship
from tests import support

pytestmark = pytest.mark.gl
KESTREL = support.DEMO_SHIPS / "Kestrel.shp"


def run(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return out


def test_png_sequence_is_the_game_ticks_until_the_game_ends(tmp_path, capsys):
    ship = load_ship(KESTREL)
    sc = Scenario(clock=16, requests=[TickRequest(1, "close", "dock")])
    end = game_end_tick(ship, sc)
    # Wings_Close starts at tick 1; its last tick, then one that ends it (dock closed, Wings_Open paused)
    a = ship.mad.animations[ship.mad.find_animation("Wings_Close")]
    ticks_in_clip = int(np.floor((np.float32(a.end) - np.float32(a.start)) * 16 + 1e-6))
    assert end == 1 + ticks_in_clip + 1
    out = run(
        capsys,
        "render",
        KESTREL,
        "--clock",
        16,
        "--request",
        "1:close:dock",
        "-o",
        tmp_path / "f_{:03d}.png",
        "--size",
        "96x64",
        "--samples",
        0,
    )
    files = sorted(tmp_path.glob("f_*.png"))
    assert len(files) == end + 1 and f"{end + 1} frame(s)" in out
    # the frames are the game's rows: render's time list is the ticks, each posed as pose --clock poses it
    from madview.commands.render import clock_times
    from madview.scenario import frames, game_rows

    times, rate = clock_times(ship, sc, 0.0, None, None)
    assert times == [k / 16 for k in range(end + 1)] and rate == 16
    rows = game_rows(ship, sc, end)
    for f, r in zip(frames(ship, sc, times), rows):
        assert np.array_equal(f.pose.world, r.pose.world) and f.animation == r.animation
    assert clock_times(ship, sc, 0.5, 3, 8.0) == ([8 / 16, 9 / 16, 10 / 16], 8.0)
    first, mid, last = (np.asarray(Image.open(files[i])).astype(int) for i in (0, 5, end))
    assert np.abs(first - mid).sum() > 0 and np.abs(mid - last).sum() > 0


def test_gif_plays_at_the_tick_rate_and_frames_override(tmp_path, capsys):
    out = run(
        capsys,
        "render",
        KESTREL,
        "--clock",
        16,
        "--request",
        "1:open:dock",
        "--request",
        "4:close:dock",
        "-o",
        tmp_path / "k.gif",
        "--size",
        "64x48",
        "--samples",
        0,
    )
    assert "16 fps" in out
    out = run(
        capsys,
        "render",
        KESTREL,
        "--clock",
        16,
        "--open",
        "dock",
        "--frames",
        3,
        "-o",
        tmp_path / "s_{:02d}.png",
        "--size",
        "64x48",
        "--samples",
        0,
    )
    assert len(list(tmp_path.glob("s_*.png"))) == 3
