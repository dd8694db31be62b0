"""Write rendered frames: one PNG, a numbered PNG sequence, a GIF or an MP4; and render a clip to one.

Outputs by the name given:

- ``shot.png``                 one image
- ``frame_{:04d}.png``         a sequence (``str.format`` with the frame number from 0;
  ``frame_%04d.png`` works too)
- ``clip.gif``                 an animated GIF (Pillow; one 255-colour palette, median cut
  of the first frame, no dithering: deterministic and flicker-free)
- ``clip.mp4``                 H.264 (imageio-ffmpeg, yuv420p, bit-exact flags)

Existing outputs are never overwritten unless ``force=True`` (the policy of
:mod:`madview.safefile`, checked before anything is rendered). Files are
written to a temporary name beside the target and renamed into place, so a failed
render leaves no half-written file. PNGs carry no timestamp or other metadata: the same
pixels give the same bytes. A progress bar (tqdm) appears only when stderr is a terminal.
"""

from __future__ import annotations

import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from madview.errors import RenderError, UsageError
from madview.safefile import check_targets, temp_beside

__all__ = [
    "FrameWriter",
    "describe_gif_timing",
    "gif_timing",
    "RenderResult",
    "check_outputs",
    "frame_paths",
    "open_writer",
    "output_kind",
    "progress_bar",
    "render_frames",
    "write_png",
]


_PRINTF = re.compile(r"%(0?\d*)d")


def _pattern(path: str) -> str | None:
    """A ``str.format`` pattern for a sequence name, or None for a plain file name."""
    s = str(path)
    if _PRINTF.search(s):
        s = _PRINTF.sub(lambda m: "{:" + (m.group(1) or "") + "d}", s, count=1)
    if "{" in s and "}" in s:
        try:
            a, b = s.format(0), s.format(1)
        except (IndexError, KeyError, ValueError):
            raise UsageError(
                f"output pattern {path!r} is not a valid frame pattern like frame_{{:04d}}.png"
            ) from None
        if a == b:
            raise UsageError(f"output pattern {path!r} does not depend on the frame number")
        return s
    return None


def output_kind(path: str | os.PathLike) -> str:
    """``"png"``, ``"sequence"``, ``"gif"`` or ``"mp4"`` from an output name; UsageError otherwise."""
    s = str(path)
    ext = os.path.splitext(s)[1].lower()
    if ext == ".png":
        return "sequence" if _pattern(s) is not None else "png"
    if _pattern(s) is not None:
        raise UsageError(f"output {s!r}: frame patterns are for .png sequences only")
    if ext == ".gif":
        return "gif"
    if ext == ".mp4":
        return "mp4"
    raise UsageError(
        f"output {s!r}: the name must end in .png, .gif or .mp4 (or be a pattern like frame_{{:04d}}.png)"
    )


def frame_paths(pattern: str | os.PathLike, n: int) -> list[Path]:
    """The files a sequence pattern names for frames 0..n-1."""
    pat = _pattern(str(pattern))
    if pat is None:
        raise UsageError(f"output {str(pattern)!r} is not a frame pattern like frame_{{:04d}}.png")
    return [Path(pat.format(i)) for i in range(n)]


def check_outputs(path: str | os.PathLike, n_frames: int = 1, force: bool = False) -> list[Path]:
    """The files an output will write, checked (:func:`madview.safefile.check_targets`); UsageError if bad."""
    kind = output_kind(path)
    paths = frame_paths(path, n_frames) if kind == "sequence" else [Path(path)]
    check_targets(paths, force)
    return paths


def _rgb(frame: np.ndarray) -> np.ndarray:
    a = np.asarray(frame)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] not in (3, 4):
        raise RenderError(f"capture: frames must be uint8 (h, w, 3|4), got {a.dtype} {a.shape}")
    if a.shape[2] == 3 and a.flags.c_contiguous:
        return a  # read as RGB by GL: nothing to copy
    return np.ascontiguousarray(a[..., :3])


#: the shortest GIF frame delay players honour (browsers show 0 and 10 ms delays at 100 ms)
GIF_MIN_DELAY_CS = 2


def gif_timing(n: int, fps: float, min_cs: int = GIF_MIN_DELAY_CS) -> tuple[list[int], list[int]]:
    """(frames kept, delay of each in ms) so a GIF of ``n`` frames at ``fps`` lasts ``n / fps``.

    GIF delays count centiseconds, so 30 fps cannot be 33.3 ms a frame: each frame is shown
    until the clip's own time rounds to its successor's start (30 fps: 30, 40, 30, 30, 40, ...
    ms), and the whole GIF lasts ``n / fps`` to within 5 ms. Above 1000 / (10 * ``min_cs``) fps
    (50) a frame would get less than ``min_cs`` centiseconds: those frames are dropped (the
    kept ones stay on the clip's times), as players slow shorter delays down.
    """
    if n <= 0:
        return [], []
    starts = [int(round(100.0 * i / fps)) for i in range(n + 1)]  # centiseconds; starts[n]: the end
    keep = [0]
    for i in range(1, n):
        if starts[i] - starts[keep[-1]] >= min_cs and starts[n] - starts[i] >= min(
            min_cs, starts[n] - starts[keep[-1]]
        ):
            keep.append(i)
    ends = keep[1:] + [n]
    delays = [(starts[b] - starts[a]) * 10 for a, b in zip(keep, ends)]
    if delays and delays[-1] <= 0:  # a one-frame clip shorter than a centisecond
        delays[-1] = 10
    return keep, delays


def describe_gif_timing(n: int, fps: float) -> str:
    """What :func:`gif_timing` chose, in words: ``"30 fps (delays of 30 and 40 ms), 2.03 s"``."""
    keep, delays = gif_timing(n, fps)
    total = sum(delays) / 1000.0
    used = len(keep) / total if total > 0 else fps
    kinds = sorted(set(delays))
    how = " and ".join(str(d) for d in kinds) if len(kinds) <= 3 else f"{kinds[0]}..{kinds[-1]}"
    rate = (
        f"{fps:g} fps"
        if len(keep) == n
        else f"{used:.3g} fps ({n - len(keep)} of {n} frames at {fps:g} fps "
        "dropped: GIF delays are 10 ms steps and players slow delays under 20 ms)"
    )
    return f"GIF at {rate}, delays of {how} ms, {total:.3f} s"


def _save_png(path: Path, frame: np.ndarray) -> None:
    from madview.render.png import write_png_file  # numpy + zlib: no Pillow import before the first PNG

    a = np.asarray(frame)
    if a.dtype != np.uint8 or a.ndim not in (2, 3):
        raise RenderError(f"capture: a PNG wants uint8 pixels (h, w[, 3|4]), got {a.dtype} {a.shape}")
    if a.ndim == 3 and a.shape[2] == 4 and (a[..., 3] == 255).all():
        a = a[..., :3]  # opaque: store RGB (smaller, same pixels)
    tmp = temp_beside(path, ".png")
    try:
        # no ancillary chunks, no timestamp: identical pixels give identical bytes
        write_png_file(tmp, a)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_png(path: str | os.PathLike, rgba: np.ndarray, force: bool = False) -> Path:
    """One image to ``path`` (refuses to overwrite unless ``force``). Returns the path."""
    p = Path(path)
    if output_kind(p) != "png":
        raise UsageError(f"write_png: {str(p)!r} is not a plain .png name")
    check_outputs(p, 1, force)
    _save_png(p, rgba)
    return p


class FrameWriter:
    """Takes frames one by one (``append``), writes on ``close`` (or as it goes). A context manager."""

    kind = "?"

    def __init__(self, path: Path, fps: float):
        self.path = path
        self.fps = float(fps)
        self.frames = 0
        self.written: list[Path] = []
        self.removed: list[Path] = []  # files written, then removed because the render stopped
        self.note = ""

    def append(self, frame: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> list[Path]:
        return self.written

    def abort(self) -> None:
        """Drop what is not yet written (an error mid-render)."""

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()


class _PngWriter(FrameWriter):
    kind = "png"

    def append(self, frame):
        if self.frames:
            raise UsageError(
                f"output {str(self.path)!r} holds one image; use a pattern like frame_{{:04d}}.png "
                "for several frames"
            )
        _save_png(self.path, frame)
        self.frames += 1
        self.written.append(self.path)


class _SequenceWriter(FrameWriter):
    kind = "sequence"

    def __init__(self, path, fps, force):
        super().__init__(path, fps)
        pattern = _pattern(str(path))
        if pattern is None:
            raise UsageError(f"output {str(path)!r} is not a frame pattern like frame_{{:04d}}.png")
        self.pattern = pattern
        self.force = force

    def append(self, frame):
        p = Path(self.pattern.format(self.frames))
        check_targets([p], self.force)
        _save_png(p, frame)
        self.frames += 1
        self.written.append(p)

    def abort(self):
        """An interrupted sequence is no sequence: remove the frames this render wrote."""
        for p in self.written:
            try:
                p.unlink()
                self.removed.append(p)
            except FileNotFoundError:
                pass
        self.written = []


class _GifWriter(FrameWriter):
    kind = "gif"

    def __init__(self, path, fps):
        super().__init__(path, fps)
        self._images = []
        self._palette = None

    def append(self, frame):
        from PIL import Image

        img = Image.fromarray(_rgb(frame))
        if self._palette is None:
            self._palette = img.quantize(
                colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
            )
            q = self._palette
        else:
            q = img.quantize(palette=self._palette, dither=Image.Dither.NONE)
        self._images.append(q)
        self.frames += 1

    def close(self):
        if self._images and not self.written:
            keep, delays = gif_timing(len(self._images), self.fps)
            images = [self._images[i] for i in keep]
            self.note = describe_gif_timing(len(self._images), self.fps)
            tmp = temp_beside(self.path, ".gif")
            try:
                # a list of delays: Pillow merges identical neighbours and adds their delays up
                images[0].save(
                    tmp,
                    format="GIF",
                    save_all=True,
                    append_images=images[1:],
                    duration=delays if len(delays) > 1 else delays[0],
                    loop=0,
                    optimize=False,
                )
                os.replace(tmp, self.path)
            except BaseException:
                tmp.unlink(missing_ok=True)
                raise
            self.written.append(self.path)
            self._images = []
        return self.written

    def abort(self):
        self._images = []


class _Mp4Writer(FrameWriter):
    kind = "mp4"

    def __init__(self, path, fps):
        super().__init__(path, fps)
        self._gen = None
        self._tmp: Path | None = None
        self._size = None

    def append(self, frame):
        rgb = _rgb(frame)
        h, w = rgb.shape[:2]
        # yuv420p needs even sizes: pad by repeating the last row/column (no rescaling)
        if (h % 2) or (w % 2):
            rgb = np.pad(rgb, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        if self._gen is None:
            import imageio_ffmpeg

            self._size = rgb.shape[1], rgb.shape[0]
            self._tmp = temp_beside(self.path, ".mp4")
            self._gen = imageio_ffmpeg.write_frames(
                str(self._tmp),
                self._size,
                fps=self.fps,
                codec="libx264",
                pix_fmt_in="rgb24",
                pix_fmt_out="yuv420p",
                quality=None,
                macro_block_size=2,
                ffmpeg_log_level="error",
                output_params=[
                    "-crf",
                    "18",
                    "-preset",
                    "veryfast",
                    "-map_metadata",
                    "-1",
                    "-fflags",
                    "+bitexact",
                    "-flags:v",
                    "+bitexact",
                    "-movflags",
                    "+faststart",
                ],
            )
            self._gen.send(None)
        elif (rgb.shape[1], rgb.shape[0]) != self._size:
            raise RenderError("capture: all MP4 frames must have one size")
        self._gen.send(np.ascontiguousarray(rgb))
        self.frames += 1

    def close(self):
        if self._gen is not None and self._tmp is not None:
            gen, tmp, self._gen = self._gen, self._tmp, None
            try:
                gen.close()
            except Exception as exc:
                tmp.unlink(missing_ok=True)
                raise RenderError(f"capture: ffmpeg failed writing {self.path} ({exc})") from None
            os.replace(tmp, self.path)
            self.written.append(self.path)
        return self.written

    def abort(self):
        if self._gen is not None:
            try:
                self._gen.close()
            except Exception:
                pass
            self._gen = None
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)


def open_writer(
    path: str | os.PathLike, fps: float = 30.0, force: bool = False, n_frames: int | None = None
) -> FrameWriter:
    """A writer for ``path`` (kind from its name). Checks for existing outputs first (``n_frames`` for sequences)."""
    p = Path(path)
    kind = output_kind(p)
    check_outputs(p, n_frames or 1, force)
    if not (fps > 0 and np.isfinite(fps)):
        raise UsageError(f"frames per second must be positive, not {fps}")
    if kind == "png":
        return _PngWriter(p, fps)
    if kind == "sequence":
        return _SequenceWriter(p, fps, force)
    if kind == "gif":
        return _GifWriter(p, fps)
    return _Mp4Writer(p, fps)


def progress_bar(total: int | None, desc: str = "render", enabled: bool | None = None):
    """A tqdm bar on stderr when it is a terminal (or ``enabled``); otherwise a silent stand-in."""
    if enabled is None:
        try:
            enabled = sys.stderr.isatty()
        except (AttributeError, ValueError):
            enabled = False
    if not enabled:
        return _NoBar()  # tqdm costs ~20 ms to import: not on the way to a script's first PNG
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", file=sys.stderr, leave=False)


class _NoBar:
    """What a disabled tqdm bar does: nothing."""

    disable = True

    def update(self, n: int = 1) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


class _Encoder:
    """Hands frames to a writer on a second thread, so encoding (PNG, GIF palette, the pipe to
    ffmpeg) overlaps drawing the next frame; a writer error is raised in the drawing thread."""

    def __init__(self, writer: FrameWriter, threaded: bool = True, depth: int = 3):
        import queue
        import threading

        self.writer = writer
        self.error: BaseException | None = None
        self._q: queue.Queue[np.ndarray | None] | None = queue.Queue(maxsize=depth) if threaded else None
        self._stop = False
        self._thread = (
            threading.Thread(target=self._run, name="madview-encode", daemon=True) if threaded else None
        )
        if self._thread is not None:
            self._thread.start()

    def _run(self) -> None:
        q = self._q
        assert q is not None  # the thread runs only when threaded
        while True:
            img = q.get()
            if img is None:
                return
            if self.error is not None or self._stop:
                continue
            try:
                self.writer.append(img)
            except BaseException as exc:  # handed to the drawing thread
                self.error = exc

    def put(self, img) -> None:
        if self._q is None:
            self.writer.append(img)
            return
        if self.error is not None:
            raise self.error
        self._q.put(img)

    def finish(self, stop: bool = False) -> None:
        """Wait for the frames handed over to be written; ``stop`` (an error or ^C while drawing):
        drop those not yet written. Raises the writer's error, if any, unless stopping."""
        if self._thread is None:
            return
        self._stop = self._stop or stop
        assert self._q is not None  # threaded: made with the thread
        self._q.put(None)
        self._thread.join()
        if self.error is not None and not stop:
            raise self.error


@dataclass
class RenderResult:
    paths: list[Path]
    frames: int
    seconds: float  # wall time of context + upload + all frames + writing
    frame_ms: list[float] = field(default_factory=list)  # per frame: matrices + draw + read-back
    note: str = ""  # what the writer chose, e.g. a GIF's frame delays ("30 fps: delays 30/40 ms")

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("inf")


def render_frames(
    scene,
    poses: Iterable[np.ndarray] | np.ndarray | None,
    out: str | os.PathLike,
    *,
    size: tuple[int, int] = (1280, 720),
    fps: float = 30.0,
    camera=None,
    camera_angles: tuple[float, float, float | None] | None = None,
    options=None,
    backend="auto",
    samples: int = 4,
    force: bool = False,
    progress: bool | None = None,
    warn: Callable[[str], None] | None = None,
    labels: bool = False,
    shots=None,
    ghosts=None,
    visible=None,
    compare=None,
    diff: bool = False,
    fxaa: bool = False,
    overlay: Callable[[np.ndarray, int], np.ndarray] | None = None,
) -> RenderResult:
    """Render ``scene`` (a :class:`SceneData`) at each pose and write ``out``.

    ``poses``: world matrices per frame, (N, O, 4, 4) or an iterable of (O, 4, 4); None:
    the rest pose, one frame. ``camera``: an :class:`OrbitCamera` used as given; else the
    default three-quarter view (or ``camera_angles`` = (azimuth, elevation, distance|None),
    from :func:`~madview.commands._options.parse_camera`) framed on the bounds of ALL poses, so
    the camera and ground grid hold still over the clip; ``shots``: a
    :class:`~madview.render.offscreen.Shots` (a camera per frame: focus, turntable) instead.
    ``backend``: a name for :func:`create_context` or a moderngl context. Existing outputs are
    refused before any rendering unless ``force``. ``labels``: write each object's name beside
    its pivot (:mod:`madview.render.labels`; implies ``options.pivots``). ``ghosts``,
    ``visible``, ``compare`` and ``diff``: as :meth:`Offscreen.frames
    <madview.render.offscreen.Offscreen.frames>` takes them. Draws through the one offscreen
    pipeline, :class:`~madview.render.offscreen.Offscreen`. ``fxaa``: with ``samples`` 0, smooth
    edges with the post-process filter (what ``madview render`` uses for clips). ``overlay(image,
    i)``: what frame ``i`` becomes after it is drawn (captions, a stand-in point). Frames are
    encoded on a second thread while the next one is drawn.

    An interrupted or failed render leaves no partial output: a PNG sequence's frames written so
    far are removed (and ``warn`` says so), a GIF or MP4 is never renamed into place.
    """
    from madview.render.offscreen import Offscreen, Shots, frame_clip

    t0 = time.perf_counter()
    if poses is None:
        frames = scene.rest_world()[None]
    elif isinstance(poses, np.ndarray):
        # the frame count spelt out: (-1, 0, 4, 4) cannot be inferred for a mesh with no objects
        frames = (
            poses.reshape((math.prod(poses.shape[:-3]),) + poses.shape[-3:]) if poses.ndim >= 3 else poses
        )
    else:
        frames = np.asarray([np.asarray(p, np.float32) for p in poses], np.float32)
    frames = np.asarray(frames, np.float32)
    if frames.ndim != 4 or frames.shape[1:] != (scene.n_objects, 4, 4):
        raise RenderError(
            f"render: poses have shape {tuple(frames.shape)}, want (N, {scene.n_objects}, 4, 4)"
        )
    n = int(frames.shape[0])
    if n == 0:
        raise UsageError("render: no frames to render")
    kind = output_kind(out)
    if kind == "png" and n > 1:
        raise UsageError(
            f"output {str(out)!r} holds one image but {n} frames were asked for; "
            "use a pattern like frame_{:04d}.png, a .gif or a .mp4"
        )
    writer = open_writer(out, fps=fps, force=force, n_frames=n)
    w, h = int(size[0]), int(size[1])
    timings: list[float] = []
    # every output stores RGB (renders are opaque): GL reads 3 components straight into the
    # array, so no writer copies a frame to drop its alpha
    components = 3
    say = warn or (lambda m: print(f"madview: {m}", file=sys.stderr))
    try:
        with Offscreen(backend, samples=samples, fxaa=fxaa) as off:
            if shots is None:
                if camera is not None:
                    shots = Shots([camera], scene.bounds(frames))
                else:
                    shots = frame_clip(scene, frames, (w, h), angles=camera_angles)
            images = off.frames(
                scene,
                frames,
                (w, h),
                shots,
                options,
                labels=labels,
                ghosts=ghosts,
                visible=visible,
                components=components,
                compare=compare,
                diff=diff,
            )
            if overlay is not None:
                drawn = images
                images = (overlay(img, i) for i, img in enumerate(drawn))
            with writer, progress_bar(n, desc=Path(out).name, enabled=progress) as bar:
                feed = _Encoder(writer, threaded=n > 1)
                try:
                    t = time.perf_counter()
                    for img in images:
                        timings.append((time.perf_counter() - t) * 1000.0)
                        feed.put(img)
                        bar.update(1)
                        t = time.perf_counter()
                except BaseException:
                    feed.finish(stop=True)
                    raise
                feed.finish()
    except BaseException:
        if writer.removed:
            say(
                f"removed the {len(writer.removed)} frame(s) of {out} written before the render stopped "
                "(no partial sequence is left)"
            )
        raise
    return RenderResult(
        paths=list(writer.written),
        frames=n,
        seconds=time.perf_counter() - t0,
        frame_ms=timings,
        note=writer.note,
    )
