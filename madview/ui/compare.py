"""A/B compare: two ships (or two variants of one) side by side with one camera and one time.

``madview compare A.shp B.shp [--anim NAME]`` or ``madview compare A.shp --a 'open:gun@1.0'
--b 'open:gun@0.3'``. Side A is on the left, B on the right; the panel drives A, and every
time and playback action (play, step, seek, keys, playback mode, a clip picked, a request) goes
to both (:class:`madview.ui.state.StatePair`). Orbit, pan and zoom move the one camera.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np

from madview.ui.app import App
from madview.ui.state import StatePair, Variant, ViewerState, apply_variant
from madview.ui.window import set_uniform

if TYPE_CHECKING:
    import moderngl

    from madview.render.scene import GpuScene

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
        state_a.set_lod(str(a.lod))  # each side shows the level its variant loaded (lod:N)
        state_b.set_lod(str(b.lod))
        apply_variant(state_a, a, anim)
        apply_variant(state_b, b, anim)
        self.pair = StatePair(state_a, state_b)
        # the pair stands in for a ViewerState: it forwards every attribute (A's; SYNCED ones to both)
        self.state = cast(ViewerState, self.pair)
        from madview.render.scene import GpuScene

        self.gpu_b: GpuScene | None = GpuScene(self.ctx, self._scene_data(loaded_b))
        self._b_target: (
            tuple[tuple[int, int], moderngl.Texture, moderngl.Framebuffer, moderngl.Renderbuffer] | None
        ) = None
        self._blit: tuple[moderngl.Program, moderngl.Buffer, moderngl.VertexArray] | None = None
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
            (8.0, self.pair.a, self.variants[0]),
            (w + DIVIDER + 8.0, self.pair.b, self.variants[1]),
        ):
            name = getattr(st.ship, "name", "?")
            shown = st.current_animation or "rest pose"
            what = f"{v.text}: {shown}" if v.text and v.text != shown else shown
            out.append((x, 56.0, f"{'A' if x < w else 'B'}: {name}  {what}"))
        return out

    def other_side(self) -> list[str]:
        """Side B in the panel (which drives A): its clip, and each kind's status and pick."""
        b = self.pair.b
        m = b.machine_row()
        lines = [
            f"{getattr(b.ship, 'name', '?')}: {m.current or '(rest pose)'}"
            + ("  paused" if m.paused and m.current else "")
        ]
        for row in b.kind_rows():
            if not row.declared:
                continue
            line = f"{row.label}: {row.status}"
            if row.picked_name:
                what = "damaged variant" if row.damaged else "normal"
                line += f", picked {row.picked_name} ({row.action}, {what})"
            lines.append(line)
        if b.notice:
            lines.append(b.notice)
        return lines

    def _draw_scene(self) -> None:
        target = self.window.target
        if self.gpu is None or self.gpu_b is None or self.camera is None:
            self._clear_target(target)
            return
        opts = self.state.display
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
        pose_b = self.pair.b.pose()
        world_b = pose_b.world if pose_b is not None else self.gpu_b.scene.rest_world()
        tex, fbo = self._target_b(half)
        self.renderer.draw(self.gpu_b, world_b, cam, opts, bounds, framebuffer=fbo, size=half)
        self._composite_b(target, half, tex)
        self.scene_draws += 1

    def _target_b(self, size: tuple[int, int]) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
        """B's (texture, framebuffer) at ``size``, made again when the size changes."""
        t = self._b_target
        if t is not None and t[0] == size:
            return t[1], t[2]
        if t is not None:
            for obj in t[1:]:
                obj.release()
        tex = self.ctx.texture(size, 4)
        depth = self.ctx.depth_renderbuffer(size)
        fbo = self.ctx.framebuffer([tex], depth)
        self._b_target = (size, tex, fbo, depth)
        return tex, fbo

    def _composite_b(self, target, half, tex: moderngl.Texture) -> None:
        ctx = self.ctx
        if self._blit is None:
            prog = ctx.program(vertex_shader=_BLIT_VS, fragment_shader=_BLIT_FS)
            vbo = ctx.buffer(reserve=16 * 6)
            self._blit = (prog, vbo, ctx.vertex_array(prog, [(vbo, "2f 2f", "in_pos", "in_uv")]))
        prog, vbo, vao = self._blit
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
        vbo.write(quad.tobytes())
        target.use()
        ctx.viewport = (0, 0, W, H)
        ctx.disable(ctx.BLEND | ctx.DEPTH_TEST | ctx.CULL_FACE)
        tex.use(0)
        set_uniform(prog, "tex", 0)
        vao.render(vertices=6)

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
        return self.pair.a.pick(
            self.gpu.scene, self.camera, self.half_size(), x * fbw / max(1, ww), y * fbh / max(1, wh)
        )

    def close(self) -> None:
        for obj in (
            [getattr(self, "gpu_b", None)]
            + list((getattr(self, "_b_target", None) or ())[1:])
            + list(reversed(getattr(self, "_blit", None) or ()))  # vao, vbo, prog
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
