"""Where the shipped shaders and assets live (inside the package, or the repo in a checkout)."""

from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def shaders_dir() -> Path:
    for cand in (_PKG / "shaders", _PKG.parent / "shaders"):
        if cand.is_dir():
            return cand
    raise FileNotFoundError("madview's shaders/ folder is missing from the installation")


def assets_dir() -> Path:
    for cand in (_PKG / "assets", _PKG.parent / "assets"):
        if cand.is_dir():
            return cand
    raise FileNotFoundError("madview's assets/ folder is missing from the installation")


def shader_source(name: str) -> str:
    return (shaders_dir() / name).read_text()


DEMO_RACE = "R1"


def demo_ships() -> list[str]:
    """The demo fleet's ship names, as shipped in ``assets/ships/R1`` (made by ``make assets``)."""
    return sorted(p.stem for p in (assets_dir() / "ships" / DEMO_RACE).glob("*.shp"))


def default_ship_path(name: str = "Kestrel") -> Path:
    """A demo ship's .shp inside the installed assets (the fighter: what a bare ``madview`` opens)."""
    return assets_dir() / "ships" / DEMO_RACE / f"{name}.shp"
