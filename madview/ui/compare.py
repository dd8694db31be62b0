"""A/B compare: two ships (or two variants of one) side by side with one camera and one time.

``madview compare A.shp B.shp [--anim NAME]`` or ``madview compare A.shp --a 'open:gun@1.0'
--b 'open:gun@0.3'``. Side A is on the left, B on the right; the panel drives A, and every
time and playback action (play, step, seek, keys, playback mode, a clip picked, a request) goes
to both (:class:`madview.ui.state.StatePair`). Orbit, pan and zoom move the one camera.
"""

from __future__ import annotations

import numpy as np

from madview.ui.app import App
from madview.ui.state import StatePair, Variant, ViewerState, apply_variant

#: pixels between the halves
DIVIDER = 2


class CompareApp(App):
    def __init__(
        self,
        ship_a,
        ship_b=None,
        *,
        a: Variant | None = None,
        b: Variant | None = None,
        anim: str | None = None,
        data=None,
        seed: int | None = None,
        **kw,
    ):
        a, b = a or Variant(), b or Variant()
        self.variants = (a, b)
        from madview.ship import load_ship

        data = list(data or [])
        src_b = str(ship_b if ship_b is not None else ship_a)
        loaded_a = load_ship(str(ship_a), data=data, lod=a.lod)
        loaded_b = load_ship(src_b, data=data, lod=b.lod)
        self._sources = (str(ship_a), src_b)
        kw.setdefault("title", f"madview compare - {loaded_a.name} | {loaded_b.name}")
        kw["watch"] = False
        super().__init__(loaded_a, start=a.start or "rest", seed=seed, data=data, **kw)
        state_a = self.state
        state_b = ViewerState(loaded_b, start=b.start or "rest", seed=seed)
        apply_variant(state_a, a, anim)
        apply_variant(state_b, b, anim)
        self.state = StatePair(state_a, state_b)
        from madview.render.scene import GpuScene

        self.gpu_b = GpuScene(self.ctx, self._scene_data(loaded_b))
        self._b_target = None  # (size, texture, framebuffer, depth)
        self._blit_prog = self._blit_vao = self._blit_vbo = None
        self.reset_view()

    @property
    def _aspect(self) -> float:
        w, h = self.half_size()
        return w / h

    def half_size(self) -> tuple[int, int]:
        w, h = self.scene_size()
        return max(8, (w - DIVIDER) // 2), h

    def view_titles(self) -> list[tuple[float, float, str]]:
        """``[(x, y, text)]`` in scene pixels: the label over each half."""
        w, _h = self.half_size()
        out = []
        for x, st, v in (
            (8.0, self.state.a, self.variants[0]),
            (w + DIVIDER + 8.0, self.state.b, self.variants[1]),
        ):
            name = getattr(st.ship, "name", "?")
            what = v.text or (st.current_animation or "rest pose")
            out.append((x, 56.0, f"{'A' if x < w else 'B'}: {name}  {what}"))
        return out

    def _draw_scene(self) -> None:
        target = self.window.target
        if self.gpu is None or self.camera is None:
            self._clear_target(target)
            return
        opts = self.render_options()
        half = self.half_size()
        bounds = self._bounds()
        cam = self.camera
        # A straight into the window's target (left half; the draw clears all of it)
        self.renderer.draw(
            self.gpu,
            self.world_matrices(),
            cam,
            opts,
            bounds,
            framebuffer=self._direct_target(target),
            size=half,
        )
        # B into a texture of its own, then composited into the right half
        pose_b = self.state.b.pose()
        world_b = pose_b.world if pose_b is not None else self.gpu_b.scene.rest_world()
        fbo = self._target_b(half)
        self.renderer.draw(self.gpu_b, world_b, cam, opts, bounds, framebuffer=fbo, size=half)
        self._composite_b(target, half)
        self.scene_draws += 1

    def _target_b(self, size):
        t = self._b_target
        if t is not None and t[0] == size:
            return t[2]
        if t is not None:
            for obj in t[1:]:
                obj.release()
        tex = self.ctx.texture(size, 4)
        depth = self.ctx.depth_renderbuffer(size)
        fbo = self.ctx.framebuffer([tex], depth)
        self._b_target = (size, tex, fbo, depth)
        return fbo

    def _composite_b(self, target, half) -> None:
        ctx = self.ctx
        if self._blit_prog is None:
            self._blit_prog = ctx.program(vertex_shader=_BLIT_VS, fragment_shader=_BLIT_FS)
            self._blit_vbo = ctx.buffer(reserve=16 * 6)
            self._blit_vao = ctx.vertex_array(self._blit_prog, [(self._blit_vbo, "2f 2f", "in_pos", "in_uv")])
        W, H = target.size
        w, h = half
        x0 = w + DIVIDER
        a, b = 2 * x0 / W - 1, 2 * (x0 + w) / W - 1
        top = 1.0  # the scene fills the window's height
        bottom = 1 - 2 * h / H
        quad = np.array(
            [a, bottom, 0, 0, b, bottom, 1, 0, b, top, 1, 1, a, bottom, 0, 0, b, top, 1, 1, a, top, 0, 1],
            np.float32,
        )
        self._blit_vbo.write(quad.tobytes())
        target.use()
        ctx.viewport = (0, 0, W, H)
        ctx.disable(ctx.BLEND | ctx.DEPTH_TEST | ctx.CULL_FACE)
        self._b_target[1].use(0)
        self._blit_prog["tex"].value = 0
        self._blit_vao.render(vertices=6)

    def click(self, x: float, y: float) -> str | None:
        w, _h = self.half_size()
        fbw, _ = self.window.framebuffer_size
        ww, _ = self.window.size
        if x * fbw / max(1, ww) >= w:
            return None  # side B: the panel shows A's objects
        if self.gpu is None or self.camera is None:
            return None
        fbh = self.window.framebuffer_size[1]
        wh = self.window.size[1]
        return self.state.a.pick(
            self.gpu.scene, self.camera, self.half_size(), x * fbw / max(1, ww), y * fbh / max(1, wh)
        )

    def close(self) -> None:
        for obj in (
            [getattr(self, "gpu_b", None)]
            + list((getattr(self, "_b_target", None) or ())[1:])
            + [
                getattr(self, "_blit_vao", None),
                getattr(self, "_blit_vbo", None),
                getattr(self, "_blit_prog", None),
            ]
        ):
            if obj is not None and hasattr(obj, "release"):
                try:
                    obj.release()
                except Exception:
                    pass
        self.gpu_b = None
        super().close()


_BLIT_VS = """
#version 330
in vec2 in_pos;
in vec2 in_uv;
out vec2 uv;
void main() { uv = in_uv; gl_Position = vec4(in_pos, 0.0, 1.0); }
"""
_BLIT_FS = """
#version 330
uniform sampler2D tex;
in vec2 uv;
out vec4 color;
void main() { color = texture(tex, uv); }
"""
