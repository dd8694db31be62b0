"""What the fuzz campaign (``make fuzz``) and the corpus replay (``make test``) run on one input.

An input is one byte that picks the target, then the payload. Two groups, one per fuzzing process:

- ``readers``: every reader on the payload (``.mad``, ``.geo``, ``.lif``, ``.lod``, ``.shp``, the
  script tokenizer, ``.big`` with its entries read, LZSS), then ``info``'s summary of what was read,
  written as text and as strict JSON (no NaN tokens);
- ``ship``: the demo Kestrel with one of its files replaced by the payload, loaded, posed over every
  animation, rendered at 64x64 and exported to .glb.

Only :class:`madview.errors.MadviewError` (its ``FormatError``, ``UsageError``...) may come out; any
other exception is a failure. :func:`signature` names a failure by its type and the innermost madview
frame, so one bug is saved once.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import traceback
from pathlib import Path

from madview.errors import MadviewError

ROOT = Path(__file__).resolve().parents[2]
SHIPS = ROOT / "assets" / "ships"
CORPUS = Path(__file__).resolve().parent / "corpus"  # inputs that cover new code, minimised
CRASHES = Path(__file__).resolve().parent / "crashes"  # one minimal repro per failure found


def _info_out(d: dict) -> None:
    from madview import info

    d = info._strict(d)  # what info.info() hands to the command
    info.format_text(d)
    json.dumps(d, allow_nan=False)


def _mad(p: bytes) -> None:
    from madview import info
    from madview.formats import mad

    _info_out(info.mad_info(mad.read(p)))


def _geo(p: bytes) -> None:
    from madview.formats import geo

    geo.read(p)


def _lif(p: bytes) -> None:
    from madview import info
    from madview.formats import lif

    _info_out(info.lif_info(lif.read(p)))


def _lod(p: bytes) -> None:
    from madview import info
    from madview.formats import lod

    _info_out(info.lod_info(lod.read(p)))


def _shp(p: bytes) -> None:
    from madview import info
    from madview.formats import shp

    _info_out(info.shp_info(shp.read(p)))


def _script(p: bytes) -> None:
    from madview.formats import script

    sf = script.tokenize_bytes(p)
    for f in sf.findings:
        str(f)


def _big(p: bytes) -> None:
    from madview.formats.big import BigArchive

    a = BigArchive.from_bytes(p)
    a.findings  # noqa: B018 - the property does the work
    for e in list(a)[:16]:
        a.read(e)


def _lzss(p: bytes) -> None:
    from madview.formats import lzss

    if len(p) < 3:
        return
    expected = int.from_bytes(p[:3], "little")  # the first 3 bytes: realLength (up to 16 MiB)
    for exp in (expected, None):
        lzss.decode(p[3:], exp)


READERS = [
    ("mad", _mad),
    ("geo", _geo),
    ("lif", _lif),
    ("lod", _lod),
    ("shp", _shp),
    ("script", _script),
    ("big", _big),
    ("lzss", _lzss),
]

#: the Kestrel's files the ship target can replace (relative to assets/ships)
SHIP_FILES = [
    "R1/Kestrel.shp",
    "R1/Kestrel.lod",
    "R1/Kestrel.mad",
    "R1/Kestrel/Rl0/LOD0/Kestrel.geo",
    "R1/Kestrel/Rl0/LOD0/HULL.lif",
]


class _ShipBench:
    """A private copy of the demo fleet's R1 folder and one GL context, made once per process."""

    _inst = None

    def __init__(self):
        from madview.render.headless import Headless

        self.dir = Path(tempfile.mkdtemp(prefix="madview-fuzz-"))
        shutil.copytree(SHIPS / "R1", self.dir / "R1")
        self.originals = {rel: (SHIPS / rel).read_bytes() for rel in SHIP_FILES}
        self.headless = Headless(backend="egl", samples=0)

    @classmethod
    def get(cls) -> _ShipBench:
        if cls._inst is None:
            cls._inst = cls()
        return cls._inst

    def run(self, which: int, payload: bytes) -> None:
        from madview.export import export_ship
        from madview.scenario import Scenario, clip_duration, frames
        from madview.ship import load_ship

        rel = SHIP_FILES[which % len(SHIP_FILES)]
        target = self.dir / rel
        target.write_bytes(payload)
        try:
            ship = load_ship(str(self.dir / "R1" / "Kestrel.shp"))
            names = [a.name for a in ship.mad.animations][:4] if ship.mad is not None else []
            for name in names:
                sc = Scenario(anim=name)
                d = clip_duration(ship, sc)
                frames(ship, sc, [0.0, d / 2, d])
            sc = Scenario(anim=names[0]) if names else Scenario()
            self.headless.images(ship, sc, [0.0], size=(64, 64))
            out = self.dir / "out.glb"
            export_ship(ship, out, force=True)
        finally:
            target.write_bytes(self.originals[rel])


def _ship(p: bytes) -> None:
    if not p:
        return
    _ShipBench.get().run(p[0], p[1:])


GROUPS = {"readers": READERS, "ship": [("ship", _ship)]}


def run_one(group: str, data: bytes) -> None:
    """Run one input; MadviewError is an expected outcome, anything else propagates."""
    if not data:
        return
    targets = GROUPS[group]
    _name, fn = targets[data[0] % len(targets)]
    try:
        fn(bytes(data[1:]))
    except MadviewError as e:
        str(e)  # formatting the message must not fail either


def signature(exc: BaseException) -> str:
    """``Type@file:line`` of the innermost frame in madview (or the last frame): one name per bug."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = next(
        (f for f in reversed(tb) if f"{os.sep}madview{os.sep}" in f.filename), tb[-1] if tb else None
    )
    loc = f"{Path(where.filename).name}:{where.lineno}" if where else "?"
    return f"{type(exc).__name__}@{loc}"


def seeds(group: str) -> list[bytes]:
    """Seed inputs: the demo fleet's files (and small hand-made ones) tagged for their target."""
    out: list[bytes] = []
    if group == "ship":
        for i, rel in enumerate(SHIP_FILES):
            out.append(bytes([0, i]) + (SHIPS / rel).read_bytes())
        return out
    ix = {name: bytes([i]) for i, (name, _f) in enumerate(READERS)}
    for f in sorted(SHIPS.rglob("*")):
        ext = f.suffix.lower().lstrip(".")
        if ext in ix and f.is_file() and (ext != "geo" or "LOD1" in f.parts):
            out.append(ix[ext] + f.read_bytes())
        if ext in ("shp", "lod") and f.is_file():
            out.append(ix["script"] + f.read_bytes())
    out = list(dict.fromkeys(out))  # the fleet shares its textures
    from madview.formats import lzss
    from madview.formats.big import write_archive

    small = (SHIPS / "R1" / "Kestrel.mad").read_bytes()
    enc = lzss.encode(small)
    out.append(ix["lzss"] + len(small).to_bytes(3, "little") + enc)
    files = [
        (f"R1\\{n}", (SHIPS / "R1" / n).read_bytes()) for n in ("Kestrel.shp", "Kestrel.lod", "Kestrel.mad")
    ]
    out.append(ix["big"] + write_archive(files))
    out.append(ix["big"] + write_archive(files, compress=False, sort=False))
    return out
