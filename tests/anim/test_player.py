"""The player's clock: loop wrap, clamp and stop, reverse play, seek, step (PLAYBACK.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from madview.anim.player import Player
from madview.anim.pose import Rig
from madview.errors import AnimationNotFound
from madview.formats import mad as mad_fmt

F32 = np.float32


def make_mad():
    # fps 4: every time is an exact quarter second
    return mad_fmt.build(
        [("Walk", 4, 12, 1), ("Once", 16, 20)],  # Walk 1.0..3.0 looping, Once 4.0..5.0
        [
            {
                "name": "Leg",
                "frames": [4, 8, 12, 16, 20],
                "values": [
                    [0, 0, 0, 0, 0, 0],
                    [1, 0, 0, 0, 0, 0],
                    [0, 0, 0, 0, 0, 0],
                    [0, 2, 0, 0, 0, 0],
                    [0, 3, 0, 0, 0, 0],
                ],
            }
        ],
        fps=4,
    )


def make_player(**kw):
    mad = make_mad()
    rig = Rig(mad, ["Leg", "Body"], [-1, 0], np.tile(np.eye(4, dtype=F32), (2, 1, 1)) * F32(1))
    return Player(rig, **kw)


def test_play_by_name_case_insensitive_and_misses():
    p = make_player()
    assert p.status == "stopped" and p.showing is None
    assert p.play("walk") == 0 and p.name == "Walk"
    assert p.status == "playing" and p.tau == 1.0 and p.time == 0.0
    assert p.play(1) == 1 and p.tau == 4.0
    with pytest.raises(AnimationNotFound) as e:
        p.play("Run")
    assert "Walk" in str(e.value) and "Once" in str(e.value)
    with pytest.raises(AnimationNotFound) as e:
        p.play(7)
    assert "Walk" in str(e.value)


def test_loop_wrap_past_several_periods_in_one_tick():
    p = make_player()
    p.play("Walk")
    p.update(7.5)  # tau would be 8.5: 1 + fmod(8.5 - 3, 2) = 1 + 1.5
    assert p.tau == 2.5 and p.time == 1.5 and p.status == "playing"
    p.update(0.5)  # exactly the end: no wrap (only when time would pass it)
    assert p.tau == 3.0
    p.update(2.0)  # 5.0 -> 1 + fmod(2, 2) = 1.0
    assert p.tau == 1.0


def test_loop_wrap_tick_by_tick():
    p = make_player()
    p.play("Walk")
    for _ in range(100):
        p.update(0.25)
    # ticks 1-8 reach 3.0; then each 8 ticks run 1.25 .. 3.0; tick 100 = 4 ticks into a period
    assert p.tau == 2.0


def test_loop_wrap_is_fmod_in_double():
    p = make_player()
    p.play("Walk")
    p.update(1.9)
    tau0 = p.tau
    p.update(0.3)
    t = float(F32(F32(tau0) + F32(0.3)))
    assert p.tau == float(F32(1.0 + math.fmod(t - 3.0, 2.0)))


def test_clamp_then_stop_to_rest_and_callback():
    p = make_player()
    calls = []
    p.on_finished.append(lambda pl, i: calls.append((pl.status, i, pl.tau)))
    p.play("Once")
    p.update(0.5)
    assert p.tau == 4.5 and p.showing == 1
    p.update(0.75)
    assert calls == [("finished", 1, 5.0)]
    assert p.status == "finished" and p.finished and p.tau == 5.0 and p.time == 1.0
    assert p.showing is None
    pose = p.pose()
    assert not pose.animated.any()
    p.update(1.0)  # nothing more happens
    assert len(calls) == 1


def test_hold_end_keeps_the_last_frame():
    p = make_player(hold_end=True)
    p.play("Once")
    p.update(9)
    assert p.finished and p.showing == 1
    assert p.pose().local[0][0, 3] == pytest.approx(3.0)  # channel y = 3 -> translation (y, z, -x)[0]


def test_loop_override():
    p = make_player()
    p.loop = True
    p.play("Once")
    p.update(1.5)  # 5.5 -> 4 + fmod(0.5, 1)
    assert p.tau == 4.5 and p.playing
    p.loop = False
    p.play("Walk")
    p.update(3)
    assert p.finished and p.tau == 3.0
    p.loop = None
    assert p.effective_loop is True


def test_reverse_play_wraps_at_start_when_looping():
    p = make_player()
    p.speed = -1
    p.play("Walk")
    assert p.tau == 3.0  # backwards starts at the end
    p.update(0.5)
    assert p.tau == 2.5
    p.update(2.0)  # 0.5 < 1.0: 3 - fmod(1.0 - 0.5, 2)
    assert p.tau == 2.5 and p.playing
    p.update(5.5)  # -3.0: 3 - fmod(4.0, 2) = 3.0
    assert p.tau == 3.0


def test_reverse_play_clamps_and_finishes_at_start():
    p = make_player()
    p.speed = -2.0
    done = []
    p.on_finished.append(lambda pl, i: done.append(pl.tau))
    p.play("Once")
    p.update(0.25)
    assert p.tau == 4.5
    p.update(0.5)
    assert p.finished and p.tau == 4.0 and done == [4.0]


def test_speed_scales_time():
    p = make_player()
    p.speed = 2.0
    p.play("Walk")
    p.update(0.25)
    assert p.time == 0.5
    p.speed = 0
    p.update(10)
    assert p.time == 0.5


def test_pause_resume_and_replay_after_finish():
    p = make_player()
    p.play("Walk")
    p.update(0.5)
    p.pause()
    assert p.status == "paused" and p.paused
    p.update(1.0)
    assert p.time == 0.5
    p.resume()
    p.update(0.25)
    assert p.time == 0.75
    p.play("Once")
    p.update(5)
    assert p.finished
    p.resume()  # plays it again from its start
    assert p.playing and p.tau == 4.0
    p.stop()
    assert p.status == "stopped" and p.current is None


def test_seek():
    p = make_player()
    p.play("Walk")
    p.seek(1.5)
    assert p.tau == 2.5 and p.time == 1.5
    p.seek(5.5)  # looping: tau 6.5 -> 1 + fmod(3.5, 2)
    assert p.tau == 2.5
    p.seek(-0.5)  # looping, before the start: 3 - fmod(0.5, 2)
    assert p.tau == 2.5
    p.play("Once")
    p.seek(9)
    assert p.tau == 5.0 and p.playing  # clamped, not finished
    p.update(3)
    assert p.finished
    p.seek(0.25)
    assert p.status == "paused" and p.tau == 4.25 and p.showing == 1
    p.time = 0.5
    assert p.tau == 4.5


def test_step_frames_at_the_file_fps():
    p = make_player()
    p.play("Walk")
    p.step(1)
    assert p.paused and p.tau == 1.25  # one frame at 4 fps
    p.step(3)
    assert p.tau == 2.0
    p.step(-5)  # 0.75: looping wraps backwards to 3 - 0.25
    assert p.tau == 2.75
    p.play("Once")
    p.step(10)  # not looping: clamps, stays paused, does not finish
    assert p.tau == 5.0 and p.paused
    p.step(-1)
    assert p.tau == 4.75


def test_step_snaps_to_the_frame_grid():
    mad = mad_fmt.build([("A", 0, 30)], [{"name": "X", "frames": [0, 30], "values": [[0] * 6, [1] * 6]}])
    p = Player(mad=mad)
    p.play("A")
    p.update(0.05)  # 1.5 frames
    p.step(1)
    assert p.tau == float(mad_fmt.frame_time(3, 30))  # round(1.5) = 2, + 1
    p.step(-3)
    assert p.tau == 0.0


def test_pose_follows_the_clock():
    p = make_player()
    rest = p.pose()
    assert not rest.animated.any()
    p.play("Walk")
    p.seek(1.0)  # tau 2.0: key 2 (x = 1) -> translation z = -x
    pose = p.pose()
    assert list(pose.animated) == [True, False]
    assert pose.local[0][2, 3] == pytest.approx(-1.0)
    assert p.pose() is pose  # cached while nothing changes
    assert np.array_equal(pose.world, p.rig.pose(0, 2.0).world)


def test_clock_only_player():
    p = Player(mad=make_mad())
    p.play("once")
    p.update(0.25)
    assert p.time == 0.25
    with pytest.raises(ValueError):
        p.pose()
    assert "Once" in repr(p)


# ------------------------------------------------------------------ the game's tick (PLAYBACK.md §4)


def test_game_tick_accumulates_in_float32_and_stops_past_the_end():
    p = make_player()
    p.play("Once")  # 4.0 .. 5.0, no loop
    dt = F32(1 / 3)  # no tick lands on 5.0
    t = F32(4.0)
    while True:
        n = F32(t + dt)
        if n > F32(5.0):
            break
        assert p.tick(dt) is False
        t = n
        assert p.tau == float(t)
    assert p.tau < 5.0  # the last time shown is before the end
    assert p.tick(dt) is True and p.current is None and p.showing is None and p.status == "stopped"
    assert p.tick(dt) is False  # nothing current: nothing moves


def test_game_tick_loop_wrap_is_one_float32_subtraction():
    p = make_player()
    p.play("Walk")  # 1.0 .. 3.0, loop
    p.seek(1.9)
    dt = F32(0.15)
    here = F32(p.tau)
    p.tick(dt)
    n = F32(here + dt)
    want = F32(F32(n - F32(3.0)) + F32(1.0)) if n > 3.0 else n
    assert p.tau == float(want)
    # a tick longer than the loop: one subtraction leaves time past the end; drawing wraps by fmod
    p.play("Walk")
    p.tick(F32(5.0))
    assert p.tau == float(F32(F32(F32(1.0 + 5.0) - 3.0) + 1.0)) == 4.0
    assert 1.0 <= float(p.draw_tau) <= 3.0 and float(p.draw_tau) == 1.0 + math.fmod(4.0 - 3.0, 2.0)


def test_game_tick_ignores_bad_dt_and_paused_clips():
    p = make_player()
    p.play("Walk")
    for dt in (float("nan"), float("inf"), -1.0):
        assert p.tick(dt) is False and p.tau == 1.0
    p.pause()
    assert p.tick(0.25) is False and p.tau == 1.0


# ------------------------------------------------------------ degenerate numbers never raise (issue 19)


def degenerate_mad(fps=4.0, start=1.0, end=3.0):
    return mad_fmt.MadFile(
        [mad_fmt.MadAnimation("A", start, end, 1), mad_fmt.MadAnimation("B", start, end, 0)], [], fps=fps
    )


@pytest.mark.parametrize(
    "fps,start,end",
    [
        (1e-45, 1.0, 3.0),
        (4.0, -3.4e38, 3.0),
        (4.0, -3.4e38, 3.4e38),
        (float("inf"), 1.0, 3.0),
        (float("nan"), 1.0, 3.0),
        (4.0, float("nan"), 3.0),
        (4.0, 1.0, float("inf")),
        (4.0, 2.0, 2.0),
        (3.4e38, 0.0, 1.0),
        (4.0, float("-inf"), float("inf")),
    ],
)
def test_player_never_raises_on_degenerate_clocks(fps, start, end):
    calls = [
        ("step", 1),
        ("step", -3),
        ("seek", 1e30),
        ("seek", float("nan")),
        ("seek", -1e38),
        ("update", 0.1),
        ("update", float("inf")),
        ("update", 1e39),
        ("tick", 0.0625),
        ("tick", 3.0e38),
        ("resume",),
        ("step", 10**6),
    ]
    for name in ("A", "B"):
        p = Player(mad=degenerate_mad(fps, start, end))
        p.play(name)
        p.play(name, time=float("inf"))
        for meth, *args in calls:
            getattr(p, meth)(*args)
            if p.current is not None:
                t = p.draw_tau
                assert isinstance(float(t), float)
                if math.isfinite(start) and math.isfinite(end):
                    assert math.isfinite(float(t)), (fps, start, end)
        p.speed = float("nan")
        p.resume()
        p.update(0.1)


def test_degenerate_clock_still_plays_in_a_ship_state():
    from madview.anim.states import ShipState

    mad = degenerate_mad(1e-45, -3.4e38, 3.4e38)
    m = ShipState({}, mad, hz=16)
    m.play_clip("B")
    for _ in range(5):
        m.tick()
        m.update(0.1)
        m.advance(float("nan"))
    assert m.current_name == "B" and math.isfinite(float(m.anim_time))


def test_degenerate_clocks_are_findings():
    from madview.anim.player import clock_findings

    assert clock_findings(make_mad()) == []
    (f,) = clock_findings(degenerate_mad(1e-45, 1.0, 3.0))
    assert (
        f.code == "ANIM_DEGENERATE_CLOCK" and f.severity == "warning" and "framesPerSecond 1e-45" in f.message
    )
    found = clock_findings(degenerate_mad(4.0, -3.4e38, 3.0))
    assert {f.animation for f in found} == {"A", "B"}
    assert all(
        "cannot add the game's 1/16 s tick" in f.message and "at its start" in f.message for f in found
    )
    found = clock_findings(degenerate_mad(4.0, 0.0, 1e9))
    assert found and "before its end" in found[0].message
    found = clock_findings(degenerate_mad(4.0, float("nan"), 3.0))
    assert found and "not finite" in found[0].message


def test_pose_clock_warns_about_a_degenerate_fps(tmp_path, capsys):
    from madview import cli
    from tests.anim.gameships import write_ship

    ship = write_ship(
        tmp_path,
        "Tester",
        [("O", 0.0, 0.25, False), ("C", 0.5, 0.75, False)],
        {"gun": [["O"], ["C"], [], []]},
        fps=1e-45,
    )
    rc = cli.main(["pose", str(ship), "--clock", "16", "--ticks", "7", "--request", "1:open:gun", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "ANIM_DEGENERATE_CLOCK" in err and "framesPerSecond 1.4013e-45" in err
    assert len(out.splitlines()) == 8
