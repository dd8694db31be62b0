"""The README documents every code `madview check` can report."""

from pathlib import Path

from madview.check import all_codes

README = Path(__file__).resolve().parents[2] / "README.md"


def test_every_check_code_is_in_the_readme():
    text = README.read_text(encoding="utf-8")
    missing = [code for code in all_codes() if f"| `{code}` |" not in text]
    assert not missing, f"README lacks {missing}: paste docs/check-codes.md's table (scripts/gen_check_codes.py)"
