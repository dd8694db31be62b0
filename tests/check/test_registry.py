"""One vocabulary of codes: every code madview's source reports is registered once, in
madview.findings.REGISTRY, with a severity it may take there."""

import re
from pathlib import Path

import pytest

from madview import findings
from madview.findings import ERROR, INFO, REGISTRY, WARNING, Finding

SRC = Path(__file__).resolve().parents[2] / "madview"
# Finding("CODE", SEVERITY ...), make("CODE" ...), _f("CODE" ...), r.finding("CODE", SEV ...), code="CODE"
CALL = re.compile(r"""(?:Finding|make|_f|finding)\(\s*["']([A-Za-z][A-Za-z0-9_.-]+)["']\s*,\s*([A-Z]+\b)?""")
KW = re.compile(r"""code=["']([A-Z][A-Z0-9_]+)["']""")
ANIM = re.compile(r"""["'](anim\.[a-z-]+)["']""")


def _source_codes():
    used: dict[str, set] = {}
    for py in SRC.rglob("*.py"):
        if py.name == "findings.py":
            continue
        text = py.read_text(encoding="utf-8")
        for m in CALL.finditer(text):
            used.setdefault(m.group(1), set()).add(
                (py.name, m.group(2) if m.group(2) in ("ERROR", "WARNING", "INFO") else None)
            )
        for rx in (KW, ANIM):
            for m in rx.finditer(text):
                used.setdefault(m.group(1), set()).add((py.name, None))
    return used


def test_every_code_in_the_source_is_registered_with_a_severity_it_may_take():
    used = _source_codes()
    assert len(used) > 60  # the scan finds the codes (a broken regex would pass vacuously)
    missing = sorted(c for c in used if c not in REGISTRY)
    assert not missing, f"codes used but not registered in madview/findings.py: {missing}"
    sev = {"ERROR": ERROR, "WARNING": WARNING, "INFO": INFO}
    wrong = [
        (c, where, s)
        for c, uses in used.items()
        for where, s in uses
        if s is not None and sev[s] not in REGISTRY[c].severities
    ]
    assert not wrong, wrong


def test_a_code_is_registered_once_and_make_refuses_a_severity_it_cannot_take():
    with pytest.raises(ValueError, match="twice"):
        findings._c("MAD_IDENT", "mad", ERROR, "x", "y")
    assert findings.make("REST_POSE_JUMP", "m", INFO).severity == INFO
    with pytest.raises(ValueError, match="cannot be"):
        findings.make("MAD_IDENT", "m", INFO)
    with pytest.raises(KeyError):
        findings.make("NO_SUCH_CODE", "m")


def test_one_code_per_fact_the_duplicates_are_gone():
    """Issue 28 item 11: the Check panel showed ANIM_NAME_NOT_IN_MAD beside SHP_ANIM_MISSING and
    ANIM_TRACK_UNBOUND beside TRACK_UNBOUND: one fact, one code, one owner."""
    assert "ANIM_NAME_NOT_IN_MAD" not in REGISTRY and "ANIM_TRACK_UNBOUND" not in REGISTRY
    used = _source_codes()
    assert "ANIM_NAME_NOT_IN_MAD" not in used and "ANIM_TRACK_UNBOUND" not in used
    assert {"SHP_ANIM_MISSING", "TRACK_UNBOUND"} <= set(used)


def test_by_severity_puts_errors_first_and_keeps_file_order():
    fs = [
        Finding("A_INFO", INFO, "i1"),
        Finding("B_WARN", WARNING, "w1"),
        Finding("C_ERR", ERROR, "e1"),
        Finding("D_INFO", INFO, "i2"),
        Finding("E_ERR", ERROR, "e2"),
    ]
    got = [(s, [f.message for f in g]) for s, g in findings.by_severity(fs)]
    assert got == [("error", ["e1", "e2"]), ("warning", ["w1"]), ("info", ["i1", "i2"])]
    assert findings.by_severity([]) == []


def test_no_registered_code_is_dead():
    text = "\n".join(p.read_text(encoding="utf-8") for p in SRC.rglob("*.py") if p.name != "findings.py")
    built = {f"{k}_INTERNAL" for k in ("MAD", "GEO", "LIF")} if 'code=f"{kind}_INTERNAL"' in text else set()
    dead = [c for c in REGISTRY if c not in built and f'"{c}"' not in text and f"'{c}'" not in text]
    assert not dead, f"registered in madview/findings.py but reported nowhere: {dead}"
