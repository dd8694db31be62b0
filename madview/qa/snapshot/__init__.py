"""Screenshot regression tests for ships: a SPEC of views, recorded baselines, comparisons.

``madview snapshot record SPEC -o DIR`` renders every view of a SPEC headless into DIR
(one PNG per view and time, ``manifest.json``, ``contact.png``); ``madview snapshot
compare SPEC DIR`` renders them again and compares with the stored images using the
project's one image metric (:mod:`madview.qa.imagecompare`: a pixel differs when a
channel moved by more than 16 of 255; an image fails when more than 0.05 % of its pixels
differ). The pytest fixture ``madview_snapshot`` (:mod:`madview.qa.pytest_plugin`) does the
same inside a test.

The SPEC (TOML)
---------------
::

    [defaults]                     # all optional; a view's own field wins
    size = "320x180"               # or [320, 180]
    camera = "-35,25"              # azimuth,elevation[,distance]  (or [-35, 25] / [-35, 25, 400])
    health = 1.0                   # 0..1, for open/close (damaged variants)
    team_colors = "c0c0c8,2848a0"  # base,stripe as hex (or ["c0c0c8", "2848a0"])
    backend = "auto"               # auto | egl | osmesa   (defaults only: one context per run)
    samples = 4                    # MSAA 0, 1, 2, 4, 8     (defaults only)
    frame = "clip"                 # "clip": the camera frames the whole clip; "times": only the times shown
    grid = true                    # ground grid;  axes = true: world axes;  wireframe = false
    data = ["../HomeworldData"]    # extra folders/archives to search (relative to the SPEC)
    lod = 0                        # a level forced; or distance = 40: the level the game picks there
    times = [0.0]                  # default times

    known_failures = ["halberd-*", { view = "kestrel-end", reason = "driver bug" }]   # top level

    [[view]]
    name = "kestrel-open"          # unique (case-insensitively); the image file's name
    ship = "ships/R1/Kestrel.shp"  # relative to the SPEC file, or "Fleet.big:R1/Kestrel.shp"
    anim = "Wings_Open"            # exactly one of anim / open / close / start, or none (rest pose)
    times = [0, 0.75, "end"]       # seconds, or "start" / "middle" / "end" of the clip; or time = 1.5

    [[view]]
    name = "halberd-gun-damaged"
    ship = "ships/R1/Halberd.shp"
    open = "gun"                   # a state-machine request (gun, dock, special, door) at time 0
    health = 0.3
    time = "end"

A view with one time is stored as ``NAME.png``; with several, ``NAME-0.750s.png`` /
``NAME-end.png`` per time.

The camera
----------
``record`` frames each view on the whole clip (``frame = "clip"``, as ``madview render``
does for a GIF; ``"times"``: on the times shown), so adding a time does not move it, and
stores that framing in ``manifest.json`` under ``views.NAME.framing``: azimuth, elevation,
distance, target, field of view, clip radius, and the box the ground grid is laid out for
(:class:`madview.render.headless.Framing`). ``compare`` renders each view with exactly that
framing, so an edit that changes how far a clip reaches (a wing that swings wider) does not
re-frame the picture: only the moved part differs, and the diff points at it. A view is
framed anew, with a note, when ``--reframe`` is given, when the manifest has no framing for
it (an older record), or when what the camera depends on in the SPEC changed since the
record (its ``ship``, scenario, ``size``, ``camera``, ``frame``, ``lod`` or ``distance``). Re-record on
purpose to accept a new framing. The pytest fixture stores the same framing beside its
baselines as ``NAME.camera.json`` (:mod:`madview.qa.pytest_plugin`).

Failures and filters
--------------------
``compare`` marks each image PASS, FAIL (over the threshold, or another size), MISSING (no
baseline) or ERROR (the view's ship could not be loaded or rendered: the row carries the
one-line error and the other views are still compared); any but PASS exits 1. ``--view
NAME`` (repeatable; a glob such as ``'kestrel-*'``, any case) limits ``record`` or
``compare`` to the matching views; a pattern that matches no view is an error (exit 2).
``record --view`` leaves the other views' images and manifest entries alone and needs
``--force`` only when the chosen views' own images exist.

Exact mode, alternates, parallel runs, the report
------------------------------------------------
``record`` stores each image's ``pixels_sha256`` (SHA-256 of its RGBA8 pixels) in the
manifest; ``compare --exact`` passes an image only when the new render's pixels hash the
same (``--fallback-metric``: a mismatch is judged by the metric where a PNG is stored).
``record --hashes-only`` stores the manifest alone. ``record --alternate`` adds the running
renderer's images as an alternate keyed by its renderer string; ``compare`` picks the
alternate of the running renderer (else the primary) and says which. ``--jobs N`` renders
in N processes; manifests are merged under a lock and written atomically. ``--retries N``
renders a failing view again; the SPEC's ``known_failures`` are reported, not failed.
``compare --report DIR`` writes the HTML review page and ``report.json``
(:mod:`madview.qa.snapshot.report`).

Layout: :mod:`.spec` (the SPEC), :mod:`.render` (every GL call), :mod:`.record`,
:mod:`.compare`, :mod:`.store` (manifest, hashes, alternates, locks), :mod:`.parallel`
(``--jobs``), :mod:`.sheet` (contact sheets), :mod:`.report` (HTML and JSON).
"""

from madview.qa.snapshot.compare import (
    ERROR,
    FAIL,
    FAILURE_DIR,
    FAILURE_INDEX,
    MISSING,
    PASS,
    CompareResult,
    Row,
    compare,
    compare_image,
    format_table,
    render_command,
    stored_framing,
)
from madview.qa.snapshot.record import CONTACT, RecordResult, record, view_record
from madview.qa.snapshot.render import SnapshotRenderer, _clip_samples
from madview.qa.snapshot.spec import (
    VIEW_KEYS,
    KnownFailure,
    Shot,
    Spec,
    SpecError,
    ViewSpec,
    Where,
    load_spec,
    make_view,
    parse_size,
    parse_spec,
)
from madview.qa.snapshot.store import MANIFEST, PRIMARY, pixels_sha256

__all__ = [
    "CONTACT",
    "ERROR",
    "FAIL",
    "FAILURE_DIR",
    "FAILURE_INDEX",
    "MANIFEST",
    "MISSING",
    "PASS",
    "PRIMARY",
    "CompareResult",
    "KnownFailure",
    "RecordResult",
    "Row",
    "Shot",
    "SnapshotRenderer",
    "Spec",
    "SpecError",
    "VIEW_KEYS",
    "ViewSpec",
    "Where",
    "_clip_samples",
    "compare",
    "compare_image",
    "format_table",
    "load_spec",
    "make_view",
    "parse_size",
    "parse_spec",
    "pixels_sha256",
    "record",
    "render_command",
    "stored_framing",
    "view_record",
]
