"""pytest plugin registered by the madview package: the ``madview_snapshot`` fixture.

A mod team's test renders a ship headless and compares it with a baseline PNG::

    def test_kestrel_wings(madview_snapshot):
        madview_snapshot("../ships/R1/Kestrel.shp", anim="Wings_Open", times=[0, "end"], name="kestrel-wings")

    def test_halberd_damaged(madview_snapshot):
        madview_snapshot("ships/R1/Halberd.shp", open="gun", health=0.3, time="end")   # name: the test's

The arguments are a SPEC view's fields (:mod:`madview.snapshot`): ``ship`` (relative to the
test file's folder, absolute, or ``ARCHIVE.big:PATH``), ``anim`` / ``open`` / ``close`` /
``start``, ``time`` or ``times``, ``size``, ``camera``, ``health``, ``team_colors``,
``seed``, ``lod``, ``data``, ``grid``, ``axes``, ``wireframe``, ``frame``, and ``name``
(default: the test's name). Baselines are ``NAME.png`` (``NAME-TIME.png`` for several
times) in the folder ``madview_baselines`` (ini option, default ``baselines``, relative
to the test file's folder). Images are compared with madview's one metric
(:mod:`madview.render.imagecompare`).

- A missing baseline fails, saying how to create it; nothing is written silently.
- ``pytest --madview-update-baselines`` (or ``MADVIEW_UPDATE_BASELINES=1``) writes the
  baselines that are missing or no longer match, and keeps the ones that still match.
- A mismatch writes ``NAME.actual.png``, ``NAME.expected.png`` and ``NAME.diff.png`` into
  the failure folder (``MADVIEW_FAILURE_DIR``, else ini ``madview_failures`` relative to the
  rootdir, else ``_failures`` beside the baselines folder) and fails with the summary.
- The camera is stored beside the baselines as ``NAME.camera.json`` (the
  :class:`madview.headless.Framing` the baselines were rendered with, and the call's ship,
  scenario, size, camera, frame and lod) and the comparison renders with exactly that
  camera, so an edit that makes a clip reach further (a wing that swings wider) fails only
  where the ship changed, with a diff around the moved part. Commit it with the PNGs. Without
  the file (baselines from an older madview), or once the call's ship, scenario, size,
  camera, frame or lod changed, the view is framed anew as ``madview snapshot record`` does.
  Updating keeps everything while the stored camera still reproduces every baseline of the
  call; otherwise it frames anew, writes the baselines that no longer match and the new
  camera file.

One headless GL context serves the whole session; it is made by the first test that renders.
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
_written_key = pytest.StashKey[list]()


def pytest_addoption(parser) -> None:
    group = parser.getgroup("madview", "madview screenshot regression (madview_snapshot fixture)")
    group.addoption(UPDATE_FLAG, action="store_true", default=False,
                    help="write madview_snapshot baselines that are missing or no longer match "
                         "(same as MADVIEW_UPDATE_BASELINES=1)")
    parser.addini("madview_baselines", "folder of madview_snapshot baselines, relative to each test file's folder "
                                       "(default: baselines)", default="baselines")
    parser.addini("madview_failures", "folder for failing renders and diffs, relative to the rootdir (default: "
                                      "_failures beside the baselines folder)", default="")
    parser.addini("madview_backend", "headless GL backend for madview_snapshot: auto, egl or osmesa", default="auto")
    parser.addini("madview_size", "default image size for madview_snapshot (WIDTHxHEIGHT)", default="320x180")


def _updating(config) -> bool:
    if config.getoption(UPDATE_FLAG, default=False):
        return True
    return os.environ.get("MADVIEW_UPDATE_BASELINES", "").strip().lower() in ("1", "true", "yes")


def pytest_configure(config) -> None:
    config.stash[_written_key] = []


def pytest_report_header(config):
    if _updating(config):
        return "madview: updating snapshot baselines (missing or changed ones are written)"
    return None


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    written = config.stash.get(_written_key, [])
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
            from madview.snapshot import Renderer

            backend = (self.config.getini("madview_backend") or "auto").strip().lower()
            self._renderer = Renderer(backend=backend)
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


def _read_json(path: Path):
    import json

    try:
        return json.loads(path.read_text("utf-8"))
    except (OSError, ValueError):
        return None


def _write_camera(path: Path, view, framing) -> None:
    import json

    from madview import __version__

    doc = {"madview": __version__, "view": view.name, **view.framing_key(), "framing": framing.json()}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n", "utf-8")
    os.replace(tmp, path)


class SnapshotFixture:
    """``madview_snapshot(ship, anim=..., time=..., name=...)``: render and compare with the baselines.

    Returns the per-time rows (:class:`madview.snapshot.Row`); fails the test on a mismatch
    or a missing baseline.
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

    def __call__(self, ship, *, name: str | None = None, **fields):
        from madview.errors import MadviewError
        from madview.snapshot import (
            FAIL,
            MISSING,
            VIEW_KEYS,
            Row,
            SpecError,
            Where,
            compare_image,
            make_view,
            parse_size,
            stored_framing,
        )

        node = self._request.node.nodeid
        allowed = VIEW_KEYS - {"ship", "name"}
        unknown = sorted(set(fields) - allowed)
        if unknown:
            pytest.fail(f"{node}: madview_snapshot: unknown argument {unknown[0]!r} (expected ship, name and "
                        f"{', '.join(sorted(allowed))})", pytrace=False)
        if name is None:
            name = _default_name(self._request.node.name)
            if name.lower() in self._used:
                pytest.fail(f"{node}: madview_snapshot is called more than once in this test: give each call "
                            "its own name=", pytrace=False)
        d = {k: _plain(v) for k, v in fields.items() if v is not None}
        d["ship"], d["name"] = os.fspath(ship), name
        where = Where(node, f"madview_snapshot({name!r})", relative_to="the test file's folder")
        problem = view = None
        try:
            size = parse_size(self._request.config.getini("madview_size") or "320x180", Where("ini", "madview_size"))
            view = make_view(d, self.test_dir, where, {"size": size})
        except SpecError as e:
            problem = str(e)
        if problem is None and view.name.lower() in self._used:
            problem = f"{node}: madview_snapshot name {view.name!r} is used twice in this test"
        if problem is not None:
            pytest.fail(problem, pytrace=False)
        self._used.add(view.name.lower())
        camera_file = self.baseline_dir / f"{view.name}{CAMERA_SUFFIX}"
        stored, _why = stored_framing(_read_json(camera_file), view)
        how = f"pytest {UPDATE_FLAG} (or MADVIEW_UPDATE_BASELINES=1)"
        try:
            renderer = self._session.renderer
            if self.update:
                return self._update_view(renderer, view, stored, camera_file)
            shots = renderer.render(view, stored)  # None: framed anew
        except MadviewError as e:
            problem = f"{node}: madview_snapshot({view.name!r}): {e}"
        if problem is not None:
            pytest.fail(problem, pytrace=False)
        rows: list[Row] = []
        problems: list[str] = []
        for shot, _secs, img in shots:
            base = self.baseline_dir / f"{shot.stem}.png"
            row, _ = compare_image(img, base, self.failure_dir, view=view.name, time=shot.label)
            rows.append(row)
            if row.status == MISSING:
                problems.append(f"madview_snapshot {view.name!r} t={shot.label}: no baseline {base}; create it on "
                                f"purpose with {how} (the render is saved as {row.actual})")
            elif row.status == FAIL:
                problems.append(f"madview_snapshot {view.name!r} t={shot.label}: {row.message}\n"
                                f"  baseline {base}\n  render   {row.actual}\n  diff     {row.diff}\n"
                                f"  to accept the new render: {how}")
        if problems:
            pytest.fail("\n".join(problems), pytrace=False)
        return rows

    def _update_view(self, renderer, view, stored, camera_file: Path):
        """Update mode. Nothing is written while the recorded camera still reproduces every
        baseline; otherwise the view is framed anew, the baselines that no longer match are
        written and the camera file is (re)written."""
        from madview.render.imagecompare import DEFAULT_TOLERANCE, compare_images, load_image
        from madview.snapshot import PASS, Row

        if stored is not None:
            kept = []
            for shot, _secs, img in renderer.render(view, stored):
                base = self.baseline_dir / f"{shot.stem}.png"
                if not base.is_file():
                    break
                c = compare_images(img, load_image(base), DEFAULT_TOLERANCE)
                if not c.ok:
                    break
                kept.append(Row(view.name, shot.label, base.name, PASS, c.fraction, c.max_diff, c.differing,
                                c.total, "baseline still matches: kept", baseline=base))
            else:
                return kept
        framing = renderer.frame(view)
        rows = [self._update(self.baseline_dir / f"{shot.stem}.png", img, view.name, shot.label)
                for shot, _secs, img in renderer.render(view, framing)]
        if not framing.same_as(stored):
            _write_camera(camera_file, view, framing)
            self._request.config.stash[_written_key].append(camera_file)
        return rows

    def _update(self, base: Path, img, view: str, label: str):
        from madview.render.imagecompare import DEFAULT_TOLERANCE, compare_images, load_image, save_image
        from madview.snapshot import PASS, Row

        if base.is_file():
            c = compare_images(img, load_image(base), DEFAULT_TOLERANCE)
            if c.ok:
                return Row(view, label, base.name, PASS, c.fraction, c.max_diff, c.differing, c.total,
                           "baseline still matches: kept", baseline=base)
        save_image(base, img)
        self._request.config.stash[_written_key].append(base)
        return Row(view, label, base.name, PASS, message="baseline written", baseline=base)


@pytest.fixture
def madview_snapshot(request, madview_session):
    """Render a ship headless and compare it with a baseline: ``madview_snapshot(ship, anim=..., time=...)``."""
    return SnapshotFixture(request, madview_session)
