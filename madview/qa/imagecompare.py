"""Image comparison for render tests and ``madview snapshot``: one metric, one diff image.

(Moved here from ``madview.render.imagecompare``: it is QA code, not GPU code.)

The metric
----------
A pixel *differs* when the largest absolute difference over its channels (R, G, B, A;
0..255) exceeds ``threshold``. Two images *match* when they have the same size and the
share of differing pixels is at most ``max_fraction``.

Defaults: ``threshold = 16`` (6 % of full scale), ``max_fraction = 0.0005`` (0.05 % of
the pixels: 115 of 640x360, 460 of 1280x720).

Why this and not SSIM: madview's renders are flat-shaded, hard-edged CAD-like images
on a dark background, deterministic on one driver. What legitimately varies between
machines (another Mesa/llvmpipe version, EGL vs OSMesa) is rounding: +-1..2 levels in
shading and the odd antialiased edge pixel. What a regression looks like is a part in
the wrong place or a wrong colour: a patch of pixels that differ by far more than 16. A
per-pixel threshold ignores the first and a pixel budget catches the second, and both
numbers mean something to a person reading the failure ("1,204 pixels (0.13 %) differ
by more than 16, worst 201"). SSIM averages over windows, so it is blind to a small part
moved by a few pixels and needs a number no one can read.

Measured on the synthetic test ship (4x MSAA, Mesa 22.3.6 llvmpipe, default camera):
EGL vs OSMesa: 0 pixels differ at all (max difference 0). Turning the turret (about 1 %
of the frame) about its up axis changes, at threshold 16: 0.25 deg 0.02 %, 0.5 deg 0.04 %,
1 deg 0.07-0.08 %, 2 deg 0.13-0.15 % of the pixels (640x360 and 1280x720 alike); turning
the camera by 0.2 deg changes 2.3 %. So the default fails a 1 degree turn of a small
part (a one-pixel move of its edges) and anything larger, and leaves room for a few
hundred stray edge pixels from another rasteriser version.

Baselines are (re)written only on purpose: with ``MADVIEW_UPDATE_BASELINES=1`` in the
environment, :func:`check_baseline` writes the render as the new baseline and passes.
On a mismatch it writes ``NAME.actual.png``, ``NAME.expected.png`` and ``NAME.diff.png``
into the failure folder (default ``tests/_failures``, or ``MADVIEW_FAILURE_DIR``): the
diff shows the expected image dimmed to grey, pixels over the threshold in magenta and
pixels that changed by less in dark amber.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from madview.errors import MadviewError

__all__ = [
    "DEFAULT_TOLERANCE",
    "Comparison",
    "ImageMismatch",
    "Tolerance",
    "check_baseline",
    "compare_images",
    "diff_image",
    "load_image",
    "save_image",
    "updating_baselines",
]


@dataclass(frozen=True)
class Tolerance:
    threshold: int = 16  # a pixel differs when max |channel difference| > threshold (0..255)
    max_fraction: float = 0.0005  # images match when at most this share of pixels differ

    def __str__(self) -> str:
        return f"threshold {self.threshold}, at most {self.max_fraction:.3%} of pixels"


DEFAULT_TOLERANCE = Tolerance()


class ImageMismatch(MadviewError, AssertionError):
    """A render that does not match its baseline (an AssertionError too, so pytest shows it as a failure)."""


@dataclass
class Comparison:
    ok: bool
    same_size: bool
    differing: int  # pixels over the threshold
    changed: int  # pixels with any difference
    total: int
    max_diff: int
    tolerance: Tolerance
    per_pixel: np.ndarray | None = None  # uint8 (h, w): max channel difference (None if sizes differ)

    @property
    def fraction(self) -> float:
        return self.differing / self.total if self.total else 0.0

    def summary(self) -> str:
        if not self.same_size:
            return "image sizes differ"
        return (
            f"{self.differing:,} of {self.total:,} pixels ({self.fraction:.3%}) differ by more than "
            f"{self.tolerance.threshold}, worst {self.max_diff}; {self.changed:,} changed at all "
            f"(allowed: {self.tolerance.max_fraction:.3%})"
        )


def _rgba(img) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"an image must be (h, w), (h, w, 3) or (h, w, 4), not {a.shape}")
    if a.dtype != np.uint8:
        a = np.clip(np.nan_to_num(np.asarray(a, np.float64)), 0, 255).astype(np.uint8)
    if a.shape[2] == 3:
        a = np.concatenate([a, np.full(a.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return a


def compare_images(actual, expected, tolerance: Tolerance = DEFAULT_TOLERANCE) -> Comparison:
    """Compare two uint8 images (RGB or RGBA; RGB counts as opaque) with the metric above."""
    a, e = _rgba(actual), _rgba(expected)
    if a.shape != e.shape:
        total = max(a.shape[0] * a.shape[1], e.shape[0] * e.shape[1])
        return Comparison(False, False, total, total, total, 255, tolerance)
    per = np.abs(a.astype(np.int16) - e.astype(np.int16)).max(axis=2).astype(np.uint8)
    differing = int((per > tolerance.threshold).sum())
    total = int(per.size)
    ok = differing <= tolerance.max_fraction * total
    return Comparison(
        ok, True, differing, int((per > 0).sum()), total, int(per.max(initial=0)), tolerance, per
    )


def diff_image(actual, expected, threshold: int = DEFAULT_TOLERANCE.threshold) -> np.ndarray:
    """RGB uint8: the expected image as dim grey, pixels over ``threshold`` magenta, smaller changes amber."""
    a, e = _rgba(actual), _rgba(expected)
    if a.shape != e.shape:  # show both, side by side, on a common canvas
        h, w = max(a.shape[0], e.shape[0]), a.shape[1] + e.shape[1]
        out = np.zeros((h, w, 3), np.uint8)
        out[: e.shape[0], : e.shape[1]] = e[..., :3]
        out[: a.shape[0], e.shape[1] :] = a[..., :3]
        return out
    per = np.abs(a.astype(np.int16) - e.astype(np.int16)).max(axis=2)
    grey = (e[..., :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)) * 0.35
    out = np.repeat(grey[..., None], 3, axis=2)
    small = (per > 0) & (per <= threshold)
    out[small] = (150, 95, 0)
    out[per > threshold] = (255, 0, 255)
    return out.astype(np.uint8)


def load_image(path: str | os.PathLike) -> np.ndarray:
    """A PNG (or any Pillow image) as RGBA uint8 (h, w, 4)."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


def save_image(path: str | os.PathLike, img) -> Path:
    """Write a PNG with no metadata (overwrites; for baselines and failure files). Atomic: the
    PNG goes to a temporary file beside it first, then replaces ``path`` (a parallel reader
    never sees half a file)."""
    from PIL import Image

    from madview.safefile import create_beside

    a = _rgba(img)
    if (a[..., 3] == 255).all():
        a = a[..., :3]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = create_beside(p)
    try:
        with os.fdopen(fd, "wb") as f:
            Image.fromarray(np.ascontiguousarray(a)).save(f, format="PNG", compress_level=6)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return p


def updating_baselines() -> bool:
    """True when ``MADVIEW_UPDATE_BASELINES=1`` (baselines are being regenerated on purpose)."""
    return os.environ.get("MADVIEW_UPDATE_BASELINES", "").strip().lower() in ("1", "true", "yes")


def _failure_dir(baseline: Path, failure_dir) -> Path:
    if failure_dir is not None:
        return Path(failure_dir)
    env = os.environ.get("MADVIEW_FAILURE_DIR")
    if env:
        return Path(env)
    return baseline.parent.parent / "_failures"  # tests/baselines/x.png -> tests/_failures/


def check_baseline(
    actual,
    baseline: str | os.PathLike,
    tolerance: Tolerance = DEFAULT_TOLERANCE,
    *,
    failure_dir: str | os.PathLike | None = None,
    update: bool | None = None,
) -> Comparison:
    """Compare a render with its baseline PNG; raise :class:`ImageMismatch` (with files written) if it fails.

    ``update`` (default: :func:`updating_baselines`) writes ``actual`` as the baseline instead.
    A missing baseline fails (it is never created silently) and saves the render for review.
    """
    base = Path(baseline)
    name = base.stem
    if update is None:
        update = updating_baselines()
    if update:
        save_image(base, actual)
        a = _rgba(actual)
        return Comparison(True, True, 0, 0, a.shape[0] * a.shape[1], 0, tolerance)
    out_dir = _failure_dir(base, failure_dir)
    if not base.exists():
        got = save_image(out_dir / f"{name}.actual.png", actual)
        raise ImageMismatch(
            f"baseline {base} does not exist (render saved as {got}); "
            "create it on purpose with MADVIEW_UPDATE_BASELINES=1"
        )
    expected = load_image(base)
    result = compare_images(actual, expected, tolerance)
    if not result.ok:
        got = save_image(out_dir / f"{name}.actual.png", actual)
        save_image(out_dir / f"{name}.expected.png", expected)
        diff = save_image(out_dir / f"{name}.diff.png", diff_image(actual, expected, tolerance.threshold))
        raise ImageMismatch(f"{base.name}: {result.summary()}; render {got}, diff {diff}")
    return result
