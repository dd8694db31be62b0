"""Limits derived from the data, checked before the work starts.

One number in a file (an animation's ``endTime`` of 1e9, a ``framesPerSecond`` of 1e9 or inf)
must not start hours of work or gigabytes of memory. Before an export samples an animation, or a
render builds a clip, the count it would produce is computed in floating point (so inf and 1e30
are counts like any other) and compared with a limit; over it is a one-line
:class:`LimitError` (exit 2) naming the field, the values and the count, and the option that raises
the limit. The limits are per command run: :func:`configure` sets them from ``--max-frames`` /
``--max-samples``, the defaults hold otherwise.
"""

from __future__ import annotations

import math

from madview.errors import UsageError

#: frames one render output (a GIF, an MP4, a PNG sequence) may hold: 5.5 minutes at 30 fps
MAX_FRAMES = 10_000
#: keys x objects one exported animation may hold (a demo ship: a few thousand)
MAX_SAMPLES = 1_000_000

_limits = {"frames": MAX_FRAMES, "samples": MAX_SAMPLES}


class LimitError(UsageError):
    """Work the data asks for is over a limit (or not a finite amount)."""


def configure(frames: int | None = None, samples: int | None = None) -> None:
    """Set the limits for this run (``--max-frames`` / ``--max-samples``); defaults for what is not given."""
    _limits["frames"] = int(frames) if frames is not None else MAX_FRAMES
    _limits["samples"] = int(samples) if samples is not None else MAX_SAMPLES


def limit(kind: str) -> int:
    return _limits[kind]


def _num(x: float) -> str:
    x = float(x)
    if math.isfinite(x) and abs(x) < 1e15 and x == int(x):
        return f"{int(x):,}"
    return f"{x:.6g}"


def check_rate(rate: float, field: str) -> float:
    """A frame or sampling rate must be finite and above 0; returns it as a float."""
    r = float(rate)
    if not (math.isfinite(r) and r > 0):
        raise LimitError(f"{field} is {r!r}: expected a finite rate above 0 frames per second (give --fps)")
    return r


def check_duration(duration: float, field: str) -> float:
    d = float(duration)
    if not math.isfinite(d):
        raise LimitError(f"{field} is {d!r}: expected a finite number of seconds")
    return d


def clip_frames(duration: float, rate: float, field: str, extra: int = 1) -> int:
    """Frames a clip of ``duration`` seconds at ``rate`` holds (``round(duration * rate) + extra``),
    refused with a LimitError before anything is built when over ``--max-frames``."""
    d = check_duration(duration, field)
    r = check_rate(rate, "the frame rate")
    n = max(d * r, 0.0) + extra  # float: 1e9 x 1e9 is a count, not an overflow
    check_frames(n, f"{field} ({_num(d)} s at {_num(r)} fps)")
    return max(int(round(d * r)) + extra, 1)


def check_frames(n: float, what: str) -> None:
    """LimitError when ``n`` frames are over the limit (or not finite)."""
    lim = _limits["frames"]
    if not math.isfinite(float(n)) or n > lim:
        raise LimitError(
            f"{what} gives {_num(n)} frames, over the limit of {lim:,}: fix the times or the rate "
            "(--fps, --frames), or raise the limit with --max-frames N"
        )


def check_samples(duration: float, rate: float, objects: int, what: str, rate_field: str = "fps") -> None:
    """LimitError when sampling ``duration`` seconds at ``rate`` for ``objects`` objects gives more
    keys x objects than ``--max-samples`` (or a non-finite count)."""
    d = check_duration(duration, f"{what}: the duration")
    r = check_rate(rate, f"{what}: the sampling rate")
    keys = max(d, 0.0) * r + 2
    n = keys * max(int(objects), 1)
    lim = _limits["samples"]
    if not math.isfinite(n) or n > lim:
        raise LimitError(
            f"{what}: {_num(d)} s at {_num(r)} {rate_field} gives {_num(keys)} keys x {max(int(objects), 1):,} objects "
            f"= {_num(n)} samples, over the limit of {lim:,}: fix the animation's times, lower --fps, or raise "
            "the limit with --max-samples N"
        )
