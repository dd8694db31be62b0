"""What a frame shows: :class:`RenderOptions`, the one options type of the viewer's Display
section (``ViewerState.display``), ``madview render``, ``snapshot`` and the demo.

GL-free (numpy only): the viewer's state imports it without a window, the renderer reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from madview.model import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR

if TYPE_CHECKING:
    from madview.render.renderer import Lighting

__all__ = ["RGB", "RenderOptions", "rgb255", "unit_rgb"]

RGB = tuple[float, float, float]


def rgb255(c: RGB) -> tuple[int, int, int]:
    """A colour 0..1 as 0..255 integers (clamped)."""
    r, g, b = (int(round(min(max(float(v), 0.0), 1.0) * 255)) for v in c)
    return r, g, b


def unit_rgb(c: tuple[int, int, int]) -> RGB:
    """A colour 0..255 as 0..1."""
    return c[0] / 255.0, c[1] / 255.0, c[2] / 255.0


def _studio() -> Lighting:
    from madview.render.renderer import DEFAULT_LIGHT, light_preset  # GL-free at import

    return light_preset(DEFAULT_LIGHT)


@dataclass
class RenderOptions:
    """What a frame shows (the View/State split: this is State)."""

    shaded: bool = True
    wireframe: bool = False
    normals: bool = False
    grid: bool = True
    axes: bool = True
    pivots: bool = False
    markers: bool = True  # objects without triangles (bare .mad tracks) as octahedra at their pivots
    draw_mode: str = "material"  # "material": one draw call per material; "object": per (object, material)
    background: tuple[float, float, float, float] = (0.06, 0.065, 0.08, 1.0)
    #: the backdrop's colour at the image's bottom (a vertical gradient from ``background``); None: flat
    background_bottom: tuple[float, float, float, float] | None = None
    wire_color: tuple[float, float, float, float] = (0.95, 0.78, 0.35, 1.0)
    normal_color: tuple[float, float, float, float] = (0.35, 0.95, 0.95, 1.0)
    marker_color: tuple[float, float, float, float] = (1.0, 0.55, 0.15, 1.0)
    normal_length: float = 0.03  # of the scene's bounding radius
    pivot_size: float = 0.035  # of the view height at the target
    lighting: Lighting = field(default_factory=_studio)
    #: onion skin: ghosts of the moving objects at -N..+N frames (0: off); the viewer's (render's
    #: --ghosts, which also takes "keys", builds its ghosts itself)
    ghosts: int = 0
    #: team colours 0..1 (the scene is built with them: :meth:`team_colors`)
    team_base: RGB = field(default_factory=lambda: unit_rgb(DEFAULT_BASE_COLOR))
    team_stripe: RGB = field(default_factory=lambda: unit_rgb(DEFAULT_STRIPE_COLOR))

    @property
    def light(self) -> str:
        """The light rig's preset name (``studio``, ``headlight``, ``key``; ``custom`` otherwise)."""
        return self.lighting.name

    @light.setter
    def light(self, name: str) -> None:
        from madview.render.renderer import light_preset

        self.lighting = light_preset(name)

    def team_colors(self) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
        """(base, stripe) as 0..255 integers, what :class:`~madview.model.SceneData` takes."""
        return rgb255(self.team_base), rgb255(self.team_stripe)
