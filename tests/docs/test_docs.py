"""The documentation: the README a modder reads in five minutes, and the mkdocs site in docs/.

* the site builds with ``mkdocs build --strict`` (a broken link or anchor, or a page left out of
  the nav, fails it): this is how CI checks the docs, as part of ``make test``;
* every option each command's ``--help`` prints is on that command's page (``PAGES`` below maps
  each command to its page; a command without a page fails);
* the README is at most 300 lines, holds the two make commands, lists every command, and its
  links lead to files and headings that exist;
* nothing in the docs describes the compiled performance layer issue 26 removed;
* ``make bench``'s table writer (``benchmarks/perf_table.py``) writes into docs/performance.md.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from markdown.extensions.toc import slugify

from madview.cli import build_parser
from tests import support

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
README = ROOT / "README.md"

#: each command (a nested one as "snapshot record") -> the page that describes all its options;
#: "madview" is the top-level parser (--version, --debug)
PAGES = {
    "madview": "index.md",
    "demo": "index.md",
    "view": "viewer.md",
    "compare": "viewer.md",
    "render": "render.md",
    "pose": "clock.md",
    "check": "check.md",
    "snapshot": "snapshot.md",
    "snapshot record": "snapshot.md",
    "snapshot compare": "snapshot.md",
    "import": "authoring.md",
    "pack": "authoring.md",
    "ls": "big.md",
    "extract": "big.md",
    "export": "export.md",
    "info": "formats.md",
}


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _commands() -> dict[str, argparse.ArgumentParser]:
    """Every parser that --help can be asked of: the top level, each command, nested ones."""
    parser, _ = build_parser()
    found = {"madview": parser}
    todo = [(name, p) for name, p in _subcommands(parser).items()]
    while todo:
        name, p = todo.pop()
        found[name] = p
        todo += [(f"{name} {sub}", sp) for sub, sp in _subcommands(p).items()]
    return found


def _options(parser: argparse.ArgumentParser) -> list[str]:
    """The option strings --help prints (-h/--help left out: every command has them)."""
    out = []
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._SubParsersAction):
            continue
        out += [s for s in action.option_strings if s not in ("-h", "--help")]
    return out


def _mentions(text: str, option: str) -> bool:
    # the whole option: "-o" is not found inside "--output", nor "--json" inside "--json-x"
    return re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", text) is not None


COMMANDS = _commands()


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_option_of_a_command_is_on_its_page(command):
    assert command in PAGES, f"'{command}' has no page: add it to PAGES and describe its options there"
    page = DOCS / PAGES[command]
    text = page.read_text(encoding="utf-8")
    missing = [o for o in _options(COMMANDS[command]) if not _mentions(text, o)]
    assert missing == [], f"docs/{PAGES[command]} does not mention {command}'s options {missing}"


def test_the_page_table_names_only_commands_that_exist():
    assert sorted(set(PAGES) - set(COMMANDS)) == []
    assert all((DOCS / page).is_file() for page in PAGES.values())


def test_mkdocs_builds_the_site_strictly(tmp_path):
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "-f",
            str(ROOT / "mkdocs.yml"),
            "-d",
            str(site),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert r.returncode == 0, (
        f"mkdocs build --strict failed (pip install mkdocs-material):\n{r.stderr[-4000:]}"
    )
    pages = sorted(p.relative_to(DOCS).with_suffix(".html") for p in DOCS.rglob("*.md"))
    assert pages, "no pages in docs/"
    built = [p for p in pages if (site / p).is_file()]
    assert built == pages
    assert "Wings_Open" in (site / "index.html").read_text(encoding="utf-8")
    assert (site / "images" / "viewer.png").is_file()


def test_the_readme_is_short_and_holds_the_two_make_commands():
    text = README.read_text(encoding="utf-8")
    n = len(text.splitlines())
    assert n <= 300, f"README.md has {n} lines (at most 300: the rest belongs in docs/)"
    assert "make demo" in text and "make test" in text


def test_the_readme_lists_every_command_once_in_its_table():
    text = README.read_text(encoding="utf-8")
    rows = re.findall(r"^\| `madview ([a-z]+)", text, flags=re.M)
    top = {c for c in COMMANDS if c != "madview" and " " not in c}
    assert sorted(rows) == sorted(top), "one table row per command"


def _headings(md: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", md.read_text(encoding="utf-8"), flags=re.M | re.S)
    return {
        slugify(m.group(1).replace("`", ""), "-") for m in re.finditer(r"^#+ (.+?)\s*$", text, flags=re.M)
    }


def test_the_readme_links_lead_to_files_and_headings_that_exist():
    text = README.read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert any(link.startswith("docs/") for link in links)
    broken = []
    for link in links:
        if re.match(r"[a-z]+:", link):
            continue
        path, _, anchor = link.partition("#")
        target = ROOT / path
        if not target.exists() or (anchor and anchor not in _headings(target)):
            broken.append(link)
    assert broken == []


#: words that name the compiled performance layer issue 26 removed (the docs keep no trace of it)
REMOVED = (
    "_scene_c",
    "_geo_c",
    "_lzss_c",
    "hugepages",
    "prefetch",
    "read-ahead",
    "setup.py",
    "Cython",
    "MADVIEW_SCENE",
    "MADVIEW_GEO",
    "MADVIEW_LZSS",
    "MADVIEW_HUGEPAGES",
    "MADVIEW_PREFETCH",
    "M_ARENA_MAX",
)


def test_the_docs_do_not_describe_the_removed_performance_layer():
    found = []
    for md in [README, *sorted(DOCS.rglob("*.md"))]:
        for i, line in enumerate(md.read_text(encoding="utf-8").splitlines(), 1):
            found += [f"{md.relative_to(ROOT)}:{i}: {w}" for w in REMOVED if w.lower() in line.lower()]
    assert found == []


def test_make_bench_writes_its_table_into_the_performance_page(tmp_path, monkeypatch):
    writer = support.load_script("benchmarks/perf_table.py")
    page = DOCS / "performance.md"
    src = page.read_text(encoding="utf-8")
    assert src.count(writer.BEGIN) == 1 and src.count(writer.END) == 1
    log = tmp_path / "bench_demo.txt"
    log.write_text(
        'load average 0.5 / 0.4 / 0.3\nBENCH {"what": "a figure", "figure": "1.0 ms", "anchor": "2.0 ms",'
        ' "ratio": "2x faster", "goal": ">= 1.5x", "holds": true}\n',
        encoding="utf-8",
    )
    # the default page is docs/performance.md under the checkout (here: a copy of it)
    copy = tmp_path / "docs" / "performance.md"
    copy.parent.mkdir()
    copy.write_text(src, encoding="utf-8")
    monkeypatch.setattr(writer, "REPO", tmp_path)
    assert writer.main([str(log)]) == 0
    out = copy.read_text(encoding="utf-8")
    before, rest = out.split(writer.BEGIN)
    table, after = rest.split(writer.END)
    assert before == src.split(writer.BEGIN)[0] and after == src.split(writer.END)[1]
    assert "| bench_demo | a figure | 1.0 ms | 2.0 ms | 2x faster | >= 1.5x | yes |" in table
    # make bench calls the writer with its default page
    make = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert re.search(r"benchmarks/perf_table\.py build/bench/bench_\*\.txt\s*$", make, flags=re.M)
