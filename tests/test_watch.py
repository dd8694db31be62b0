"""madview.watch: file events or polling, and the settle rule (no GL)."""

from __future__ import annotations

import threading
import time

import pytest

from madview.ui.reload import Reloaded, Reloader
from madview.watch import Watch


@pytest.mark.parametrize("poll", [False, True], ids=["events", "polling"])
def test_wait_reports_the_changed_file(tmp_path, poll):
    a, b = tmp_path / "a.mad", tmp_path / "b.geo"
    a.write_bytes(b"1")
    b.write_bytes(b"1")
    seen: list[tuple[str, dict]] = []
    w = Watch([a, b], poll=poll, interval=0.02, settle=0.02, on_event=lambda n, f: seen.append((n, f)))
    try:
        assert w.mode == ("polling" if poll else "events")
        assert w.wait(timeout=0.2) == []  # nothing changed
        threading.Timer(0.05, lambda: b.write_bytes(b"22")).start()
        assert w.wait(timeout=5) == [b]
        assert seen and seen[-1][0] == "change" and seen[-1][1]["paths"] == [str(b)]
        assert w.wait(timeout=0.2) == []  # the new state is the baseline
    finally:
        w.close()


def test_events_wake_long_before_the_safety_poll(tmp_path):
    f = tmp_path / "Ship.mad"
    f.write_bytes(b"x")
    w = Watch([f], settle=0.02)
    try:
        assert w.mode == "events"
        time.sleep(0.1)  # let the watcher start
        t0 = time.monotonic()
        f.write_bytes(b"yy")
        assert w.wait(timeout=5) == [f]
        # events: well under the 1 s safety poll (generous for a loaded 2-core machine)
        assert time.monotonic() - t0 < 0.9
    finally:
        w.close()


def test_an_atomic_save_by_rename_is_seen(tmp_path):
    f = tmp_path / "Ship.mad"
    f.write_bytes(b"old")
    w = Watch([f], settle=0.02)
    try:
        time.sleep(0.1)
        tmp = tmp_path / "Ship.mad.tmp"
        tmp.write_bytes(b"new contents")
        tmp.replace(f)
        assert w.wait(timeout=5) == [f]
    finally:
        w.close()


@pytest.mark.parametrize("poll", [False, True], ids=["events", "polling"])
def test_a_half_written_file_is_never_read(tmp_path, poll):
    f = tmp_path / "Ship.mad"
    f.write_bytes(b"A" * 10)
    reads: list[bytes] = []

    def load():
        data = f.read_bytes()
        reads.append(data)
        return data

    with Reloader(load, [f], interval=0.02, settle=0.1, poll=poll) as rel:
        time.sleep(0.1)
        with open(f, "wb") as fh:  # written in two parts, with a pause between
            fh.write(b"B" * 5)
            fh.flush()
            time.sleep(0.04)
            fh.write(b"B" * 5)
        deadline = time.monotonic() + 5
        r = None
        while r is None and time.monotonic() < deadline:
            r = rel.poll()
            time.sleep(0.01)
        assert isinstance(r, Reloaded) and r.value == b"B" * 10
    assert reads == [b"B" * 10]


def test_set_files_follows_a_new_folder(tmp_path):
    (tmp_path / "LOD1").mkdir()
    a, b = tmp_path / "a.lif", tmp_path / "LOD1" / "b.lif"
    a.write_bytes(b"1")
    b.write_bytes(b"1")
    w = Watch([a], settle=0.02)
    try:
        w.set_files([a, b])
        time.sleep(0.2)  # the watcher restarts on the new folder list
        b.write_bytes(b"22")
        assert w.wait(timeout=5) == [b]
    finally:
        w.close()


def test_trigger_reports_every_file(tmp_path):
    f = tmp_path / "a"
    f.write_bytes(b"1")
    w = Watch([f], poll=True, interval=0.02, settle=0.01)
    try:
        w.trigger()
        assert w.wait(timeout=2) == [f]
    finally:
        w.close()
