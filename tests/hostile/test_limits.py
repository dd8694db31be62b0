"""Unbounded work from one number: endTime 1e9, fps 1e9 or inf are refused before the work starts,
with one line naming the field and the count, exit 2; the limit can be raised."""

from __future__ import annotations

import time

import pytest

from madview import limits
from tests.check.shipfactory import ShipFactory


def _ship(tmp_path, **kw):
    f = ShipFactory()
    for k, v in kw.items():
        setattr(f, k, v)
    return f


def _edited(tmp_path, edit):
    f = ShipFactory()
    f.mad_edits = [edit]
    return f.write(tmp_path)


def _end_1e9(mad):
    mad.animations[-1].end = 1e9


def _fps(value):
    def edit(mad):
        mad.fps = value

    return edit


@pytest.mark.parametrize(
    "edit,field", [(_end_1e9, "endTime 1e+09"), (_fps(1e9), "1,000,000,000 fps (the .mad's framesPerSecond)")]
)
def test_export_refuses_at_once(tmp_path, cli, edit, field):
    shp = _edited(tmp_path, edit)
    t = time.monotonic()
    rc, out, err = cli("export", shp, "-o", tmp_path / "o.glb")
    assert time.monotonic() - t < 30  # a second of work plus a loaded machine's start-up; not a benchmark
    assert rc == 2, err
    line = err.strip()
    assert "\n" not in line and field in line and "samples, over the limit of 1,000,000" in line
    assert "--max-samples" in line
    assert not (tmp_path / "o.glb").exists()


def test_export_limit_can_be_raised_and_lowered(tmp_path, cli):
    shp = ShipFactory().write(tmp_path)
    rc, out, err = cli("export", shp, "-o", tmp_path / "a.glb", "--max-samples", "5")
    assert rc == 2 and "over the limit of 5:" in err
    rc, out, err = cli("export", shp, "-o", tmp_path / "a.glb", "--max-samples", "100000")
    assert rc == 0, err


@pytest.mark.parametrize(
    "edit,what",
    [
        (_end_1e9, "frames, over the limit of 10,000"),
        (_fps(1e9), "frames, over the limit of 10,000"),
        (_fps(float("inf")), "framesPerSecond"),
    ],
)
def test_gif_refuses_at_once(tmp_path, cli, edit, what):
    shp = _edited(tmp_path, edit)
    anim = "Wings_Open" if edit is _end_1e9 else "Wings_Close"
    rc, out, err = cli("render", shp, "--anim", anim, "-o", tmp_path / "c.gif")
    assert rc == 2, err
    assert what in err and err.count("\n") == 1 and "internal error" not in err
    assert not (tmp_path / "c.gif").exists()


def test_fps_inf_export_is_not_exit_3(tmp_path, cli):
    shp = _edited(tmp_path, _fps(float("inf")))
    rc, out, err = cli("export", shp, "-o", tmp_path / "o.glb")
    assert rc in (0, 2) and "internal error" not in err, err


def test_render_max_frames(tmp_path, cli):
    shp = ShipFactory().write(tmp_path)
    rc, out, err = cli("render", shp, "--anim", "Wings_Open", "-o", tmp_path / "c.gif", "--max-frames", "3")
    assert rc == 2 and "over the limit of 3" in err and "--max-frames" in err


def test_counts_in_float():
    limits.configure()
    with pytest.raises(limits.LimitError, match="1e\\+18 frames"):
        limits.clip_frames(1e9, 1e9, "clip")
    with pytest.raises(limits.LimitError, match="inf"):
        limits.check_rate(float("inf"), "framesPerSecond")
    with pytest.raises(limits.LimitError, match="nan"):
        limits.check_samples(float("nan"), 30, 3, "anim")
    assert limits.clip_frames(1.0, 30.0, "clip") == 31
    limits.configure(frames=5)
    try:
        with pytest.raises(limits.LimitError, match="limit of 5"):
            limits.clip_frames(1.0, 30.0, "clip")
    finally:
        limits.configure()
