"""``make demo``: play the demo fighter's Wings_Open in the window; headless, write a GIF and a contact sheet.

With a display (Windows, macOS, or ``DISPLAY``/``WAYLAND_DISPLAY`` set, and a window that opens),
this is ``madview Kestrel.shp --anim Wings_Open``. Without one — a fresh server,
CI — it renders that animation to ``demo.gif`` and the fleet to
``demo_fleet.png`` in the current folder (never overwriting: it numbers new
files instead) and prints where it wrote them.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: how long demo.gif holds the open wings before it loops back to the folded ones (seconds): the
#: clip does not loop, so without a hold the GIF would jump from open to folded at once
END_HOLD_S = 0.5

FLEET = [
    ("Kestrel", "Wings_Open"),
    ("Halberd", "Gun_Open"),
    ("Bastion", "Door_Open"),
    ("Lantern", "Dish_Spin"),
]


def _fresh(path: Path) -> Path:
    """``path`` if it does not exist, else ``stem_2.ext``, ``stem_3.ext``, ..."""
    if not path.exists():
        return path
    i = 2
    while True:
        cand = path.with_name(f"{path.stem}_{i}{path.suffix}")
        if not cand.exists():
            return cand
        i += 1


def ship_path(name: str) -> Path:
    from madview.resources import assets_dir

    return assets_dir() / "ships" / "R1" / f"{name}.shp"


def gif_times(duration: float, fps: float, hold: float = END_HOLD_S) -> list[float]:
    """The times demo.gif shows: the clip at ``fps`` (its last frame at its end), then that end
    again so that the end pose is shown ``hold`` seconds in all (its own frame included)."""
    n = int(round(duration * fps)) + 1
    extra = max(int(round(hold * fps)) - 1, 0)
    return [min(i / fps, duration) for i in range(n)] + [duration] * extra


def headless(out_dir: Path = Path(".")) -> tuple[Path, Path]:
    from PIL import Image

    from madview.render.capture import open_writer
    from madview.render.headless import Headless, contact_sheet
    from madview.render.renderer import RenderOptions
    from madview.scenario import Scenario, clip_duration
    from madview.ship import load_ship

    gif = _fresh(out_dir / "demo.gif")
    sheet_path = _fresh(out_dir / "demo_fleet.png")
    tiles = []
    with Headless() as hl:
        kestrel = load_ship(ship_path("Kestrel"))
        sc = Scenario(anim="Wings_Open")
        assert kestrel.mad is not None  # the demo fleet's Kestrel has its animation
        fps = float(kestrel.mad.fps)
        times = gif_times(clip_duration(kestrel, sc), fps)
        imgs = hl.images(kestrel, sc, times, size=(640, 360))
        with open_writer(gif, fps=fps, n_frames=len(imgs)) as w:
            for im in imgs:
                w.append(im)
        opts = RenderOptions(axes=False)
        for name, anim in FLEET:
            ship = load_ship(ship_path(name))
            sc = Scenario(anim=anim)
            dur = clip_duration(ship, sc)
            ts = [0.0, dur / 2, dur]
            for t, img in zip(ts, hl.images(ship, sc, ts, size=(400, 225), options=opts)):
                tiles.append((f"{name}  {anim}  t={t:.2f}s", img))
    Image.fromarray(contact_sheet(tiles, columns=3)).save(sheet_path, optimize=False)
    return gif, sheet_path


def has_display() -> bool:
    """Whether to try the window first: Windows and macOS always have a desktop to try (a window
    that does not open falls back to headless); on Linux and the BSDs, X11 or Wayland must be named."""
    if sys.platform in ("win32", "darwin"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(path: Path, anim: str | None) -> bool:
    """Open the viewer on ``path`` with ``anim`` playing (``madview view``); False, said on
    stderr, when no window could open."""
    from madview.commands import view as view_command
    from madview.commands._options import namespace
    from madview.errors import MadviewError

    try:
        view_command.run(namespace(view_command.add_arguments, ship=str(path), anim=anim))
    except MadviewError as e:
        print(f"madview: {e}", file=sys.stderr)
        print("madview: no usable display; rendering the demo headless instead", file=sys.stderr)
        return False
    return True


def play(headless_only: bool = False) -> int:
    """The fighter's Wings_Open in the window; without one (or ``headless_only``), the GIF and
    the contact sheet."""
    if has_display() and not headless_only and view(ship_path("Kestrel"), "Wings_Open"):
        return 0
    print("madview demo: no display, rendering headless ...")
    try:
        gif, sheet = headless()
    except Exception as e:  # one line, never a traceback
        from madview.errors import MadviewError

        if isinstance(e, MadviewError):
            print(f"madview: {e}", file=sys.stderr)
            return 2
        raise
    print(f"wrote {gif.resolve()}  (the fighter's Wings_Open)")
    print(f"wrote {sheet.resolve()}  (the fleet: start, middle, end of each ship's animation)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m madview.demo_run [--headless]`` (``make demo``)."""
    return play(headless_only="--headless" in (sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    raise SystemExit(main())
