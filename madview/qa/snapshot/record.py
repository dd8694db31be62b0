"""``madview snapshot record``: render a SPEC's views into a baseline folder.

The folder gets one PNG per view and time, ``manifest.json`` (each image's file and pixel
hashes, each view's framing) and ``contact.png``. ``hashes_only``: no PNGs and no sheet,
only the manifest (a pack's baselines in a few kB). ``alternate``: the images of the
running renderer are added beside an existing record, keyed by its renderer string.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from madview.errors import MadviewError, UsageError
from madview.qa.snapshot.parallel import run_views
from madview.qa.snapshot.render import SnapshotRenderer, _in_view
from madview.qa.snapshot.sheet import entry_tile_label, sheet
from madview.qa.snapshot.spec import Spec, ViewSpec
from madview.qa.snapshot.store import (
    MANIFEST,
    PRIMARY,
    alternate_folder,
    dict_at,
    locked,
    pixels_sha256,
    read_manifest,
    safe_name,
    sha256_file,
    write_json,
)

CONTACT = "contact.png"


def _hex_color(c) -> str | None:
    return None if c is None else "".join(f"{int(x):02x}" for x in c)


def _entry(view: ViewSpec, shot, seconds: float, path: Path, pixels: str, backend: str, stored: bool) -> dict:
    from madview import __version__

    return {
        "file": path.name,
        "view": view.name,
        "ship": view.ship_text,
        "scenario": view.scenario_json(),
        "time": shot.time if isinstance(shot.time, str) else float(shot.time),
        "seconds": float(seconds),
        "size": list(view.size),
        "camera": list(view.camera) if view.camera is not None else None,
        "frame": view.frame,
        "team_colors": [_hex_color(view.base), _hex_color(view.stripe)] if view.base else None,
        "sha256": sha256_file(path) if stored else None,
        "pixels_sha256": pixels,
        "madview": __version__,
        "backend": backend,
    }


@dataclass
class RecordResult:
    out_dir: Path
    images: list[Path]
    manifest: Path
    contact: Path | None
    removed: list[Path] = field(default_factory=list)
    hashes: int = 0  # images recorded (as PNG or as hash)
    alternate: str | None = None  # the renderer string of an alternate record


def view_record(view: ViewSpec, framing) -> dict:
    return {**view.framing_key(), "framing": framing.json()}


def _entry_tile(out: Path, e: dict):
    """A contact-sheet tile for a manifest entry (loaded from its PNG)."""
    from madview.qa.imagecompare import load_image

    name = e.get("file")
    if not safe_name(name) or "/" in name or e.get("sha256") is None or not (out / name).is_file():
        return None
    try:
        img = load_image(out / name)
    except Exception:  # an unreadable PNG: leave it off the sheet, compare will say so
        return None
    return entry_tile_label(e), img


def _record_view(r: SnapshotRenderer, view: ViewSpec, args) -> dict:
    """Render one view (fresh framing, or the primary's for an alternate) and write its PNGs.
    Returns {"view": record, "entries": [...], "images": [paths]}: runs in a worker with --jobs."""
    from madview.qa.imagecompare import save_image
    from madview.render.headless import Framing

    out, hashes_only, alt, primary_framings, primary_entries, backend = args
    try:
        if alt is None:
            framing = r.frame(view)
        else:
            rec = primary_framings.get(view.name.lower())
            framing = (
                Framing.from_json(rec["framing"])
                if isinstance(rec, dict) and "framing" in rec
                else r.frame(view)
            )
        shots = r.render(view, framing)
    except (MadviewError, ValueError) as e:
        raise _in_view(None, view, e) from None
    entries, images = [], []
    for shot, seconds, img in shots:
        px = pixels_sha256(img)
        if alt is None:
            p = out / f"{shot.stem}.png"
            if not hashes_only:
                save_image(p, img)
                images.append(p)
            entries.append(_entry(view, shot, seconds, p, px, backend, not hashes_only))
            continue
        prim = primary_entries.get(f"{shot.stem}.png")
        file = None
        if isinstance(prim, dict) and prim.get("pixels_sha256") == px:
            file = prim.get("file") if prim.get("sha256") else None  # the same pixels: share the file
        elif not hashes_only:
            file = f"{alt}/{shot.stem}.png"
            images.append(save_image(out / file, img))
        entries.append(
            {
                "file": f"{shot.stem}.png",
                "pixels_sha256": px,
                "alt_file": file,
                "sha256": sha256_file(out / file) if file else None,
            }
        )
    return {"view": view_record(view, framing), "entries": entries, "images": images}


def record(
    spec: Spec,
    out_dir: str | os.PathLike,
    *,
    force: bool = False,
    renderer: SnapshotRenderer | None = None,
    backend: str | None = None,
    progress: bool | None = None,
    views=None,
    hashes_only: bool = False,
    alternate: bool = False,
    jobs: int = 1,
) -> RecordResult:
    """Render every view of ``spec`` into ``out_dir``: PNGs, ``manifest.json``, ``contact.png``.

    The manifest keeps, for each view, the camera and grid box it was framed with
    (``views.NAME.framing``), which :func:`compare` renders with again, and each image's
    ``pixels_sha256`` for ``compare --exact``.

    Existing files are refused before anything is rendered unless ``force``; with ``force``,
    images the previous manifest listed that the SPEC no longer makes are removed.

    ``views``: name patterns (see :meth:`Spec.select`): only those views are rendered; the
    other views' images and manifest entries are kept, the manifest and contact sheet are
    updated in place, and only the chosen views' images count as existing files.

    ``hashes_only``: write the manifest with the pixel hashes and no PNG or contact sheet.
    ``alternate``: add the running renderer's images to an existing record as an alternate
    (rendered with the primary's recorded cameras; an image whose pixels equal the primary's
    shares its file). ``jobs``: render in that many processes.

    The manifest is merged and written under a lock on the folder, atomically, so parallel
    records of different views of one folder keep each other's entries.
    """
    from madview.render.capture import progress_bar
    from madview.safefile import refuse_taken

    full = spec
    spec = spec.select(views)
    partial = bool(spec.selected)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a folder")
    own = renderer is None
    r = renderer or SnapshotRenderer(backend or spec.backend, spec.samples)
    try:
        if alternate:
            return _record_alternate(
                spec,
                out,
                r,
                force=force,
                hashes_only=hashes_only,
                jobs=jobs,
                backend=backend or spec.backend,
                progress=progress,
            )
        targets = [] if hashes_only else [out / f"{s.stem}.png" for _, s in spec.shots()]
        if not partial:
            targets += [out / MANIFEST] + ([] if hashes_only else [out / CONTACT])
        refuse_taken(targets, force)
        out.mkdir(parents=True, exist_ok=True)
        bname = r.backend_name()
        gl = r.renderer_string()
        with progress_bar(sum(len(v.shots) for v in spec.views), desc="record", enabled=progress) as bar:
            try:
                done = run_views(
                    spec,
                    _record_view,
                    (out, hashes_only, None, {}, {}, bname),
                    jobs=jobs,
                    renderer=r,
                    backend=backend or spec.backend,
                    samples=spec.samples,
                    bar=bar,
                )
            except MadviewError as e:
                raise MadviewError(f"{spec.path}: {e}") from None
    finally:
        if own:
            r.close()
    with locked(out):
        return _write_primary(
            full, spec, out, done, force=force, partial=partial, hashes_only=hashes_only, bname=bname, gl=gl
        )


def _write_primary(
    full: Spec,
    spec: Spec,
    out: Path,
    done: dict,
    *,
    force: bool,
    partial: bool,
    hashes_only: bool,
    bname: str,
    gl: str,
) -> RecordResult:
    from madview import __version__
    from madview.qa.imagecompare import DEFAULT_TOLERANCE, save_image

    chosen = {v.name.lower() for v in spec.views}
    old = read_manifest(out) if (force or partial) else None
    old_entries = [e for e in (old or {}).get("images", []) if isinstance(e, dict)] if old else []
    old_views = dict_at(old or {}, "views")

    def is_chosen(e: dict) -> bool:
        return not partial or str(e.get("view", "")).lower() in chosen

    images = [p for v in spec.views for p in done[v.name]["images"]]
    removed = []
    if old is not None and force:
        keep = {p.name for p in images} if not hashes_only else set()
        for e in old_entries:
            name = e.get("file")
            if (
                is_chosen(e)
                and safe_name(name)
                and "/" not in name
                and name not in keep
                and (out / name).is_file()
            ):
                (out / name).unlink()
                removed.append(out / name)
    entries, views_out = [], {}
    if partial:
        order = [v.name for v in full.views]
        kept: dict[str, list[dict]] = {}
        for e in old_entries:
            if not is_chosen(e):
                kept.setdefault(str(e.get("view", "")), []).append(e)
        for n in order + [n for n in kept if n not in order]:
            if n in done:
                entries += done[n]["entries"]
                views_out[n] = done[n]["view"]
            elif n in kept:
                entries += kept[n]
                if isinstance(old_views.get(n), dict):
                    views_out[n] = old_views[n]
    else:
        for v in spec.views:
            entries += done[v.name]["entries"]
            views_out[v.name] = done[v.name]["view"]
    manifest = {
        "madview": __version__,
        "backend": bname,
        "gl_renderer": gl,
        "samples": spec.samples,
        "spec": spec.path.name,
        "tolerance": {
            "threshold": DEFAULT_TOLERANCE.threshold,
            "max_fraction": DEFAULT_TOLERANCE.max_fraction,
        },
        "hashes_only": hashes_only and not any(e.get("sha256") for e in entries),
        "images": entries,
        "views": views_out,
    }
    mpath = write_json(out / MANIFEST, manifest)
    cpath = None
    if not manifest["hashes_only"]:
        tiles = [t for t in (_entry_tile(out, e) for e in entries) if t is not None]
        cpath = save_image(out / CONTACT, sheet(tiles))
    return RecordResult(out, images, mpath, cpath, removed, hashes=sum(len(done[n]["entries"]) for n in done))


def _record_alternate(
    spec: Spec,
    out: Path,
    r: SnapshotRenderer,
    *,
    force: bool,
    hashes_only: bool,
    jobs: int,
    backend: str,
    progress,
) -> RecordResult:
    from madview.render.capture import progress_bar

    man = read_manifest(out)
    if man is None:
        raise UsageError(
            f"{out / MANIFEST}: no record to add an alternate to (record the primary first: "
            f"madview snapshot record {spec.path} -o {out})"
        )
    key = r.renderer_string()
    if key == man.get("gl_renderer"):
        raise UsageError(
            f"{out}: the primary baselines were recorded on this renderer ({key}); --alternate "
            "records another backend's images (re-record the primary with --force instead)"
        )
    alts = dict_at(man, "alternates")
    by_file = {
        e["file"]: e for e in man.get("images", []) if isinstance(e, dict) and isinstance(e.get("file"), str)
    }
    have = [
        f"{s.stem}.png"
        for _, s in spec.shots()
        if isinstance(by_file.get(f"{s.stem}.png", {}).get("alternates"), dict)
        and key in by_file[f"{s.stem}.png"]["alternates"]
    ]
    if have and not force:
        raise UsageError(
            f"{out}: {have[0]} already has an alternate for {key}"
            + (f" (and {len(have) - 1} more)" if len(have) > 1 else "")
            + "; use --force to replace"
        )
    missing = [f"{s.stem}.png" for _, s in spec.shots() if f"{s.stem}.png" not in by_file]
    if missing:
        raise UsageError(
            f"{out}: {missing[0]} is not in the primary record; record it first "
            "(an alternate is added to images the primary has)"
        )
    folder = alternate_folder(key)
    views_rec = (
        {str(k).lower(): v for k, v in man.get("views", {}).items()}
        if isinstance(man.get("views"), dict)
        else {}
    )
    bname = r.backend_name()
    with progress_bar(sum(len(v.shots) for v in spec.views), desc="record", enabled=progress) as bar:
        try:
            done = run_views(
                spec,
                _record_view,
                (out, hashes_only, folder, views_rec, by_file, bname),
                jobs=jobs,
                renderer=r,
                backend=backend,
                samples=spec.samples,
                bar=bar,
            )
        except MadviewError as exc:
            raise MadviewError(f"{spec.path}: {exc}") from None
    from madview import __version__

    with locked(out):
        man = read_manifest(out) or man
        alts = dict_at(man, "alternates")
        alts[key] = {"backend": bname, "folder": folder, "madview": __version__}
        man["alternates"] = alts
        new = {e["file"]: e for v in spec.views for e in done[v.name]["entries"]}
        for e in man.get("images", []):
            if isinstance(e, dict) and e.get("file") in new:
                n = new[e["file"]]
                a = dict_at(e, "alternates")
                a[key] = {"file": n["alt_file"], "pixels_sha256": n["pixels_sha256"], "sha256": n["sha256"]}
                e["alternates"] = dict(sorted(a.items()))
        mpath = write_json(out / MANIFEST, man)
    images = [p for v in spec.views for p in done[v.name]["images"]]
    return RecordResult(out, images, mpath, None, hashes=len(new), alternate=key)


__all__ = ["CONTACT", "PRIMARY", "RecordResult", "record", "view_record"]
