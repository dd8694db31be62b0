"""The baseline folder's lock on both sides of its system guard: POSIX locks the folder itself
with flock (no file left behind); elsewhere (Windows, forced here) an O_EXCL
``.madview.lock`` file, which a second writer waits for and which is gone afterwards."""

from __future__ import annotations

import os
import threading
import time

import pytest

from madview.qa.snapshot import store

POSIX_ONLY = pytest.mark.skipif(os.name != "posix", reason="flock is POSIX only")


def test_windows_gets_no_flock():
    assert store._flock("nt") is None


@POSIX_ONLY
def test_posix_gets_flock():
    assert store._flock("posix") is not None
    assert store._flock() is not None


@POSIX_ONLY
def test_posix_locks_the_folder_and_leaves_no_file(tmp_path):
    with store.locked(tmp_path / "base"):
        assert not (tmp_path / "base" / store.LOCK).exists()
    assert list((tmp_path / "base").iterdir()) == []


def test_without_flock_a_lock_file_serialises_writers(tmp_path, monkeypatch):
    monkeypatch.setattr(store, "_flock", lambda: None)  # what Windows gets
    folder = tmp_path / "base"
    order: list[str] = []
    with store.locked(folder):
        assert (folder / store.LOCK).is_file()

        def second() -> None:
            with store.locked(folder, timeout=10):
                order.append("second")

        t = threading.Thread(target=second)
        t.start()
        time.sleep(0.2)
        order.append("first")  # the second writer is still waiting for the lock file
    t.join(10)
    assert order == ["first", "second"]
    assert not (folder / store.LOCK).exists()


def test_a_lock_file_held_too_long_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(store, "_flock", lambda: None)
    folder = tmp_path / "base"
    folder.mkdir()
    (folder / store.LOCK).write_bytes(b"")
    with pytest.raises(TimeoutError, match=r"\.madview\.lock: held for over 0 s"):
        with store.locked(folder, timeout=0.1):
            pass
