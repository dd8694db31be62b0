"""pytest plugin registered by the madview package: the ``madview_snapshot`` fixture.

A mod team's test renders a ship headless and compares it with a baseline PNG::

    def test_kestrel_wings(madview_snapshot):
        madview_snapshot("../ships/R1/Kestrel.shp", anim="Wings_Open", times=[0, "end"], name="kestrel-wings")

    def test_halberd_damaged(madview_snapshot):
        madview_snapshot("ships/R1/Halberd.shp", open="gun", health=0.3, time="end")   # name: the test's

The arguments are a SPEC view's fields (:mod:`madview.qa.snapshot`): ``ship`` (relative to the
test file's folder, absolute, or ``ARCHIVE.big:PATH``), ``anim`` / ``open`` / ``close`` /
``start``, ``time`` or ``times``, ``size``, ``camera``, ``health``, ``team_colors``,
``seed``, ``lod``, ``data``, ``grid``, ``axes``, ``wireframe``, ``frame``, and ``name``
(default: the test's name). Baselines are ``NAME.png`` (``NAME-TIME.png`` for several
times) in the folder ``madview_baselines`` (ini option, default ``baselines``, relative
to the test file's folder). Images are compared with madview's one metric
(:mod:`madview.qa.imagecompare`).

- A missing baseline fails, saying how to create it; nothing is written silently.
- ``pytest --madview-update-baselines`` (or ``MADVIEW_UPDATE_BASELINES=1``) writes the
  baselines that are missing or no longer match, and keeps the ones that still match.
- A mismatch writes ``NAME.actual.png``, ``NAME.expected.png`` and ``NAME.diff.png`` into
  the failure folder (``MADVIEW_FAILURE_DIR``, else ini ``madview_failures`` relative to the
  rootdir, else ``_failures`` beside the baselines folder) and fails with the summary.
- The camera is stored beside the baselines as ``NAME.camera.json`` (the
  :class:`madview.render.headless.Framing` the baselines were rendered with, and the call's ship,
  scenario, size, camera, frame and lod) and the comparison renders with exactly that
  camera, so an edit that makes a clip reach further (a wing that swings wider) fails only
  where the ship changed, with a diff around the moved part. Commit it with the PNGs. Without
  the file (baselines from an older madview), or once the call's ship, scenario, size,
  camera, frame or lod changed, the view is framed anew as ``madview snapshot record`` does.
  Updating keeps everything while the stored camera still reproduces every baseline of the
  call; otherwise it frames anew, writes the baselines that no longer match and the new
  camera file.

- The baselines folder also gets ``manifest.json`` (written when updating): each image's
  ``pixels_sha256`` and each view's camera, like ``madview snapshot record``'s. It is merged
  under a lock on the folder and written atomically, so ``pytest -n auto`` (pytest-xdist)
  never loses an entry; every other file is per view.
- ``--madview-exact``: pass an image only when the SHA-256 of its pixels equals the
  manifest's (``--madview-fallback-metric``: judge a mismatch by the metric instead).
- ``--madview-report DIR``: write the HTML review page and ``report.json`` of every
  ``madview_snapshot`` call of the run (:mod:`madview.qa.snapshot.report`); with xdist each
  worker hands its rows to the controller, which writes the page once.
- ``madview_snapshot.view(VIEW)`` takes a :class:`~madview.qa.snapshot.ViewSpec` from
  ``load_spec(SPEC).views`` (parametrize a test over a SPEC's views).
- Alternates: a baseline folder's manifest may carry per-backend alternates (``madview
  snapshot record --alternate``); the fixture picks the running renderer's.

One headless GL context serves each process; it is made by the first test that renders.
Importing this module loads no GL (pytest loads it in every run of a project with madview).
Ini options: ``madview_baselines``, ``madview_failures``, ``madview_backend`` (auto|egl|osmesa),
``madview_size`` (default ``320x180``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

UPDATE_FLAG = "--madview-update-baselines"
CAMERA_SUFFIX = ".camera.json"
REPORT_FLAG = "--madview-report"
EXACT_FLAG = "--madview-exact"
FALLBACK_FLAG = "--madview-fallback-metric"
_written_key = pytest.StashKey[list]()
_rows_key = pytest.StashKey[list]()
_PARTS = ".parts"


def _kept_row(view: str, label: str, base: Path, c, secs):
    """The row of an update run whose image still matches its baseline (the baseline is kept)."""
    from madview.qa.snapshot import PASS, Row  # imported when used: the plugin loads light

    return Row(
        view,
        label,
        base.name,
        PASS,
        c.fraction,
        c.max_diff,
        c.differing,
        c.total,
        "baseline still matches: kept",
        baseline=base,
        seconds=float(secs),
    )


def pytest_addoption(parser) -> None:
    group = parser.getgroup("madview", "madview screenshot regression (madview_snapshot fixture)")
    group.addoption(
        UPDATE_FLAG,
        action="store_true",
        default=False,
        help="write madview_snapshot baselines that are missing or no longer match "
        "(same as MADVIEW_UPDATE_BASELINES=1)",
    )
    group.addoption(
        REPORT_FLAG,
        metavar="DIR",
        default=None,
        help="write an HTML review page (DIR/index.html) and DIR/report.json of every madview_snapshot",
    )
    group.addoption(
        EXACT_FLAG,
        action="store_true",
        default=False,
        help="madview_snapshot passes only pixels whose SHA-256 equals the baselines' manifest.json",
    )
    group.addoption(
        FALLBACK_FLAG,
        action="store_true",
        default=False,
        help="with --madview-exact: judge a hash mismatch by the image metric instead of failing",
    )
    parser.addini(
        "madview_baselines",
        "folder of madview_snapshot baselines, relative to each test file's folder (default: baselines)",
        default="baselines",
    )
    parser.addini(
        "madview_failures",
        "folder for failing renders and diffs, relative to the rootdir (default: "
        "_failures beside the baselines folder)",
        default="",
    )
    parser.addini(
        "madview_backend", "headless GL backend for madview_snapshot: auto, egl or osmesa", default="auto"
    )
    parser.addini("madview_size", "default image size for madview_snapshot (WIDTHxHEIGHT)", default="320x180")


def _updating(config) -> bool:
    if config.getoption(UPDATE_FLAG, default=False):
        return True
    return os.environ.get("MADVIEW_UPDATE_BASELINES", "").strip().lower() in ("1", "true", "yes")


def _is_worker(config) -> bool:
    return hasattr(config, "workerinput")  # a pytest-xdist worker


def _report_dir(config) -> Path | None:
    d = config.getoption(REPORT_FLAG, default=None)
    if not d:
        return None
    p = Path(os.path.expanduser(d))
    return p if p.is_absolute() else Path(str(config.invocation_params.dir)) / p


def pytest_configure(config) -> None:
    config.stash[_written_key] = []
    config.stash[_rows_key] = []
    rep = _report_dir(config)
    if rep is not None and not _is_worker(config):
        from madview.errors import MadviewError
        from madview.qa.snapshot.report import prepare

        try:
            prepare(rep)
        except MadviewError as e:
            raise pytest.UsageError(str(e)) from None
        parts = rep / _PARTS
        if parts.is_dir():
            for f in parts.glob("*.json"):
                f.unlink()


def pytest_sessionfinish(session, exitstatus) -> None:
    config = session.config
    rep = _report_dir(config)
    if rep is None:
        return
    rows = config.stash.get(_rows_key, [])
    from madview.qa.snapshot.store import read_json, write_json

    if _is_worker(config):  # hand the rows to the controller
        write_json(rep / _PARTS / f"{config.workerinput.get('workerid', os.getpid())}.json", rows)
        return
    parts = sorted((rep / _PARTS).glob("*.json")) if (rep / _PARTS).is_dir() else []
    for f in parts:
        rows = rows + (read_json(f) or [])
    from madview.qa.snapshot.compare import Row
    from madview.qa.snapshot.report import write_report

    rows.sort(key=lambda d: (d.get("nodeid", ""), d.get("order", 0)))
    objs = [Row.from_json(d) for d in rows]
    renderer = next((d.get("renderer") for d in rows if d.get("renderer")), "")
    alt = next((d.get("baseline_renderer") for d in rows if d.get("baseline_renderer")), "primary")
    page = write_report(
        rep,
        objs,
        title="madview_snapshot (pytest)",
        renderer=renderer,
        baseline_renderer=alt,
        exact=bool(config.getoption(EXACT_FLAG, default=False)),
        source="pytest",
        baselines=str(config.rootpath),
    )
    for f in parts:
        f.unlink()
    if (rep / _PARTS).is_dir() and not any((rep / _PARTS).iterdir()):
        (rep / _PARTS).rmdir()
    config.stash[_written_key].append(page)


def pytest_report_header(config):
    if _updating(config):
        return "madview: updating snapshot baselines (missing or changed ones are written)"
    return None


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    written = [p for p in config.stash.get(_written_key, []) if Path(p).name != "index.html"]
    pages = [p for p in config.stash.get(_written_key, []) if Path(p).name == "index.html"]
    for p in pages:
        terminalreporter.write_line(f"madview report: {p}")
    if written:
        terminalreporter.section("madview baselines written")
        for p in written:
            terminalreporter.write_line(str(p))


class _Session:
    """One snapshot renderer (and so one GL context) for the session, made on first use."""

    def __init__(self, config):
        self.config = config
        self._renderer = None

    @property
    def renderer(self):
        if self._renderer is None:
            from madview.qa.snapshot import SnapshotRenderer

            backend = (self.config.getini("madview_backend") or "auto").strip().lower()
            self._renderer = SnapshotRenderer(backend=backend)
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


@pytest.fixture(scope="session")
def madview_session(pytestconfig):
    """The session's madview snapshot renderer holder (the GL context is made lazily)."""
    s = _Session(pytestconfig)
    yield s
    s.close()


def _default_name(node_name: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", node_name).strip("_.-") or "snapshot"
    if not name[0].isalnum():
        name = "s" + name
    return name[:100]


def _plain(v):
    """Fixture arguments as the SPEC's TOML values: tuples as lists, paths as strings."""
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    if isinstance(v, tuple | list):
        return [_plain(x) for x in v]
    return v


def _write_camera(path: Path, view, framing) -> None:
    from madview import __version__
    from madview.qa.snapshot.store import write_json

    write_json(
        path, {"madview": __version__, "view": view.name, **view.framing_key(), "framing": framing.json()}
    )


def _merge_manifest(folder: Path, view, framing, entries: list[dict], renderer) -> Path | None:
    """Put one view's entries and camera into ``folder/manifest.json`` (under the folder's lock,
    atomically; entries sorted by file, views by name, so the file is the same whatever order
    parallel workers ran in). Returns the path when it changed."""
    from madview import __version__
    from madview.qa.imagecompare import DEFAULT_TOLERANCE
    from madview.qa.snapshot.record import view_record
    from madview.qa.snapshot.store import MANIFEST, locked, read_manifest, write_json

    with locked(folder):
        old = read_manifest(folder) or {}
        images = {
            e["file"]: e
            for e in old.get("images", [])
            if isinstance(e, dict)
            and isinstance(e.get("file"), str)
            and str(e.get("view", "")).lower() != view.name.lower()
        }
        for e in entries:
            images[e["file"]] = e
        views = {k: v for k, v in (old.get("views") or {}).items() if str(k).lower() != view.name.lower()}
        views[view.name] = view_record(view, framing)
        doc = {
            "madview": __version__,
            "backend": renderer.backend_name(),
            "gl_renderer": renderer.renderer_string(),
            "samples": renderer.samples,
            "spec": "pytest",
            "tolerance": {
                "threshold": DEFAULT_TOLERANCE.threshold,
                "max_fraction": DEFAULT_TOLERANCE.max_fraction,
            },
            "hashes_only": False,
            "images": [images[k] for k in sorted(images)],
            "views": {k: views[k] for k in sorted(views)},
        }
        if isinstance(old.get("alternates"), dict):
            doc["alternates"] = old["alternates"]
        if doc == old:
            return None
        return write_json(folder / MANIFEST, doc)


class SnapshotFixture:
    """``madview_snapshot(ship, anim=..., time=..., name=...)``: render and compare with the baselines.

    Returns the per-time rows (:class:`madview.qa.snapshot.Row`); fails the test on a mismatch
    or a missing baseline. ``madview_snapshot.view(VIEW)`` does the same for a SPEC's view.
    """

    def __init__(self, request, session: _Session):
        self._request = request
        self._session = session
        self._used: set[str] = set()
        self.test_dir = Path(str(request.node.path)).parent
        cfg = request.config
        b = Path(os.path.expanduser(cfg.getini("madview_baselines") or "baselines"))
        self.baseline_dir = b if b.is_absolute() else self.test_dir / b
        env = os.environ.get("MADVIEW_FAILURE_DIR")
        ini = cfg.getini("madview_failures")
        if env:
            self.failure_dir = Path(env)
        elif ini:
            f = Path(os.path.expanduser(ini))
            self.failure_dir = f if f.is_absolute() else Path(str(cfg.rootpath)) / f
        else:
            self.failure_dir = self.baseline_dir.parent / "_failures"
        self.update = _updating(cfg)
        self.exact = bool(cfg.getoption(EXACT_FLAG, default=False))
        self.fallback = bool(cfg.getoption(FALLBACK_FLAG, default=False))
        self.report = _report_dir(cfg)

    def __call__(self, ship, *, name: str | None = None, **fields):
        from madview.qa.snapshot import VIEW_KEYS, SpecError, Where, make_view, parse_size

        node = self._request.node.nodeid
        allowed = VIEW_KEYS - {"ship", "name"}
        unknown = sorted(set(fields) - allowed)
        if unknown:
            pytest.fail(
                f"{node}: madview_snapshot: unknown argument {unknown[0]!r} (expected ship, name and "
                f"{', '.join(sorted(allowed))})",
                pytrace=False,
            )
        if name is None:
            name = _default_name(self._request.node.name)
            if name.lower() in self._used:
                pytest.fail(
                    f"{node}: madview_snapshot is called more than once in this test: give each call "
                    "its own name=",
                    pytrace=False,
                )
        d = {k: _plain(v) for k, v in fields.items() if v is not None}
        d["ship"], d["name"] = os.fspath(ship), name
        where = Where(node, f"madview_snapshot({name!r})", relative_to="the test file's folder")
        problem = view = None
        try:
            size = parse_size(
                self._request.config.getini("madview_size") or "320x180", Where("ini", "madview_size")
            )
            view = make_view(d, self.test_dir, where, {"size": size})
        except SpecError as e:
            problem = str(e)
        if problem is not None:
            pytest.fail(problem, pytrace=False)
        return self.view(view)

    def view(self, view):
        """Render and compare one :class:`~madview.qa.snapshot.ViewSpec` (e.g. a SPEC's)."""
        from madview.errors import MadviewError
        from madview.qa.snapshot import ERROR, FAIL, MISSING
        from madview.qa.snapshot.compare import _Args, _compare_view
        from madview.qa.snapshot.store import pick_alternate, read_json, read_manifest

        node = self._request.node.nodeid
        if view.name.lower() in self._used and self._used:
            pytest.fail(
                f"{node}: madview_snapshot name {view.name!r} is used twice in this test", pytrace=False
            )
        self._used.add(view.name.lower())
        camera_file = self.baseline_dir / f"{view.name}{CAMERA_SUFFIX}"
        how = f"pytest {UPDATE_FLAG} (or MADVIEW_UPDATE_BASELINES=1)"
        problem = None
        try:
            renderer = self._session.renderer
            if self.update:
                from madview.qa.snapshot.compare import stored_framing

                stored, _why = stored_framing(read_json(camera_file), view)
                rows = self._update_view(renderer, view, stored, camera_file)
                self._keep(rows, renderer)
                return rows
            man = read_manifest(self.baseline_dir)
            entries = {
                e["file"]: e
                for e in (man or {}).get("images", [])
                if isinstance(e, dict) and isinstance(e.get("file"), str)
            }
            alt, _ = pick_alternate(man, renderer.renderer_string())
            args = _Args(
                self.baseline_dir,
                self.failure_dir,
                entries,
                {view.name.lower(): read_json(camera_file)},
                True,
                False,
                self.exact,
                self.fallback,
                0,
                alt,
                renderer.backend,
                renderer.samples,
                (self.report / "images") if self.report is not None else None,
            )
            rows = _compare_view(renderer, view, args)["rows"]
        except MadviewError as e:
            problem = f"{node}: madview_snapshot({view.name!r}): {e}"
        if problem is not None:
            pytest.fail(problem, pytrace=False)
        self._keep(rows, renderer)
        problems: list[str] = []
        for row in rows:
            base = self.baseline_dir / row.file
            if row.status == ERROR:
                problems.append(f"{node}: madview_snapshot({view.name!r}): {row.message}")
                break
            if row.status == MISSING:
                problems.append(
                    f"madview_snapshot {view.name!r} t={row.time}: {row.message}; create it on "
                    f"purpose with {how} (the render is saved as {row.actual})"
                )
            elif row.status == FAIL:
                problems.append(
                    f"madview_snapshot {view.name!r} t={row.time}: {row.message}\n"
                    f"  baseline {base}\n  render   {row.actual}\n  diff     {row.diff}\n"
                    f"  to accept the new render: {how}"
                )
        if problems:
            pytest.fail("\n".join(problems), pytrace=False)
        return rows

    def _keep(self, rows, renderer) -> None:
        """Remember the rows for the report (``--madview-report``)."""
        if self.report is None:
            return
        from madview.qa.imagecompare import load_image, save_image

        node = self._request.node.nodeid
        out = self.report / "images"
        for i, row in enumerate(rows):
            if (
                row.status == "PASS"
                and row.actual is None
                and row.baseline is not None
                and row.baseline.is_file()
            ):
                row.actual = save_image(out / f"{row.file[:-4]}.actual.png", load_image(row.baseline))
            d = row.json()
            d.update(nodeid=node, order=i, renderer=renderer.renderer_string())
            self._request.config.stash[_rows_key].append(d)

    def _update_view(self, renderer, view, stored, camera_file: Path):
        """Update mode. Nothing is written while the recorded camera still reproduces every
        baseline; otherwise the view is framed anew, the baselines that no longer match are
        written and the camera file is (re)written. The manifest gets the view's entries."""
        from madview.qa.imagecompare import DEFAULT_TOLERANCE, compare_images, load_image

        framing = None
        rows = None
        if stored is not None:
            kept = []
            for shot, secs, img in renderer.render(view, stored):
                base = self.baseline_dir / f"{shot.stem}.png"
                if not base.is_file():
                    break
                c = compare_images(img, load_image(base), DEFAULT_TOLERANCE)
                if not c.ok:
                    break
                kept.append(_kept_row(view.name, shot.label, base, c, secs))
            else:
                framing, rows = stored, kept
        if rows is None:
            framing = renderer.frame(view)
            rows = [
                self._update(self.baseline_dir / f"{shot.stem}.png", img, view.name, shot.label, secs)
                for shot, secs, img in renderer.render(view, framing)
            ]
            if not framing.same_as(stored):
                _write_camera(camera_file, view, framing)
                self._request.config.stash[_written_key].append(camera_file)
        self._manifest(renderer, view, framing, rows)
        return rows

    def _manifest(self, renderer, view, framing, rows) -> None:
        from madview.qa.imagecompare import load_image
        from madview.qa.snapshot.compare import render_command
        from madview.qa.snapshot.record import _entry

        entries = []
        for shot, row in zip(view.shots, rows):
            base = self.baseline_dir / row.file
            from madview.qa.snapshot.store import pixels_sha256

            row.pixels_sha256 = pixels_sha256(load_image(base))
            entries.append(
                _entry(view, shot, row.seconds or 0.0, base, row.pixels_sha256, renderer.backend_name(), True)
            )
            c = framing.camera
            row.camera = [float(c.azimuth), float(c.elevation), float(c.distance)]
            row.ship, row.scenario = view.ship_text, view.scenario.label()
            row.command = render_command(
                view, row.seconds, framing, backend=renderer.backend, samples=renderer.samples, out=row.file
            )
        p = _merge_manifest(self.baseline_dir, view, framing, entries, renderer)
        if p is not None:
            self._request.config.stash[_written_key].append(p)

    def _update(self, base: Path, img, view: str, label: str, secs: float):
        from madview.qa.imagecompare import DEFAULT_TOLERANCE, compare_images, load_image, save_image
        from madview.qa.snapshot import PASS, Row

        if base.is_file():
            c = compare_images(img, load_image(base), DEFAULT_TOLERANCE)
            if c.ok:
                return _kept_row(view, label, base, c, secs)
        save_image(base, img)
        self._request.config.stash[_written_key].append(base)
        return Row(
            view, label, base.name, PASS, message="baseline written", baseline=base, seconds=float(secs)
        )


@pytest.fixture
def madview_snapshot(request, madview_session):
    """Render a ship headless and compare it with a baseline: ``madview_snapshot(ship, anim=..., time=...)``."""
    return SnapshotFixture(request, madview_session)
