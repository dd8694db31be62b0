"""demo.gif (``make demo`` without a display) holds the fighter's open wings exactly
END_HOLD_S before it loops (issue 28 item 14: it held 530 ms, one frame more than meant)."""

from __future__ import annotations

import pytest
from PIL import Image

from madview import demo_run
from madview.scenario import Scenario, clip_duration
from madview.ship import load_ship

pytestmark = pytest.mark.gl


def test_demo_gif_holds_the_end_exactly_the_documented_time(tmp_path):
    gif, sheet = demo_run.headless(tmp_path)
    assert gif.name == "demo.gif" and sheet.name == "demo_fleet.png"
    kestrel = load_ship(demo_run.ship_path("Kestrel"))
    clip_ms = clip_duration(kestrel, Scenario(anim="Wings_Open")) * 1000.0
    with Image.open(gif) as im:
        delays = []
        for k in range(im.n_frames):
            im.seek(k)
            delays.append(im.info["duration"])
    # Pillow merges the identical end frames into one: the end pose is shown END_HOLD_S, and the
    # GIF lasts the clip plus that hold (to the GIF's 10 ms steps)
    assert delays[-1] == round(demo_run.END_HOLD_S * 1000)
    assert abs(sum(delays) - (clip_ms + demo_run.END_HOLD_S * 1000)) <= 10, (sum(delays), clip_ms)


def test_gif_times_end_on_the_clip_end():
    ts = demo_run.gif_times(1.5, 30.0)
    assert ts[45] == 1.5 and ts[44] < 1.5 and set(ts[45:]) == {1.5}
    assert len(ts[45:]) == 15  # 15 frames at 30 fps: 0.5 s
