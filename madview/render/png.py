"""A small PNG writer (numpy + zlib), for the first image's sake: no Pillow import on the render path.

PNG (ISO/IEC 15948): the signature, one IHDR (8-bit greyscale, RGB or RGBA, no interlace),
one IDAT holding the zlib stream of the filtered rows, IEND; every chunk with its CRC-32.
Every row uses filter type 1 ("Sub": each byte minus the byte one pixel to its left), which
numpy does in one subtraction, and zlib level 2: chosen for speed (on a 1280x720 render about
6x faster than Pillow's default level 6, for files ~20 % larger). No ancillary chunks and no
time stamp: identical pixels give identical bytes.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

#: zlib level for renders: 2 of 9, speed over size (see the module docstring)
COMPRESS_LEVEL = 2

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_COLOR_TYPE = {1: 0, 3: 2, 4: 6}  # channels -> PNG colour type (greyscale, RGB, RGBA)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )


def encode_png(pixels: np.ndarray, level: int = COMPRESS_LEVEL) -> bytes:
    """uint8 pixels (h, w), (h, w, 1), (h, w, 3) or (h, w, 4), top row first -> PNG bytes."""
    a = np.asarray(pixels)
    if a.dtype != np.uint8 or a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in _COLOR_TYPE):
        raise ValueError(f"PNG wants uint8 pixels (h, w[, 1|3|4]), got {a.dtype} {a.shape}")
    if a.ndim == 2:
        a = a[:, :, None]
    h, w, c = a.shape
    if h < 1 or w < 1:
        raise ValueError(f"PNG wants at least one pixel, got {w}x{h}")
    flat = a.reshape(h, w * c)
    rows = np.empty((h, 1 + w * c), np.uint8)
    rows[:, 0] = 1  # filter type Sub
    rows[:, 1 : 1 + c] = flat[:, :c]
    np.subtract(flat[:, c:], flat[:, :-c], out=rows[:, 1 + c :])  # wraps modulo 256, as PNG wants
    ihdr = struct.pack(">IIBBBBB", w, h, 8, _COLOR_TYPE[c], 0, 0, 0)
    return b"".join(
        (
            _SIGNATURE,
            _chunk(b"IHDR", ihdr),
            _chunk(b"IDAT", zlib.compress(rows.tobytes(), level)),
            _chunk(b"IEND", b""),
        )
    )


def write_png_file(path, pixels: np.ndarray, level: int = COMPRESS_LEVEL) -> None:
    """Write ``pixels`` to ``path`` as PNG (the caller decides about overwriting)."""
    data = encode_png(pixels, level)
    with open(path, "wb") as f:
        f.write(data)
