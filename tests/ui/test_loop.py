"""The live loop's viewer end: --events journal, --control link, reload during playback."""

from __future__ import annotations

import json
import socket
import time

import pytest

from madview.errors import MadviewError
from madview.ui import control, journal


# -- the control link (no GL) --------------------------------------------------------------------
@pytest.fixture
def server(tmp_path):
    s = control.ControlServer(tmp_path / "ctl.json")
    yield s
    s.close()


def _raw(server, payload: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(payload, ("127.0.0.1", server.port))


def _poll(server, timeout=2.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        taken, refused = server.poll()
        if taken or refused:
            return taken, refused
        time.sleep(0.005)
    return [], []


def test_control_file_and_loopback_only(server, tmp_path):
    d = json.loads((tmp_path / "ctl.json").read_text())
    assert set(d) == {"port", "token", "pid"} and d["port"] == server.port
    assert server.sock.getsockname()[0] == "127.0.0.1"  # never listens beyond loopback


def test_a_message_with_the_token_is_taken(server, tmp_path):
    control.send(tmp_path / "ctl.json", clip="Wings_Open", frame=15, fps=30)
    taken, refused = _poll(server)
    assert refused == [] and taken == [control.Message("Wings_Open", 0.5)]


@pytest.mark.parametrize(
    "payload, why",
    [
        (b'{"token": "0123", "time": 1}', "wrong or missing token"),
        (b'{"time": 1}', "wrong or missing token"),
        (b"\xff\xfe", "not a JSON object"),
        (b"[1, 2]", "not a JSON object"),
    ],
)
def test_a_wrong_token_or_garbage_is_refused(server, payload, why):
    _raw(server, payload)
    taken, refused = _poll(server)
    assert taken == [] and refused == [why]


def test_bad_fields_are_refused(server):
    tok = server.token
    for msg, why in (
        ({"token": tok, "time": "soon"}, "time is not a finite number"),
        ({"token": tok, "frame": 3, "fps": 0}, "frame and fps must be numbers, fps > 0"),
        ({"token": tok, "clip": 7}, "clip is not a string"),
        ({"token": tok, "exec": "rm"}, "unknown key(s) exec"),
    ):
        _raw(server, json.dumps(msg).encode())
        assert _poll(server) == ([], [why])


def test_a_datagram_from_beyond_loopback_is_refused(server):
    # the socket is bound to 127.0.0.1, so no other host reaches it; the check behind it:
    m, why = server.parse(json.dumps({"token": server.token, "time": 1}).encode(), ("192.168.1.9", 5000))
    assert m is None and "only 127.0.0.1" in why


def test_a_control_path_that_is_not_ours_is_refused(tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("my notes")
    with pytest.raises(MadviewError, match="not a madview control file"):
        control.ControlServer(f)
    assert f.read_text() == "my notes"


def test_journal_refuses_an_existing_file(tmp_path):
    f = tmp_path / "ev.jsonl"
    f.write_text("x")
    with pytest.raises(MadviewError):
        journal.Journal(f)
    j = journal.Journal(f, force=True)
    j.write("ready", {"mode": "events"})
    j.close()
    (e,) = journal.read(f)
    assert e["event"] == "ready" and e["t"] <= time.monotonic()


# -- the viewer ----------------------------------------------------------------------------------
def _run_until(app, pred, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        app.frame()
        if pred():
            return
    raise AssertionError("condition not reached while the viewer ran")


def test_viewer_journal_control_and_reload_keep_playback(make_app, tiny_ship, tmp_path):
    ev, ctl = tmp_path / "ev.jsonl", tmp_path / "ctl.json"
    app = make_app(tiny_ship, start="rest", journal=journal.Journal(ev), control=control.ControlServer(ctl))
    app.run(max_frames=2)
    (ready,) = [e for e in journal.read(ev) if e["event"] == "ready"]
    assert ready["mode"] == "events"

    # the control link: a clip and a time (Blender's frame 3 at 30 fps)
    control.send(ctl, clip="Wings_Open", frame=3, fps=30)
    _run_until(app, lambda: any(e["event"] == "frame" and e.get("control") == 1 for e in journal.read(ev)))
    st = app.state
    assert st.current_animation == "Wings_Open" and st.player.time == pytest.approx(0.1, abs=1e-6)
    # a wrong token changes nothing and is noted
    _raw_to(ctl, {"token": "nope", "time": 0.0})
    _run_until(app, lambda: any(e["event"] == "control_refused" for e in journal.read(ev)))
    assert st.player.time == pytest.approx(0.1, abs=1e-6)

    # a reload while a request plays on the game clock keeps clip, time, clock and statuses
    st.set_clock("16")
    app.feed([("button", "open:dock"), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    st.set_speed(0.0)
    before = (st.current_animation, st.player.time, st.clock, st.model.status("dock"))
    ship = st.ship
    mad = tiny_ship.with_suffix(".mad")
    t0 = time.monotonic()
    mad.write_bytes(mad.read_bytes())
    _run_until(app, lambda: st.ship is not ship)
    app.run(max_frames=1)
    assert (st.current_animation, st.player.time, st.clock, st.model.status("dock")) == before
    names = [e["event"] for e in journal.read(ev) if e["t"] >= t0]
    for name in ("change", "reload_start", "reload_done", "frame"):
        assert name in names
    assert (
        names.index("change")
        < names.index("reload_start")
        < names.index("reload_done")
        < names.index("frame")
    )


def _raw_to(ctl, msg: dict) -> None:
    port = json.loads(ctl.read_text())["port"]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(json.dumps(msg).encode(), ("127.0.0.1", port))


def test_state_and_screenshot_paths_and_a_time_of_zero(server, tmp_path):
    control.send(
        tmp_path / "ctl.json", time=0, state=str(tmp_path / "s.json"), screenshot=str(tmp_path / "s.png")
    )
    (m,), refused = _poll(server)
    assert refused == [] and m.time == 0.0 and m.state == str(tmp_path / "s.json")
    assert m.as_json() == {
        "time": 0.0,
        "state": str(tmp_path / "s.json"),
        "screenshot": str(tmp_path / "s.png"),
    }
    _raw(server, json.dumps({"token": server.token, "state": ""}).encode())
    assert _poll(server) == ([], ["state is not a path"])
