"""The codes are documented once: docs/check-codes.md, generated from madview.findings.REGISTRY by
scripts/gen_check_codes.py; the check page and the README link to it instead of carrying a copy."""

import re
from pathlib import Path

from madview.findings import all_codes
from tests import support

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "check-codes.md"
CODE_ROW = re.compile(r"^\| `([A-Za-z_.-]+)` \| (?:error|warning|info)", flags=re.M)


def test_the_generated_page_lists_every_code_and_is_up_to_date():
    gen = support.load_script("scripts/gen_check_codes.py")
    assert gen.OUT == DOC
    text = gen.render()
    rows = re.findall(r"^\| `([^`]+)` \|", text, flags=re.M)
    assert sorted(rows) == sorted(all_codes()), "every registered code, once"
    assert DOC.read_text(encoding="utf-8") == text, (
        "docs/check-codes.md is stale: run scripts/gen_check_codes.py"
    )


def test_the_check_page_and_the_readme_link_the_codes_and_carry_no_copy():
    assert "](check-codes.md)" in (ROOT / "docs" / "check.md").read_text(encoding="utf-8")
    assert "](docs/check-codes.md)" in (ROOT / "README.md").read_text(encoding="utf-8")
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        if md == DOC:
            continue
        rows = CODE_ROW.findall(md.read_text(encoding="utf-8"))
        assert rows == [], (
            f"{md.relative_to(ROOT)} carries code rows ({len(rows)}); link docs/check-codes.md instead"
        )
