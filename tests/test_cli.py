"""The command line's start-up: one command imports only its own module; OpenBLAS's threads."""

from __future__ import annotations

import subprocess
import sys

import pytest

from madview import cli
from tests.support import cli_env

_PROBE = r"""
import sys
from madview.cli import main
try:
    main(sys.argv[1:])
except SystemExit:  # --help, --version
    pass
import os
mods = sorted(m for m in sys.modules if m.startswith("madview.commands.") or m.startswith("madview.ui"))
print("MODS", " ".join(mods))
print("BLAS", os.environ.get("OPENBLAS_NUM_THREADS"))
print("STDLIB", " ".join(m for m in ("shutil", "ctypes.util", "subprocess", "tempfile", "difflib") if m in sys.modules))
"""


def _probe(*argv, env=None):
    r = subprocess.run(
        [sys.executable, "-c", _PROBE, *argv],
        capture_output=True,
        text=True,
        env=env or cli_env(),
        timeout=120,
    )
    out = dict(
        line.split(" ", 1) for line in r.stdout.splitlines() if line.startswith(("MODS ", "BLAS ", "STDLIB "))
    )
    return r, out


def test_every_command_module_is_found_by_its_name():
    names = cli.command_names()
    assert "import" in names and names["import"] == "import_"
    _, commands = cli.build_parser()
    assert sorted(commands) == sorted(names)
    for name, mod in commands.items():
        assert mod.NAME == name


def test_one_command_imports_only_its_own_modules(tmp_path):
    r, out = _probe("info", "--help")
    assert r.returncode == 0, r.stderr
    mods = out["MODS"].split()
    assert "madview.commands.info" in mods
    assert not [m for m in mods if m.startswith("madview.ui")], mods
    # the shared options module (madview.commands._options) is not a command
    others = {m for m in mods if m.startswith("madview.commands.") and "._" not in m} - {
        "madview.commands.info"
    }
    assert not others, others


@pytest.mark.gl  # renders
@pytest.mark.linux  # with EGL (the modules a render imports on Linux)
def test_a_render_imports_no_stdlib_it_does_not_use(tmp_path):
    # argparse's own formatter imports shutil for every option, glcontext's backend lookup
    # ctypes.util (subprocess, tempfile), an unknown .shp key's hint difflib: ~15 ms of start-up
    from madview.resources import assets_dir

    ship = assets_dir() / "ships" / "R1" / "Kestrel.shp"
    r, out = _probe("render", str(ship), "-o", str(tmp_path / "k.png"), "--size", "64x48", "--backend", "egl")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "k.png").stat().st_size > 0
    assert out.get("STDLIB ", out.get("STDLIB", "")).strip() == "", out


def test_help_width_is_the_terminals(monkeypatch):
    import argparse

    for columns in ("100", "57"):
        monkeypatch.setenv("COLUMNS", columns)
        assert cli._Formatter("x")._width == argparse.HelpFormatter("x")._width
    monkeypatch.setenv("COLUMNS", "junk")
    assert cli._Formatter("x")._width == argparse.HelpFormatter("x")._width


def test_help_still_lists_every_command(capsys):
    try:
        cli.main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    text = capsys.readouterr().out
    for name in cli.command_names():
        assert f"    {name} " in text or f"    {name}\n" in text, name


def test_unknown_option_of_a_command_is_one_line(capsys):
    rc = cli.main(["info", "x.shp", "--no-such-option"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--no-such-option" in err


def test_openblas_single_thread_unless_the_user_says_otherwise():
    env = cli_env()
    env.pop("OPENBLAS_NUM_THREADS", None)
    _, out = _probe("--version", env=env)
    assert out["BLAS"] == "1"
    env["OPENBLAS_NUM_THREADS"] = "2"
    _, out = _probe("--version", env=env)
    assert out["BLAS"] == "2"
