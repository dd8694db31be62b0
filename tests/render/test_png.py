"""The render path's own PNG writer: what Pillow reads back is the very pixels written."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from madview.render.png import encode_png


@pytest.mark.parametrize(
    "shape,mode",
    [((7, 5), "L"), ((9, 4, 3), "RGB"), ((3, 11, 4), "RGBA"), ((1, 1, 3), "RGB"), ((720, 1280, 3), "RGB")],
)
def test_pillow_reads_back_the_pixels(shape, mode):
    rng = np.random.default_rng(len(shape) + shape[0])
    a = rng.integers(0, 256, shape, dtype=np.uint8)
    a[: shape[0] // 2] = 17  # flat areas, as renders have
    img = Image.open(io.BytesIO(encode_png(a)))
    img.load()
    assert img.mode == mode and img.size == (shape[1], shape[0])
    assert np.array_equal(np.asarray(img), a)


def test_same_pixels_same_bytes_and_bad_input():
    a = np.zeros((4, 4, 4), np.uint8)
    assert encode_png(a) == encode_png(a.copy())
    for bad in (np.zeros((4, 4), np.float32), np.zeros((4, 4, 2), np.uint8), np.zeros((0, 4, 3), np.uint8)):
        with pytest.raises(ValueError):
            encode_png(bad)
