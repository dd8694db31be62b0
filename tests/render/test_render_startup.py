"""madview render's start-up: the cycle collector waits while the command sets up, and is as
it was after the command, whether it wrote its image or failed."""

from __future__ import annotations

import gc
from pathlib import Path

from madview.cli import main

SHIP = Path(__file__).resolve().parents[2] / "assets" / "ships" / "R1" / "Kestrel.shp"


def test_collector_waits_during_set_up_and_runs_for_the_frames(tmp_path, monkeypatch):
    import madview.render.capture as capture
    import madview.ship as ship_mod

    seen = {}
    load, frames = ship_mod.load_ship, capture.render_frames

    def load_ship(*a, **k):
        seen["reading"] = gc.isenabled()
        return load(*a, **k)

    def render_frames(*a, **k):
        seen["drawing"] = (gc.isenabled(), gc.get_freeze_count() > 0)
        return frames(*a, **k)

    monkeypatch.setattr(ship_mod, "load_ship", load_ship)
    monkeypatch.setattr(capture, "render_frames", render_frames)
    assert gc.isenabled()
    rc = main(["render", str(SHIP), "--size", "64x48", "-o", str(tmp_path / "k.png")])
    assert rc == 0 and (tmp_path / "k.png").exists()
    assert seen == {"reading": False, "drawing": (True, True)}
    assert gc.isenabled() and gc.get_freeze_count() == 0  # as it was


def test_collector_is_back_after_a_failed_render(tmp_path, capsys):
    assert main(["render", str(tmp_path / "absent.shp"), "-o", str(tmp_path / "k.png")]) == 2
    assert "absent.shp" in capsys.readouterr().err
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_a_disabled_collector_stays_disabled(tmp_path):
    gc.disable()
    try:
        assert main(["render", str(SHIP), "--size", "64x48", "-o", str(tmp_path / "k.png")]) == 0
        assert not gc.isenabled() and gc.get_freeze_count() == 0
    finally:
        gc.enable()
