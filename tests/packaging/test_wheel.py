"""The release artefacts: ``python -m build`` makes one sdist and one pure wheel, and that wheel,
installed into a fresh venv outside the checkout, renders a demo ship from its own files.

Offline and quick (about 15 s): the builds run without isolation (setuptools and build come from
the dev extras), the wheel is installed with ``--no-deps``, and the fresh venv reaches the test
interpreter's dependencies through a ``.pth`` file that lists their folders (plain paths: the
``.pth`` files inside them, such as a dev checkout's editable hook, are not run). The test asserts
that madview is imported from the fresh venv, not from the checkout.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests import support

ROOT = support.ROOT
#: what a build needs from the checkout (the rest of it is not part of the package)
SOURCES = ("pyproject.toml", "README.md", "madview", "shaders", "assets")


def _run(argv: list, cwd: Path, env: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    r = subprocess.run(
        [str(a) for a in argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert r.returncode == 0, f"{argv}: rc {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


def _checkout_copy(dst: Path) -> Path:
    """The files a build reads, copied (the build then writes its build/ and egg-info there)."""
    dst.mkdir()
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(src, dst / name)
    return dst


def _venv_python(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _dependency_folders() -> list[str]:
    """The test interpreter's site folders (where numpy, moderngl... are), none holding a madview."""
    out = []
    for p in sys.path:
        path = Path(p) if p else None
        if path is None or not path.is_dir() or path.name not in ("site-packages", "dist-packages"):
            continue
        if (path / "madview").exists():
            continue
        out.append(str(path))
    return out


def _expected_files() -> set[str]:
    """Every file the wheel must hold under madview/, as the checkout lays them out."""
    want = {f"madview/{p.relative_to(ROOT / 'madview').as_posix()}" for p in (ROOT / "madview").rglob("*.py")}
    want |= {"madview/qa/snapshot/report.schema.json"}
    for top in ("shaders", "assets"):
        want |= {f"madview/{p.relative_to(ROOT).as_posix()}" for p in (ROOT / top).rglob("*") if p.is_file()}
    return {w for w in want if "__pycache__" not in w}


@pytest.mark.gl
def test_build_makes_one_sdist_and_one_pure_wheel_that_renders_from_a_fresh_venv(tmp_path):
    src = _checkout_copy(tmp_path / "src")

    # python -m build: the sdist, then the wheel built from that sdist
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", dist, src], cwd=tmp_path)
    sdists, wheels = sorted(dist.glob("*.tar.gz")), sorted(dist.glob("*.whl"))
    assert len(sdists) == 1 and len(wheels) == 1, sorted(p.name for p in dist.iterdir())
    wheel = wheels[0]
    assert wheel.name.startswith("madview-") and wheel.name.endswith("-py3-none-any.whl"), wheel.name

    # pip wheel: the same single pure wheel
    pip_dir = tmp_path / "pip"
    _run(
        [sys.executable, "-m", "pip", "wheel", src, "--no-deps", "--no-build-isolation", "-w", pip_dir],
        cwd=tmp_path,
    )
    assert [p.name for p in pip_dir.iterdir()] == [wheel.name]

    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        tag = z.read(next(n for n in names if n.endswith(".dist-info/WHEEL"))).decode()
        shader = z.read("madview/shaders/mesh.vert")
    assert "Root-Is-Purelib: true" in tag and "Tag: py3-none-any" in tag, tag
    missing = _expected_files() - names
    assert not missing, f"the wheel lacks {sorted(missing)[:10]}"
    assert not [n for n in names if n.endswith((".pyx", ".c", ".so", ".pyd"))]
    assert shader == (ROOT / "shaders" / "mesh.vert").read_bytes()

    # a fresh venv outside the checkout: the wheel alone, the dependencies through a .pth
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=tmp_path)
    py = _venv_python(venv)
    site = Path(
        _run(
            [py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp_path
        ).stdout.strip()
    )
    (site / "madview_test_deps.pth").write_text("\n".join(_dependency_folders()) + "\n")
    _run(
        [sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--no-index", wheel],
        cwd=tmp_path,
    )

    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("MADVIEW_")}
    where = _run(
        [py, "-c", "import madview.resources as r; print(r.__file__); print(r.default_ship_path())"],
        work,
        env,
    )
    module, kestrel = (Path(line) for line in where.stdout.split())
    assert module.is_relative_to(site), f"madview came from {module}, not the fresh venv's {site}"
    assert kestrel == site / "madview" / "assets" / "ships" / "R1" / "Kestrel.shp" and kestrel.is_file()

    out = work / "kestrel.png"
    script = venv / ("Scripts/madview.exe" if os.name == "nt" else "bin/madview")
    r = _run(
        [script, "render", kestrel, "--anim", "Wings_Open", "--time", "0.75", "--size", "96x54", "-o", out],
        work,
        env,
    )
    assert out.stat().st_size > 1000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", r.stdout
    listing = _run([py, "-m", "madview", "demo", "--list"], work, env).stdout
    assert "Kestrel" in listing and str(site) in listing and "Wings_Open" in listing
