"""Mip levels computed on the CPU (render.scene.mip_chain, uploaded by GpuScene) against GL's own.

On Mesa llvmpipe (this project's headless renderer) the chain must equal glGenerateMipmap's
bit for bit; on another GL, within 1 per channel. GpuScene's textures then sample the same.
"""

from __future__ import annotations

import numpy as np
import pytest

from madview.render.context import create_context
from madview.render.scene import _upload_mip_chain, mip_chain


@pytest.fixture(scope="module")
def ctx():
    c = create_context("egl")
    yield c
    c.release()


def _gl_levels(ctx, a):
    h, w = a.shape[:2]
    t = ctx.texture((w, h), 4, a.tobytes())
    t.build_mipmaps()
    out = []
    for i in range(1, len(mip_chain(a)) + 1):
        lw, lh = max(1, w >> i), max(1, h >> i)
        out.append(np.frombuffer(t.read(level=i), np.uint8).reshape(lh, lw, 4))
    t.release()
    return out


@pytest.mark.parametrize("shape", [(64, 64), (128, 32), (8, 256), (1, 16), (2, 2)])
def test_cpu_mip_chain_equals_gl(ctx, shape):
    rng = np.random.default_rng(sum(shape))
    a = rng.integers(0, 256, shape + (4,), dtype=np.uint8)
    ours = mip_chain(a)
    assert ours[-1].shape == (1, 1, 4)
    gl = _gl_levels(ctx, a)
    exact = "llvmpipe" in ctx.info["GL_RENDERER"]
    for i, (x, y) in enumerate(zip(ours, gl), 1):
        assert x.shape == y.shape
        d = np.abs(x.astype(int) - y).max()
        assert d == 0 if exact else d <= 1, f"level {i}: differs by {d}"


def test_uploaded_chain_samples_like_gl(ctx):
    """A texture drawn far away (sampling a small level) looks the same either way."""
    rng = np.random.default_rng(3)
    a = rng.integers(0, 256, (64, 64, 4), dtype=np.uint8)
    mine = ctx.texture((64, 64), 4, a.tobytes())
    assert _upload_mip_chain(ctx, mine, a)
    theirs = ctx.texture((64, 64), 4, a.tobytes())
    theirs.build_mipmaps()
    prog = ctx.program(
        vertex_shader="#version 330\nin vec2 p; out vec2 uv; void main(){ uv = p * 0.5 + 0.5; gl_Position = vec4(p, 0, 1); }",
        fragment_shader="#version 330\nuniform sampler2D t; uniform float lod; in vec2 uv; out vec4 c;"
        "void main(){ c = textureLod(t, uv, lod); }",
    )
    quad = ctx.buffer(np.array([-1, -1, 1, -1, -1, 1, 1, 1], np.float32))
    vao = ctx.vertex_array(prog, [(quad, "2f", "p")])
    fbo = ctx.simple_framebuffer((16, 16))
    fbo.use()
    for lod in (1.0, 2.5, 4.0):
        prog["lod"].value = lod
        imgs = []
        for t in (mine, theirs):
            t.filter = (ctx.LINEAR_MIPMAP_LINEAR, ctx.LINEAR)
            t.use(0)
            fbo.clear()
            vao.render(ctx.TRIANGLE_STRIP)
            imgs.append(np.frombuffer(fbo.read(components=4), np.uint8))
        assert np.abs(imgs[0].astype(int) - imgs[1]).max() <= (
            0 if "llvmpipe" in ctx.info["GL_RENDERER"] else 1
        )
