"""The shared command-line options (madview/commands/_options.py) and where parsing may live."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from madview.cli import build_parser
from madview.commands import _options
from madview.commands import render as render_command
from madview.errors import UsageError
from madview.render.offscreen import Up

PACKAGE = Path(__file__).resolve().parents[1] / "madview"


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports (``from a.b import c`` counts as ``a.b`` and ``a.b.c``)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def test_up_is_a_typed_value():
    assert _options.parse_up(None) is Up.PLUS_X
    assert _options.parse_up("y") is Up.PLUS_Y
    assert _options.parse_up(" -Z ") is Up.MINUS_Z
    with pytest.raises(UsageError, match=r"--up 'w': expected a ship axis like \+x"):
        _options.parse_up("w")


def test_render_arguments_become_one_options_value():
    parser, _ = build_parser("render")
    args = parser.parse_args(
        ["render", "x.shp", "-o", "x.png", "--team-colors", "ff0000,00ff00", "--light", "key", "--no-grid"]
    )
    opts = _options.render_options(args)
    assert opts.team_colors() == ((255, 0, 0), (0, 255, 0))
    assert opts.light == "key" and not opts.grid and opts.axes
    with pytest.raises(UsageError, match="--light 'disco'"):
        _options.render_options(parser.parse_args(["render", "x.shp", "-o", "x.png", "--light", "disco"]))


def test_namespace_is_a_commands_defaults_with_values_set():
    ns = _options.namespace(render_command.add_arguments, ship="a.shp", output="a.gif", anim="Wings_Open")
    assert (ns.ship, ns.output, ns.anim) == ("a.shp", "a.gif", "Wings_Open")
    assert ns.size == "1280x720" and ns.health == 1.0 and ns.request == [] and ns.ghosts is None
    with pytest.raises(TypeError, match="no such argument: colour"):
        _options.namespace(render_command.add_arguments, colour="red")


def test_no_module_runs_the_command_line_again():
    """Only ``python -m madview`` calls :func:`madview.cli.main`; commands call the library."""
    callers = [
        p.relative_to(PACKAGE).as_posix()
        for p in PACKAGE.rglob("*.py")
        if p.name != "__main__.py" and any(m.startswith("madview.cli") for m in _imports(p))
    ]
    assert callers == []


def test_the_library_parses_no_command_line():
    """argparse is the commands' (and the CLI's): render/, ui/, scenario.py and model.py take typed
    values; and ui/ gets ``madview check`` injected instead of importing qa/."""
    library = [*(PACKAGE / "render").glob("*.py"), *(PACKAGE / "ui").glob("*.py")]
    library += [PACKAGE / "scenario.py", PACKAGE / "model.py", PACKAGE / "limits.py"]
    assert [p.name for p in library if "argparse" in _imports(p)] == []
    ui = [
        p.name for p in (PACKAGE / "ui").glob("*.py") if any(m.startswith("madview.qa") for m in _imports(p))
    ]
    assert ui == []


def test_up_takes_a_negative_axis_as_its_value_on_every_command():
    """``--up -z`` was "expected one argument" (only ``--up=-z`` worked): issue 28 item 12."""
    from madview.cli import command_names

    required = {"render": ["x.shp", "-o", "x.png"], "view": ["x.shp"]}
    with_up = []
    for name in command_names():
        parser, _ = build_parser(name)
        sub = parser._subparsers._group_actions[0].choices[name]  # type: ignore[union-attr]
        if "--up" not in sub._option_string_actions:
            continue
        with_up.append(name)
        for axis in ("-x", "-y", "-z", "-Z", "+y"):
            args = parser.parse_args([name, *required.get(name, ["x.shp"]), "--up", axis])
            assert args.up == axis
            assert _options.parse_up(args.up).value == axis.lower()
    assert {"render", "view"} <= set(with_up)
    # a negative axis is still no option of its own, nor a typo for one
    with pytest.raises(UsageError, match="--up '-w'"):
        _options.parse_up(build_parser("render")[0].parse_args(["render", "x.shp", "-o", "x", "--up=-w"]).up)
