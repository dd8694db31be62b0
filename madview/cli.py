"""Command line: ``madview [SHIP] [--anim NAME]`` opens the viewer; subcommands do the rest.

Each subcommand lives in ``madview/commands/<name>.py`` and provides
``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
The CLI only parses, calls the library and prints. Errors the user can cause
are :class:`madview.errors.MadviewError`: printed on one line, exit code 2.
"""

from __future__ import annotations

import os

# numpy's OpenBLAS starts a thread per core when numpy is imported, which costs a command
# 40-70 ms of CPU before it does anything; madview's linear algebra is on 4x4 matrices, which
# BLAS threads never speed up. Set before anything imports numpy; a user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import pkgutil  # noqa: E402
import sys  # noqa: E402
from types import ModuleType  # noqa: E402
from typing import Any, NoReturn, TextIO  # noqa: E402

from madview import __version__  # noqa: E402
from madview.errors import MadviewError, UsageError, escape_controls, os_error_message  # noqa: E402

DEFAULT_COMMAND = "view"


def command_names() -> dict[str, str]:
    """Every subcommand's name -> its module in ``madview.commands`` (``import_`` is ``import``):
    found without importing any of them."""
    import madview.commands as pkg

    return {
        info.name.rstrip("_"): info.name
        for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name)
        if not info.name.startswith("_")
    }


def _columns() -> int:
    """The terminal's width as ``shutil.get_terminal_size()`` finds it ($COLUMNS, then the
    terminal on stdout, else 80), without importing shutil (with bz2 and lzma: about 3 ms)."""
    try:
        columns = int(os.environ.get("COLUMNS", "0"))
    except ValueError:
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):
            columns = 0
    return columns if columns > 0 else 80


class _Formatter(argparse.HelpFormatter):
    """argparse's help layout; it makes one of these for every option added, and its own would
    import shutil each time to ask the terminal's width."""

    def __init__(
        self, prog: str, indent_increment: int = 2, max_help_position: int = 24, width: int | None = None
    ) -> None:
        super().__init__(
            prog, indent_increment, max_help_position, _columns() - 2 if width is None else width
        )


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad argument is a one-line UsageError with a hint, not a usage dump."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


class _EscapingStream:
    """A text stream that writes control characters from files as escapes (tab and newline kept;
    a carriage return only at the start of a write, as progress bars use it)."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, s: str) -> int:
        if isinstance(s, str):
            head = ""
            if s.startswith("\r"):
                head, s = "\r", s[1:]
            s = head + escape_controls(s, keep="\n\t")
        return self._stream.write(s)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def build_parser(only: str | None = None) -> tuple[argparse.ArgumentParser, dict[str, ModuleType]]:
    """The argument parser and ``{name: command module}``. ``only``: build just that command's
    parser (the others are left out, their modules not imported): what a run of one command
    needs, so ``madview render`` does not import the viewer's modules first, nor pay argparse
    for a dozen parsers it never uses (each looks up gettext catalogues: ~1.5 ms apiece)."""
    parser = _Parser(
        prog="madview",
        description="Preview Homeworld .MAD mesh animations exactly as the game plays them.",
        epilog="With no subcommand, 'madview SHIP [--anim NAME]' opens the viewer (same as 'madview view').",
    )
    parser.add_argument("--version", action="version", version=f"madview {__version__}")
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    commands = {}
    for name, module in command_names().items():
        if only is not None and name != only:
            continue
        mod = importlib.import_module(f"madview.commands.{module}")
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
        mod.add_arguments(p)
        commands[mod.NAME] = mod
    return parser, commands


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    names = command_names()
    # 'madview ship.shp --anim X' and bare 'madview' mean 'madview view ...'
    first = next((a for a in argv if a != "--debug"), None)
    if first not in names and first not in ("-h", "--help", "--version") and DEFAULT_COMMAND in names:
        idx = argv.index(first) if first is not None else len(argv)
        argv.insert(idx, DEFAULT_COMMAND)
        first = DEFAULT_COMMAND
    # one command runs: only its module is imported and only its options are built
    parser, commands = build_parser(first if first in names else None)
    out, err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _EscapingStream(out), _EscapingStream(err)
    try:
        return _run(parser, commands, argv)
    finally:
        sys.stdout, sys.stderr = out, err


def _run(parser: argparse.ArgumentParser, commands: dict[str, ModuleType], argv: list[str]) -> int:
    debug = "--debug" in argv
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            return 2
        debug = getattr(args, "debug", False)
        return int(commands[args.command].run(args) or 0)
    except MadviewError as e:
        if debug:
            raise
        print(f"madview: {escape_controls(str(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("madview: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as e:  # name too long, permission, disk full, dangling link...: the user's, not a bug
        if debug:
            raise
        print(f"madview: {os_error_message(e)}", file=sys.stderr)
        return 2
    except Exception as e:  # a bug in madview, not the user's fault: still one line
        if debug:
            raise
        print(
            f"madview: internal error: {type(e).__name__}: {escape_controls(str(e))} "
            "(run with --debug for a traceback)",
            file=sys.stderr,
        )
        return 3


if __name__ == "__main__":
    raise SystemExit(main())
