"""The codes are documented once: docs/check-codes.md, generated from madview.findings.REGISTRY;
the README links to it instead of carrying a copy."""

import importlib.util
import re
from pathlib import Path

from madview.findings import all_codes

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOC = ROOT / "docs" / "check-codes.md"


def _gen():
    spec = importlib.util.spec_from_file_location("gen_check_codes", ROOT / "scripts" / "gen_check_codes.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_generated_doc_lists_every_code_and_is_up_to_date():
    text = _gen().render()
    rows = re.findall(r"^\| `([^`]+)` \|", text, flags=re.M)
    assert sorted(rows) == sorted(all_codes()), "every registered code, once"
    assert DOC.read_text(encoding="utf-8") == text, (
        "docs/check-codes.md is stale: run scripts/gen_check_codes.py"
    )


def test_the_readme_links_the_table_and_carries_no_copy():
    text = README.read_text(encoding="utf-8")
    assert "](docs/check-codes.md)" in text
    rows = re.findall(r"^\| `([A-Za-z_.-]+)` \| (?:error|warning|info)", text, flags=re.M)
    assert rows == [], f"the README carries code rows ({len(rows)}); link docs/check-codes.md instead"
