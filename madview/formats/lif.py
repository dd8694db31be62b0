"""Homeworld .LIF textures ("Willy 7", version 0x104): read, write, team colouring.

A 48-byte header, then (in the canonical layout every writer uses) the image
data, the palette (paletted images only), teamEffect0 and teamEffect1.  The
reader follows the header's offsets wherever they point, raises
:class:`madview.errors.FormatError` when something runs past the end of the
file, and reports an order or overlap that differs from the canonical one as
:class:`madview.findings.Finding` in ``LifFile.findings``.

Team-effect offsets: the game reads a team-effect table only when its flag
(0x10 base, 0x20 stripe) is set.  A set flag with offset 0 would make the game
read the file header as the table; the reader treats it as absent (no
colouring) and reports ``LIF_TEAM_OFFSET``.  A table whose flag is unset is
still loaded when its offset is sound (so files round-trip byte for byte) but
never used by :meth:`LifFile.to_rgba`.

Arrays returned by :func:`read` are read-only views into the file's bytes;
copy them before changing them in place.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from madview.errors import FormatError
from madview.findings import INFO, WARNING, Finding
from madview.formats._binary import load_bytes, only_format_errors

__all__ = [
    "LIF_IDENT",
    "LIF_VERSION",
    "FLAG_ALPHA",
    "FLAG_TEAM0",
    "FLAG_TEAM1",
    "MAX_DIMENSION",
    "HEADER_DTYPE",
    "LifFile",
    "read",
    "write",
    "team_colour",
]

LIF_IDENT = b"Willy 7\0"
LIF_VERSION = 0x104
FLAG_ALPHA = 0x08
FLAG_TEAM0 = 0x10
FLAG_TEAM1 = 0x20
MAX_DIMENSION = 16384  # sanity cap on width and height
HEADER_SIZE = 48
PALETTE_SIZE = 256 * 4

HEADER_DTYPE = np.dtype(
    [
        ("identifier", "V8"),
        ("version", "<i4"),
        ("flags", "<i4"),
        ("width", "<i4"),
        ("height", "<i4"),
        ("palette_crc", "<u4"),
        ("image_crc", "<u4"),
        ("data", "<u4"),
        ("palette", "<u4"),
        ("team0", "<u4"),
        ("team1", "<u4"),
    ]
)
assert HEADER_DTYPE.itemsize == HEADER_SIZE


def team_colour(
    colours, effect0=None, effect1=None, base=None, stripe=None, base_scalar=1.0, stripe_scalar=1.0
):
    """FORMATS.md's team-colour formula on an (..., 4) uint8 RGBA array; returns a new uint8 array.

    ``effect0``/``effect1``: per-colour influence 0..255 (shape ``colours.shape[:-1]``), or None
    (e = 0).  ``base``/``stripe``: (r, g, b) 0..255, or None (that colour is not applied, e = 0).

    Per colour channel: e0 = min(1, effect0/255 * base_scalar), e1 = min(1, effect1/255 * stripe_scalar),
    c' = c(1 - e0) + base e0, c'' = c'(1 - e1) + stripe e1; alpha is kept.  Computed in float64,
    then rounded to nearest with halves rounded up (floor(x + 0.5)) and clipped to 0..255.
    """
    colours = np.asarray(colours, dtype=np.uint8)
    out = colours.copy()
    c = colours[..., :3].astype(np.float64)
    changed = False
    for eff, col, scalar in ((effect0, base, base_scalar), (effect1, stripe, stripe_scalar)):
        if eff is None or col is None:
            continue
        col = np.asarray(col, dtype=np.float64).reshape(-1)[:3]
        if col.shape != (3,):
            raise ValueError(f"a team colour is (r, g, b), got {col!r}")
        e = np.minimum(1.0, np.asarray(eff, dtype=np.float64) / 255.0 * float(scalar))[..., None]
        c = c * (1.0 - e) + col * e
        changed = True
    if changed:
        out[..., :3] = np.clip(np.floor(c + 0.5), 0, 255).astype(np.uint8)
    return out


@dataclass(eq=False)
class LifFile:
    """One texture.

    ``data``: paletted, uint8 (h, w) palette indices; RGBA (flag 0x08), uint8 (h, w, 4).  Rows in
    file order (row 0 first).  ``palette``: uint8 (256, 4) RGBA, paletted only.  ``team0`` /
    ``team1``: uint8 (256,) per palette entry (paletted) or (h, w) per pixel (RGBA); None when
    absent.  ``==`` compares everything but ``path`` and ``findings``.
    """

    width: int
    height: int
    flags: int
    data: np.ndarray
    palette: np.ndarray | None = None
    team0: np.ndarray | None = None
    team1: np.ndarray | None = None
    palette_crc: int = 0
    image_crc: int = 0
    version: int = LIF_VERSION
    path: str | None = None
    findings: list[Finding] = field(default_factory=list, repr=False)

    @property
    def alpha(self) -> bool:
        return bool(self.flags & FLAG_ALPHA)

    @property
    def paletted(self) -> bool:
        return not self.alpha

    @property
    def team_base(self) -> bool:
        return bool(self.flags & FLAG_TEAM0)

    @property
    def team_stripe(self) -> bool:
        return bool(self.flags & FLAG_TEAM1)

    def to_rgba(
        self, base=None, stripe=None, base_scalar: float = 1.0, stripe_scalar: float = 1.0
    ) -> np.ndarray:
        """The image as uint8 (h, w, 4) RGBA, team-coloured by :func:`team_colour`.

        A colour is applied only when its flag is set, its effect table is present and the colour
        is given (``base``/``stripe`` = (r, g, b) 0..255; None = not applied).  Paletted images
        colour the palette, then index it; RGBA images colour each pixel.
        """
        e0 = self.team0 if self.team_base else None
        e1 = self.team1 if self.team_stripe else None
        if self.alpha:
            return team_colour(self.data, e0, e1, base, stripe, base_scalar, stripe_scalar)
        if self.palette is None:
            raise ValueError("a paletted LIF needs a palette")
        pal = team_colour(self.palette, e0, e1, base, stripe, base_scalar, stripe_scalar)
        return pal[np.asarray(self.data, dtype=np.intp)]

    def __eq__(self, other) -> bool:
        if not isinstance(other, LifFile):
            return NotImplemented

        def same(a, b):
            if a is None or b is None:
                return a is None and b is None
            return np.array_equal(a, b)

        return (
            (self.width, self.height, self.flags, self.palette_crc, self.image_crc, self.version)
            == (other.width, other.height, other.flags, other.palette_crc, other.image_crc, other.version)
            and same(self.data, other.data)
            and same(self.palette, other.palette)
            and same(self.team0, other.team0)
            and same(self.team1, other.team1)
        )

    # typeshed types object.__hash__ as a method; None is Python's "unhashable" (mutable, by value)
    __hash__ = None  # type: ignore[assignment]


# --------------------------------------------------------------------------- reader


def read(source) -> LifFile:
    """Read a .LIF from a path, bytes, or a resource with ``read_bytes()`` and ``display``."""
    return _read(*load_bytes(source, "LIF"))


@only_format_errors("LIF", "a LIF texture")
def _read(data: bytes, path: str | None) -> LifFile:
    size = len(data)
    findings: list[Finding] = []

    def err(offset, fld, message, code):
        return FormatError(path, offset, fld, message, code=code)

    def finding(code, severity, message, offset=None):
        findings.append(Finding(code, severity, message, file=path, offset=offset))

    if size < HEADER_SIZE:
        raise err(0, "header", f"needs {HEADER_SIZE} bytes but the file has only {size}", "LIF_TRUNCATED")
    if data[:8] != LIF_IDENT:
        raise err(
            0, "identifier", f"is {data[:8]!r}, expected {LIF_IDENT!r} (not a LIF texture)", "LIF_IDENT"
        )
    h = np.frombuffer(data, HEADER_DTYPE, 1, 0)[0]
    version = int(h["version"])
    if version != LIF_VERSION:
        raise err(8, "version", f"is {version:#x}, expected {LIF_VERSION:#x}", "LIF_VERSION")
    flags = int(h["flags"])
    width = int(h["width"])
    height = int(h["height"])
    for off, name, v in ((16, "width", width), (20, "height", height)):
        if not 0 < v <= MAX_DIMENSION:
            raise err(off, name, f"is {v}, expected 1..{MAX_DIMENSION}", "LIF_SIZE")
    alpha = bool(flags & FLAG_ALPHA)
    bpp = 4 if alpha else 1
    n_pix = width * height
    offs = {k: int(h[k]) for k in ("data", "palette", "team0", "team1")}
    field_pos = {"data": 32, "palette": 36, "team0": 40, "team1": 44}
    field_name = {"data": "data offset", "palette": "palette offset", "team0": "teamEffect0 offset",
                  "team1": "teamEffect1 offset"}  # fmt: skip

    def fits(key: str, nbytes: int) -> bool:
        return offs[key] + nbytes <= size

    def past_end(key, nbytes, what):
        off = offs[key]
        if off >= size:
            msg = f"{off:#x} is past the end of the file ({size} bytes)"
        else:
            msg = f"{off:#x} + {nbytes} bytes for {what} runs past the end of the file ({size} bytes)"
        return err(field_pos[key], field_name[key], msg, "LIF_OFFSET")

    # the image
    data_bytes = n_pix * bpp
    what = f"{width} x {height} {'RGBA pixels' if alpha else 'palette indices'}"
    if not fits("data", data_bytes):
        raise past_end("data", data_bytes, what)
    shape = (height, width, 4) if alpha else (height, width)
    image = np.frombuffer(data, np.uint8, data_bytes, offs["data"]).reshape(shape)

    # the palette
    palette = None
    if not alpha:
        if not fits("palette", PALETTE_SIZE):
            raise past_end("palette", PALETTE_SIZE, "256 RGBA palette entries")
        palette = np.frombuffer(data, np.uint8, PALETTE_SIZE, offs["palette"]).reshape(256, 4)
    elif offs["palette"]:
        finding(
            "LIF_LAYOUT",
            INFO,
            f"palette offset {offs['palette']:#x} in an RGBA image is ignored",
            field_pos["palette"],
        )

    # the team-effect tables
    team_bytes = n_pix if alpha else 256
    team_shape = (height, width) if alpha else (256,)
    teams: dict[str, np.ndarray | None] = {}
    for key, flag, label in (("team0", FLAG_TEAM0, "teamEffect0"), ("team1", FLAG_TEAM1, "teamEffect1")):
        off = offs[key]
        flag_set = bool(flags & flag)
        teams[key] = None
        if off == 0:
            if flag_set:
                finding(
                    "LIF_TEAM_OFFSET",
                    WARNING,
                    f"flag {flag:#x} is set but the {label} offset is 0 (the game would read the header as "
                    "the table); treated as absent, no team colour",
                    field_pos[key],
                )
            continue
        if not fits(key, team_bytes):
            if flag_set:
                raise past_end(key, team_bytes, f"{team_bytes} team-effect bytes")
            finding(
                "LIF_TEAM_OFFSET",
                INFO,
                f"{label} offset {off:#x} runs past the end of the file ({size} bytes); its flag {flag:#x} "
                "is unset, so the game never reads it; ignored",
                field_pos[key],
            )
            offs[key] = 0
            continue
        teams[key] = np.frombuffer(data, np.uint8, team_bytes, off).reshape(team_shape)
        if not flag_set:
            finding(
                "LIF_TEAM_UNUSED",
                INFO,
                f"{label} is present (offset {off:#x}) but flag {flag:#x} is unset: the game ignores it",
                field_pos[key],
            )

    # the layout against the canonical one: header, data, palette, team0, team1
    present = [("data", data_bytes)]
    if not alpha:
        present.append(("palette", PALETTE_SIZE))
    present += [(k, team_bytes) for k in ("team0", "team1") if teams[k] is not None]
    expected, pos = {}, HEADER_SIZE
    for k, n in present:
        expected[k] = pos
        pos += n
    actual = {k: offs[k] for k, _ in present}
    if actual != expected:
        spans = sorted((offs[k], offs[k] + n, k) for k, n in present)
        overlaps = [f"{field_name[k].split()[0]} overlaps the header" for s, _, k in spans if s < HEADER_SIZE]
        overlaps += [
            f"{field_name[a[2]].split()[0]} and {field_name[b[2]].split()[0]} overlap"
            for a, b in zip(spans, spans[1:])
            if b[0] < a[1]
        ]
        desc = ", ".join(
            f"{field_name[k].split()[0]} at {actual[k]:#x} (expected {expected[k]:#x})" for k in actual
        )
        finding(
            "LIF_LAYOUT",
            WARNING if overlaps else INFO,
            "offsets differ from the canonical order header, data, palette, teamEffect0, teamEffect1: "
            + desc
            + ("; " + "; ".join(overlaps) if overlaps else ""),
            32,
        )
    elif size != pos:
        finding(
            "LIF_LAYOUT", INFO, f"{size - pos} bytes after the last table (file {size} bytes, expected {pos})"
        )

    return LifFile(
        width,
        height,
        flags,
        image,
        palette,
        teams["team0"],
        teams["team1"],
        int(h["palette_crc"]),
        int(h["image_crc"]),
        version,
        path,
        findings,
    )


# --------------------------------------------------------------------------- writer


def write(lif: LifFile) -> bytes:
    """The file's bytes in the canonical layout: header, data, palette (paletted only), team0, team1.

    Absent team tables are omitted and their offsets written as 0; flags, CRCs and version are
    written as given.
    """
    w, h = int(lif.width), int(lif.height)
    if not (0 < w <= MAX_DIMENSION and 0 < h <= MAX_DIMENSION):
        raise ValueError(f"LIF size {w} x {h} is outside 1..{MAX_DIMENSION}")
    alpha = bool(lif.flags & FLAG_ALPHA)
    data = np.asarray(lif.data)
    want = (h, w, 4) if alpha else (h, w)
    if data.shape != want:
        raise ValueError(
            f"LIF data has shape {data.shape}, expected {want} ({'RGBA' if alpha else 'paletted'})"
        )
    parts = [np.ascontiguousarray(data, dtype=np.uint8).tobytes()]
    offsets = {"data": HEADER_SIZE, "palette": 0, "team0": 0, "team1": 0}
    pos = HEADER_SIZE + len(parts[0])
    if not alpha:
        if lif.palette is None:
            raise ValueError("a paletted LIF needs a (256, 4) palette, got none")
        if np.shape(lif.palette) != (256, 4):
            raise ValueError(f"a paletted LIF needs a (256, 4) palette, got {np.shape(lif.palette)}")
        parts.append(np.ascontiguousarray(lif.palette, dtype=np.uint8).tobytes())
        offsets["palette"] = pos
        pos += PALETTE_SIZE
    team_shape = (h, w) if alpha else (256,)
    for key in ("team0", "team1"):
        t = getattr(lif, key)
        if t is None:
            continue
        if np.shape(t) != team_shape:
            raise ValueError(f"LIF {key} has shape {np.shape(t)}, expected {team_shape}")
        parts.append(np.ascontiguousarray(t, dtype=np.uint8).tobytes())
        offsets[key] = pos
        pos += len(parts[-1])
    header = np.zeros(1, HEADER_DTYPE)
    header["identifier"] = np.void(LIF_IDENT)
    header["version"] = lif.version
    header["flags"] = lif.flags
    header["width"] = w
    header["height"] = h
    header["palette_crc"] = int(lif.palette_crc) & 0xFFFFFFFF
    header["image_crc"] = int(lif.image_crc) & 0xFFFFFFFF
    for k, v in offsets.items():
        header[k] = v
    return header.tobytes() + b"".join(parts)
