"""Issue 15's render side: the defects a new user hit, and the animator's options.

Camera with a negative azimuth, GIF timing, interrupted sequences, ``madview demo`` from an
installed layout; light presets, backdrop, ``--up``, turntable, onion skin, focus, isolate and
the A/B compare; and the one offscreen pipeline render, snapshot and the fixture share.
GL runs on EGL: these tests fail, not skip, without it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from madview.cli import build_parser
from madview.cli import main as cli_main
from madview.model import SceneData
from madview.render import capture
from madview.render.capture import gif_timing, render_frames
from madview.render.headless import Headless
from madview.render.labels import project
from madview.render.offscreen import (
    Offscreen,
    Up,
    apply_up,
    difference_overlay,
    frame_clip,
    moving_objects,
    object_mask,
    onion_ghosts,
    subset_bounds,
    up_matrix,
)
from madview.render.renderer import LIGHT_PRESETS, Ghost, RenderOptions, light_preset
from madview.resources import assets_dir
from madview.scenario import Scenario, clip_duration, frames
from madview.ship import load_ship

ROOT = Path(__file__).resolve().parents[2]
FLEET = assets_dir() / "ships" / "R1"
SIZE = (320, 180)
BG = np.array([0.06, 0.065, 0.08]) * 255


def _ship(name):
    return load_ship(FLEET / f"{name}.shp")


def _poses(ship, anim, times):
    return np.stack([f.pose.world for f in frames(ship, Scenario(anim=anim), times)])


def _covered(img, tol=6):
    """bool (h, w): pixels that are not the flat default background."""
    return np.abs(img[..., :3].astype(float) - BG).max(axis=2) > tol


@pytest.fixture(scope="module")
def off():
    o = Offscreen("egl")
    yield o
    o.close()


def _gif_ms(path) -> tuple[int, int]:
    im = Image.open(path)
    n = total = 0
    try:
        while True:
            total += im.info["duration"]
            n += 1
            im.seek(im.tell() + 1)
    except EOFError:
        pass
    return n, total


# ----------------------------------------------------------------------------- defects


def test_camera_with_a_negative_azimuth_parses():
    parser, _ = build_parser()
    for value in ("-25,20", "-25,-20,300", "-.5,10"):
        args = parser.parse_args(["render", "x.shp", "--camera", value, "-o", "x.png"])
        assert args.camera == value


def test_camera_negative_azimuth_renders_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "c.png"
    rc = cli_main(
        ["render", str(FLEET / "Kestrel.shp"), "--camera", "-25,20", "-o", str(out), "--size", "64x36"]
    )
    assert rc == 0 and out.exists()
    # the same picture as the equivalent '=' spelling, which always parsed
    out2 = tmp_path / "c2.png"
    assert (
        cli_main(
            ["render", str(FLEET / "Kestrel.shp"), "--camera=-25,20", "-o", str(out2), "--size", "64x36"]
        )
        == 0
    )
    assert np.array_equal(np.asarray(Image.open(out)), np.asarray(Image.open(out2)))


@pytest.mark.parametrize("n,fps", [(30, 30.0), (61, 30.0), (45, 24.0), (7, 12.5), (90, 60.0)])
def test_gif_timing_sums_to_the_clip(n, fps):
    keep, delays = gif_timing(n, fps)
    assert abs(sum(delays) - 1000.0 * n / fps) <= 10.0
    assert all(d % 10 == 0 and d >= 20 for d in delays)
    assert keep[0] == 0 and keep == sorted(set(keep))


def test_gif_lasts_as_long_as_the_clip_and_says_its_fps(tmp_path, capsys):
    out = tmp_path / "k.gif"
    rc = cli_main(
        [
            "render",
            str(FLEET / "Kestrel.shp"),
            "--anim",
            "Wings_Open",
            "--frames",
            "30",
            "--fps",
            "30",
            "-o",
            str(out),
            "--size",
            "64x36",
        ]
    )
    assert rc == 0
    n, ms = _gif_ms(out)
    assert abs(ms - 1000) <= 10, ms  # was 30 ms a frame: 900 ms, 11 % fast
    said = capsys.readouterr().out
    assert "30 fps" in said and "delays of 30 and 40 ms" in said
    # a whole clip: the GIF lasts frames / fps
    out = tmp_path / "whole.gif"
    ship = _ship("Kestrel")
    assert (
        cli_main(
            ["render", str(FLEET / "Kestrel.shp"), "--anim", "Wings_Close", "-o", str(out), "--size", "64x36"]
        )
        == 0
    )
    n, ms = _gif_ms(out)
    dur = clip_duration(ship, Scenario(anim="Wings_Close"))
    frames_rendered = int(round(dur * ship.mad.fps)) + 1
    assert abs(ms - 1000.0 * frames_rendered / ship.mad.fps) <= 10


def test_gif_above_50_fps_drops_frames_and_keeps_its_length(tmp_path, capsys):
    out = tmp_path / "fast.gif"
    assert (
        cli_main(
            [
                "render",
                str(FLEET / "Kestrel.shp"),
                "--anim",
                "Wings_Open",
                "--frames",
                "60",
                "--fps",
                "60",
                "-o",
                str(out),
                "--size",
                "64x36",
            ]
        )
        == 0
    )
    n, ms = _gif_ms(out)
    assert abs(ms - 1000) <= 10 and n < 60
    assert "dropped" in capsys.readouterr().out


def test_interrupted_sequence_leaves_no_partial_frames(tmp_path, monkeypatch):
    ship = _ship("Kestrel")
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Wings_Open", [i / 10 for i in range(6)])
    from madview.render import renderer as rmod

    real = rmod.Renderer.render
    calls = {"n": 0}

    def stop_at_the_fourth(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 4:
            import time

            for _ in range(500):  # frames are written on a second thread: let the first 3 land
                if len(list(tmp_path.glob("f_*.png"))) == 3:
                    break
                time.sleep(0.01)
            assert len(list(tmp_path.glob("f_*.png"))) == 3
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(rmod.Renderer, "render", stop_at_the_fourth)
    said = []
    with pytest.raises(KeyboardInterrupt):
        render_frames(scene, poses, tmp_path / "f_{:03d}.png", size=(64, 36), backend="egl", warn=said.append)
    assert calls["n"] == 4
    assert sorted(os.listdir(tmp_path)) == []  # 3 frames were written, then removed
    assert said and "removed the 3 frame(s)" in said[0]


# ----------------------------------------------------------------------------- one pipeline


def test_render_and_headless_share_one_pipeline(tmp_path):
    assert issubclass(Headless, Offscreen)
    ship = _ship("Halberd")
    sc = Scenario(anim="Gun_Open")
    with Headless("egl") as hl:
        fr = hl.framing(ship, sc, [0.5], size=SIZE)
        a = hl.images(ship, sc, [0.5], size=SIZE, camera=fr)[0]
    scene = SceneData.from_ship(ship)
    out = tmp_path / "a.png"
    render_frames(scene, _poses(ship, "Gun_Open", [0.5]), out, size=SIZE, backend="egl", camera=fr.camera)
    b = np.asarray(Image.open(out).convert("RGBA"))
    assert np.array_equal(a, b)


# ----------------------------------------------------------------------------- light and look


def test_light_presets_differ_and_studio_leaves_no_face_black(off):
    ship = _ship("Bastion")
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Door_Open", [1.0])
    imgs = {}
    for name in LIGHT_PRESETS:
        opts = RenderOptions(lighting=light_preset(name), grid=False, axes=False)
        imgs[name] = [
            next(off.frames(scene, poses, SIZE, frame_clip(scene, poses, SIZE, angles=(az, el)), opts))
            for az, el in ((-35, 25), (150, 20), (90, -40))
        ]
    for a in LIGHT_PRESETS:
        for b in LIGHT_PRESETS:
            if a < b:
                assert not np.array_equal(imgs[a][0], imgs[b][0])
    for img in imgs["studio"]:
        ship_px = _covered(img)
        assert ship_px.sum() > 2000
        dark = img[..., :3].max(axis=2) < 24
        assert (dark & ship_px).sum() / ship_px.sum() < 0.002  # no black faces, from any side
    no_ambient = RenderOptions(lighting=light_preset("key", ambient=0.0), grid=False, axes=False)
    dim = next(off.frames(scene, poses, SIZE, frame_clip(scene, poses, SIZE, angles=(150, 20)), no_ambient))
    assert ((dim[..., :3].max(axis=2) < 24) & _covered(dim)).sum() > (
        (imgs["key"][1][..., :3].max(axis=2) < 24) & _covered(imgs["key"][1])
    ).sum()


def test_every_rig_size_draws_and_a_dark_light_changes_nothing(off):
    # the mesh program is compiled per number of lights (and per sidedness): a rig of 0 to 4
    # lights each gets its own, with its uniform arrays sized to it. A light of no colour and
    # no highlight adds exactly nothing, so with it the picture is the same to the byte, and
    # Lantern's two-sided glass and one-sided hull are drawn by both kinds of program.
    from dataclasses import replace

    from madview.render.renderer import MAX_LIGHTS, Light

    ship = _ship("Lantern")
    scene = SceneData.from_ship(ship)
    assert {m.two_sided for m in scene.materials} == {True, False}
    poses = scene.rest_world()[None]
    shots = frame_clip(scene, poses, SIZE, angles=(-35, 25))
    dark = Light((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.0)
    studio = light_preset("studio")
    four = studio.lights + (Light((0.0, -0.6, 0.8), (0.30, 0.25, 0.20), 0.5),)  # a low warm bounce
    assert len(four) == MAX_LIGHTS
    seen = []
    for n in range(MAX_LIGHTS + 1):
        base = replace(studio, lights=four[:n])
        img = next(
            off.frames(scene, poses, SIZE, shots, RenderOptions(lighting=base, grid=False, axes=False))
        )
        assert _covered(img).sum() > 2000, n  # lit or not, the ship is there (the ambient term)
        seen.append(img)
        if n < MAX_LIGHTS:
            more = replace(base, lights=base.lights + (dark,))
            img2 = next(
                off.frames(scene, poses, SIZE, shots, RenderOptions(lighting=more, grid=False, axes=False))
            )
            assert np.array_equal(img, img2), n
    for a in range(MAX_LIGHTS):  # each light of the rig shows
        assert not np.array_equal(seen[a], seen[a + 1]), a


def test_headlight_follows_the_camera_key_light_stays_on_the_ship(off):
    ship = _ship("Bastion")
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Door_Open", [0.0])

    def mean_lit(light, az):
        opts = RenderOptions(lighting=light_preset(light), grid=False, axes=False)
        img = next(off.frames(scene, poses, SIZE, frame_clip(scene, poses, SIZE, angles=(az, 20)), opts))
        m = _covered(img)
        return img[..., :3][m].mean()

    # a headlight lights whatever side is seen about equally; a key fixed in front of the nose does not
    head = [mean_lit("headlight", az) for az in (0, 180)]
    key = [mean_lit("key", az) for az in (0, 180)]
    assert abs(head[0] - head[1]) < abs(key[0] - key[1])
    assert key[0] > key[1] + 10


def test_background_gradient(off, tmp_path):
    out = tmp_path / "bg.png"
    assert (
        cli_main(
            [
                "render",
                str(FLEET / "Kestrel.shp"),
                "-o",
                str(out),
                "--size",
                "64x36",
                "--background",
                "ff0000,0000ff",
                "--no-grid",
                "--no-axes",
            ]
        )
        == 0
    )
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert img[0, 0, 0] > 240 and img[0, 0, 2] < 15
    assert img[-1, 0, 2] > 240 and img[-1, 0, 0] < 15
    with pytest.raises(SystemExit):
        pass_ = cli_main(
            ["render", str(FLEET / "Kestrel.shp"), "-o", str(tmp_path / "x.png"), "--background", "red"]
        )
        raise SystemExit(pass_)


def test_up_override_turns_the_ship(off):
    r = up_matrix(Up.PLUS_Y)
    assert np.allclose(r[:3, :3] @ [0, 1, 0], [1, 0, 0])
    assert np.allclose(up_matrix(Up.MINUS_X)[:3, :3] @ [-1, 0, 0], [1, 0, 0])
    assert np.allclose(up_matrix(Up.PLUS_Z)[:3, :3] @ [0, 0, 1], [1, 0, 0])
    assert np.array_equal(up_matrix(Up.PLUS_X), np.eye(4, dtype=np.float32))
    ship = _ship("Halberd")  # long along +z (its nose): with --up +z it stands up
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Gun_Open", [0.0])
    opts = RenderOptions(grid=False, axes=False)
    lying = next(off.frames(scene, poses, SIZE, None, opts))
    stood = apply_up(poses, Up.PLUS_Z)
    standing = next(off.frames(scene, stood, SIZE, None, opts))
    ys, xs = np.nonzero(_covered(lying))
    ys2, xs2 = np.nonzero(_covered(standing))
    assert (xs.max() - xs.min()) > (ys.max() - ys.min())
    assert (ys2.max() - ys2.min()) > 1.5 * (xs2.max() - xs2.min())


def test_turntable_turns_once_and_keeps_the_ship_in_view():
    ship = _ship("Kestrel")
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Wings_Open", [i / 8 for i in range(8)])
    shots = frame_clip(scene, poses, SIZE, turns=1.0)
    az = np.array([c.azimuth for c in shots.cameras])
    steps = (np.diff(az) + 180) % 360 - 180
    assert len(shots.cameras) == 8 and np.allclose(steps, 45.0)
    lo, hi = scene.bounds(poses)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    for cam in shots.cameras:
        px, vis = project(corners, cam, SIZE)
        assert vis.all()
    two = frame_clip(scene, poses, SIZE, turns=2.0)
    assert np.allclose((np.diff([c.azimuth for c in two.cameras]) + 180) % 360 - 180, 90.0)


# ----------------------------------------------------------------------------- onion skin, focus, isolate, A/B


def test_ghosts_show_where_moving_parts_were(off):
    ship = _ship("Kestrel")
    scene = SceneData.from_ship(ship)
    times = [0.5]

    def at(ts):
        return _poses(ship, "Wings_Open", ts)

    poses = at(times)
    ghosts = onion_ghosts(at, times, offsets=[-0.2, 0.2], span=(0.0, 1.5))
    assert len(ghosts) == 1 and len(ghosts[0]) == 2
    moving = moving_objects(at(list(np.linspace(0, 1.5, 12))))
    assert moving.any() and not moving.all()  # the wings move, the hull does not
    for g in ghosts[0]:
        assert np.array_equal(g.objects, moving)
    shots = frame_clip(scene, at([0.0, 0.5, 1.0, 1.5]), SIZE)
    plain = next(off.frames(scene, poses, SIZE, shots))
    skin = next(off.frames(scene, poses, SIZE, shots, ghosts=ghosts))
    changed = np.abs(plain.astype(int) - skin.astype(int)).max(axis=2) > 16
    assert changed.sum() > 200
    # the tint: earlier ghosts are blue, later ones orange
    d = skin.astype(int) - plain.astype(int)
    assert (d[..., 2][changed] > 0).any() and (d[..., 0][changed] > 0).any()
    # ghosts only of what moves: on a still pose nothing is added
    still = onion_ghosts(lambda ts: np.repeat(poses, len(ts), axis=0), [0.0, 0.1], offsets=[-0.1, 0.1])
    assert still == [[], []]
    # ghosts at every key: the same key poses behind each frame
    keyed = onion_ghosts(at, [0.0, 0.75], key_times=[0.0, 0.5, 1.0, 1.5])
    assert 2 <= len(keyed[0]) <= 4 and len(keyed[1]) == 4
    assert isinstance(keyed[1][0], Ghost)


def test_render_ghosts_cli(tmp_path):
    out = tmp_path / "g.png"
    assert (
        cli_main(
            [
                "render",
                str(FLEET / "Kestrel.shp"),
                "--anim",
                "Wings_Open",
                "--time",
                "0.6",
                "--ghosts",
                "3",
                "-o",
                str(out),
                "--size",
                "160x90",
            ]
        )
        == 0
    )
    out2 = tmp_path / "g2.png"
    assert (
        cli_main(
            [
                "render",
                str(FLEET / "Kestrel.shp"),
                "--anim",
                "Wings_Open",
                "--time",
                "0.6",
                "-o",
                str(out2),
                "--size",
                "160x90",
            ]
        )
        == 0
    )
    assert not np.array_equal(np.asarray(Image.open(out)), np.asarray(Image.open(out2)))
    assert (
        cli_main(
            [
                "render",
                str(FLEET / "Kestrel.shp"),
                "--anim",
                "Wings_Open",
                "--ghosts",
                "keys",
                "-o",
                str(tmp_path / "k.gif"),
                "--size",
                "64x36",
                "--frames",
                "4",
            ]
        )
        == 0
    )
    assert (
        cli_main(["render", str(FLEET / "Kestrel.shp"), "--ghosts", "many", "-o", str(tmp_path / "x.png")])
        == 2
    )


def test_focus_frames_the_object_over_the_clip(off):
    ship = _ship("Halberd")
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Gun_Open", list(np.linspace(0, clip_duration(ship, Scenario(anim="Gun_Open")), 9)))
    mask = object_mask(scene, "Turret(1)")
    names = [scene.object_names[i] for i in np.flatnonzero(mask)]
    assert names == ["Turret(1)", "Barrel(1)", "Barrel(2)"]
    shots = frame_clip(scene, poses, SIZE, focus=mask)
    lo, hi = subset_bounds(scene, poses, mask)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    px, vis = project(corners, shots.cameras[0], SIZE)
    assert vis.all()  # the object's box over the whole clip is in view ...
    span = px.max(0) - px.min(0)
    assert span[0] > 0.6 * SIZE[0] or span[1] > 0.6 * SIZE[1]  # ... and fills the frame
    # the whole ship would not fit: the framing is the turret's, not the ship's
    lo_s, hi_s = scene.bounds(poses)
    ship_corners = np.array(
        [[x, y, z] for x in (lo_s[0], hi_s[0]) for y in (lo_s[1], hi_s[1]) for z in (lo_s[2], hi_s[2])]
    )
    assert not project(ship_corners, shots.cameras[0], SIZE)[1].all()
    with pytest.raises(Exception, match="no such object"):
        object_mask(scene, "Nope")


def test_isolate_draws_only_that_object(off):
    ship = _ship("Halberd")
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Gun_Open", [1.0])
    mask = object_mask(scene, "Turret(1)", children=False)
    assert mask.sum() == 1
    opts = RenderOptions(grid=False, axes=False)
    shots = frame_clip(scene, poses, SIZE)
    img = next(off.frames(scene, poses, SIZE, shots, opts, visible=mask))
    lo, hi = subset_bounds(scene, poses, mask)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    px, _ = project(corners, shots.cameras[0], SIZE)
    ys, xs = np.nonzero(_covered(img))
    assert len(xs) > 20
    assert xs.min() >= px[:, 0].min() - 2 and xs.max() <= px[:, 0].max() + 2
    assert ys.min() >= px[:, 1].min() - 2 and ys.max() <= px[:, 1].max() + 2


def test_compare_side_by_side_in_sync(tmp_path, capsys):
    a = FLEET / "Kestrel.shp"
    out = tmp_path / "ab.png"
    assert (
        cli_main(
            [
                "render",
                str(a),
                "--anim",
                "Wings_Open",
                "--time",
                "0.5",
                "--compare",
                str(a),
                "-o",
                str(out),
                "--size",
                "160x90",
                "--diff",
            ]
        )
        == 0
    )
    assert "480x90" in capsys.readouterr().out
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (90, 480, 3)
    left, right, diff = img[:, :160], img[:, 160:320], img[:, 320:]
    # one camera, one time: the same ship gives the same halves (below the "A"/"B" labels)
    assert np.array_equal(left[16:], right[16:]) and not np.array_equal(left[:16], right[:16])
    magenta = (diff[..., 0] > 200) & (diff[..., 1] < 80) & (diff[..., 2] > 150)
    assert magenta.sum() == 0
    # B at another time of its own: the halves differ, and the overlay marks where
    ship = _ship("Kestrel")
    scene = SceneData.from_ship(ship)
    pa, pb = _poses(ship, "Wings_Open", [0.2]), _poses(ship, "Wings_Open", [1.2])
    with Offscreen("egl") as off:
        shots = frame_clip(scene, pa, (160, 90), also=[(scene, pb)])
        ab = next(off.frames(scene, pa, (160, 90), shots, compare=(scene, pb), diff=True))
        only_a = next(off.frames(scene, pa, (160, 90), shots))
    assert ab.shape == (90, 480, 4)
    assert np.array_equal(ab[:, :160], only_a)
    assert not np.array_equal(ab[:, :160], ab[:, 160:320])
    ov = difference_overlay(ab[:, :160], ab[:, 160:320])
    assert np.array_equal(ov, ab[:, 320:])
    assert ((ov[..., 0] == 255) & (ov[..., 1] == 40)).sum() > 50


def test_compare_needs_the_animation_in_b(tmp_path, capsys):
    rc = cli_main(
        [
            "render",
            str(FLEET / "Kestrel.shp"),
            "--anim",
            "Wings_Open",
            "--compare",
            str(FLEET / "Halberd.shp"),
            "-o",
            str(tmp_path / "x.png"),
        ]
    )
    assert rc == 2 and "no animation" in capsys.readouterr().err


def test_capture_has_no_per_frame_rgb_copy():
    rgb = np.zeros((4, 6, 3), np.uint8)
    assert capture._rgb(rgb) is rgb


# ----------------------------------------------------------------------------- clip anti-aliasing (issue 18)


def test_fxaa_smooths_edges_towards_msaa(off):
    ship = _ship("Kestrel")
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Wings_Open", [0.5])
    size = (480, 270)
    shots = frame_clip(scene, poses, size)
    msaa = next(off.frames(scene, poses, size, shots, samples=4)).astype(int)
    none = next(off.frames(scene, poses, size, shots, samples=0)).astype(int)
    off.fxaa = True
    try:
        fxaa = next(off.frames(scene, poses, size, shots, samples=0)).astype(int)
    finally:
        off.fxaa = False
    assert fxaa.shape == none.shape and (fxaa[..., 3] == 255).all()
    changed = np.abs(fxaa - none).max(axis=2) > 0
    assert 0.002 < changed.mean() < 0.2  # only pixels on edges move
    # and the picture moves towards what MSAA shows (measured: 0.92 vs 1.03 mean error per channel)
    rgb = slice(0, 3)
    assert np.abs(fxaa - msaa)[..., rgb].mean() < 0.95 * np.abs(none - msaa)[..., rgb].mean()


@pytest.mark.parametrize(
    "argv,clip,want",
    [
        ([], False, (4, False)),
        ([], True, (0, True)),
        (["--aa", "msaa"], True, (4, False)),
        (["--samples", "8"], True, (8, False)),
        (["--samples", "0"], False, (0, False)),
        (["--aa", "none"], True, (0, False)),
        (["--aa", "fxaa"], False, (0, True)),
    ],
)
def test_clips_default_to_fxaa_one_image_to_msaa(argv, clip, want):
    from madview.commands._options import antialiasing

    parser, _ = build_parser()
    args = parser.parse_args(["render", "x.shp", "-o", "x.png", *argv])
    assert antialiasing(args, clip) == want


def test_msaa_with_fxaa_is_a_usage_error(tmp_path, capsys):
    rc = cli_main(
        [
            "render",
            str(FLEET / "Kestrel.shp"),
            "-o",
            str(tmp_path / "x.png"),
            "--aa",
            "fxaa",
            "--samples",
            "4",
        ]
    )
    assert rc == 2 and "MSAA" in capsys.readouterr().err


def test_isolate_applies_to_the_wireframe_too(off):
    ship = _ship("Halberd")
    scene = SceneData.from_ship(ship)
    poses = _poses(ship, "Gun_Open", [1.0])
    mask = object_mask(scene, "Turret(1)", children=False)
    shots = frame_clip(scene, poses, SIZE)
    opts = RenderOptions(grid=False, axes=False, shaded=False, wireframe=True, markers=False)
    img = next(off.frames(scene, poses, SIZE, shots, opts, visible=mask))
    lo, hi = subset_bounds(scene, poses, mask)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    px, _ = project(corners, shots.cameras[0], SIZE)
    ys, xs = np.nonzero(_covered(img))
    assert len(xs) > 20
    assert xs.min() >= px[:, 0].min() - 2 and xs.max() <= px[:, 0].max() + 2


def test_headless_focus_for_snapshot_views():
    ship = _ship("Halberd")
    sc = Scenario(anim="Gun_Open")
    whole = Headless.framing(ship, sc, [0.0, 1.0], size=SIZE)
    turret = Headless.framing(ship, sc, [0.0, 1.0], size=SIZE, focus="Turret(1)")
    assert turret.camera.distance < 0.5 * whole.camera.distance
    assert np.array_equal(turret.bounds[0], whole.bounds[0])  # the grid stays the ship's
    with Headless("egl") as hl:
        a = hl.images(ship, sc, [1.0], size=SIZE, focus="Turret(1)", frame_over_times=[0.0, 1.0])[0]
        b = hl.images(ship, sc, [1.0], size=SIZE, camera=turret)[0]
    assert np.array_equal(a, b)
