"""glfw.init is tried again when X refuses to open the display once (seen under Xvfb when a
window is closed and another opened at once), and not when the reason is anything else."""

from __future__ import annotations

import pytest

from madview.ui import window


class _FakeGlfw:
    """glfw's init: fails ``fails`` times with ``reason`` (through madview's error callback list)."""

    def __init__(self, fails: int, reason: str):
        self.fails, self.reason, self.calls = fails, reason, 0

    def init(self) -> bool:
        self.calls += 1
        if self.calls <= self.fails:
            window._glfw_errors.append(self.reason)
            return False
        return True


@pytest.fixture(autouse=True)
def _no_sleep(monkeypatch):
    slept: list[float] = []
    monkeypatch.setattr(window.time, "sleep", slept.append)
    return slept


def test_a_refused_display_is_tried_again(_no_sleep):
    g = _FakeGlfw(2, "X11: Failed to open display :7")
    window._init_glfw(g, "auto")
    assert g.calls == 3 and _no_sleep == list(window.INIT_RETRIES)


def test_a_display_that_stays_refused_is_reported(_no_sleep):
    g = _FakeGlfw(99, "X11: Failed to open display :4093")
    with pytest.raises(window.NoDisplayError, match="Failed to open display :4093"):
        window._init_glfw(g, "auto")
    assert g.calls == 1 + len(window.INIT_RETRIES)


def test_other_failures_are_not_tried_again(_no_sleep):
    g = _FakeGlfw(1, "X11: The DISPLAY is not an X11 display")
    with pytest.raises(window.NoDisplayError, match="not an X11 display"):
        window._init_glfw(g, "auto")
    assert g.calls == 1 and _no_sleep == []
