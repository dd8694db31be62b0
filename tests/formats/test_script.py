"""The game's text-script tokenizer (FORMATS.md ".SHP and .LOD — text scripts")."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview.errors import FormatError
from madview.findings import SEVERITIES
from madview.formats import script
from madview.formats.script import CODES, c_atof, c_atoi, c_strtod, c_strtol, is_c_int, tokenize


def kv(sf):
    return [(e.key, e.value, e.line) for e in sf.entries]


def codes(sf):
    return [f.code for f in sf.findings]


def test_key_value_basics():
    sf = tokenize(b"LODFile R1\\Defender.lod\nmaxhealth   100  \n")
    assert kv(sf) == [("LODFile", "R1\\Defender.lod", 1), ("maxhealth", "100", 2)]
    assert sf.findings == []


@pytest.mark.parametrize(
    "line, key, value",
    [
        ("Key value", "Key", "value"),
        ("Key\tvalue", "Key", "value"),
        ("Key=value", "Key", "value"),
        ("Key = value", "Key", "value"),
        ("Key \t= \t value  \t", "Key", "value"),
        ("Key  two  words ", "Key", "two  words"),
        ("Key a\tb", "Key", "a\tb"),  # blanks inside the value are kept
        ("  Key value", "Key", "value"),  # leading blanks before the key skipped
        ("\tKey value", "Key", "value"),
        ("BindAnimations", "BindAnimations", ""),
        ("BindAnimations   ", "BindAnimations", ""),
        ("Key a=b", "Key", "a=b"),  # only the separator's '=' is dropped
    ],
)
def test_key_and_value_split(line, key, value):
    sf = tokenize(line.encode())
    assert kv(sf) == [(key, value, 1)]


def test_comments_sections_and_blank_lines():
    text = (
        "; a comment\n"
        "// another\n"
        "[Section]\n"
        "  ] closing\n"
        "\n"
        "   \t\n"
        "A 1 ; trailing\n"
        "B 2 // trailing\n"
        "C 3;x//y\n"
        "D R1\\a;b\n"
    )
    sf = tokenize(text.encode())
    assert kv(sf) == [("A", "1", 7), ("B", "2", 8), ("C", "3", 9), ("D", "R1\\a", 10)]
    assert codes(sf) == ["SCRIPT_TRAILING_COMMENT"] * 4
    assert all(f.line in (7, 8, 9, 10) for f in sf.findings)


def test_comment_right_after_key_is_not_reported():
    sf = tokenize(b"BindAnimations ; load the .mad\n")
    assert kv(sf) == [("BindAnimations", "", 1)]
    assert sf.findings == []


def test_crlf_reads_like_lf():
    lf = tokenize(b"A 1\nB two words\n; c\nC 3\n")
    crlf = tokenize(b"A 1\r\nB two words\r\n; c\r\nC 3\r\n")
    assert kv(lf) == kv(crlf)
    assert crlf.findings == []


def test_no_trailing_newline_and_line_numbers():
    sf = tokenize(b"\n\nA 1\n\nB 2")
    assert kv(sf) == [("A", "1", 3), ("B", "2", 5)]


def test_keys_case_sensitive_and_last_wins():
    sf = tokenize(b"A 1\na 2\nA 3\n")
    assert sf.get("A").value == "3" and sf.get("A").line == 3
    assert sf.get("a").value == "2"
    assert sf.get("missing") is None
    assert [e.value for e in sf.get_all("A")] == ["1", "3"]
    assert sf.keys() == ["A", "a"]


def test_unknown_keys_kept():
    sf = tokenize(b"whatever 1\nmaxvelocity 250.0\n")
    assert [e.key for e in sf.entries] == ["whatever", "maxvelocity"]


# --- every finding code: a trigger and a clean variant ---------------------------------

CASES = {
    "SCRIPT_NON_ASCII": (b"LODFile x.lod ; caf\xe9\n", b"LODFile x.lod\n; cafe\n"),
    "SCRIPT_TRAILING_COMMENT": (b"LODFile x.lod ; the lod\n", b"; the lod\nLODFile x.lod\n"),
    "SCRIPT_NUL_BYTE": (b"LODFile x.lod\0garbage\n", b"LODFile x.lod\n"),
    "SCRIPT_CR_LINE_ENDS": (b"A 1\rB 2\r", b"A 1\r\nB 2\r\n"),
    "SCRIPT_BOM": (b"\xef\xbb\xbfLODFile x.lod\n", b"LODFile x.lod\n"),
    "SCRIPT_NO_KEY": (b"= 5\n", b"A = 5\n"),
    "SCRIPT_LONG_LINE": (b"A " + b"x" * (1 << 20) + b"\n", b"A " + b"x" * ((1 << 20) - 2) + b"\n"),
    "SCRIPT_TOO_MANY_LINES": (b"A 1\n" * 100_001, b"A 1\n" * 100_000),
}


def test_every_code_has_a_case():
    assert set(CASES) == set(CODES)
    for code, (sev, desc) in CODES.items():
        assert sev in SEVERITIES and desc and code.startswith("SCRIPT_")


@pytest.mark.parametrize("code", sorted(CASES))
def test_code_triggered_and_clean(code):
    bad, clean = CASES[code]
    sf = tokenize(bad)
    hits = [f for f in sf.findings if f.code == code]
    assert hits, sf.findings
    for f in hits:
        assert f.severity == CODES[code][0]
        assert f.message
    assert code not in codes(tokenize(clean))


def test_non_ascii_in_value_vs_comment_and_bytes_kept():
    sf = tokenize(b"Name Caf\xe9_Open\n")
    assert sf.entries[0].value == "Caf\xe9_Open"  # latin-1, byte exact
    assert sf.entries[0].value.encode("latin-1") == b"Caf\xe9_Open"
    assert "key or value" in sf.findings[0].message
    sf = tokenize(b"A 1 ; \xff\xfe\n")
    assert "comment" in sf.findings[0].message


def test_nul_cuts_the_line():
    sf = tokenize(b"LODFile x.lod\0 more\nB 2\n")
    assert kv(sf) == [("LODFile", "x.lod", 1), ("B", "2", 2)]


def test_cr_only_file_is_one_line():
    sf = tokenize(b"A 1\rB 2\r")
    assert kv(sf) == [("A", "1\rB 2", 1)]
    assert codes(sf) == ["SCRIPT_CR_LINE_ENDS"]


def test_bom_becomes_part_of_the_first_key():
    sf = tokenize(b"\xef\xbb\xbfLODFile x.lod\n")
    assert sf.get("LODFile") is None
    assert "SCRIPT_BOM" in codes(sf)


def test_repeated_findings_are_summarised():
    sf = tokenize(b"".join(b"A \xe9\n" for _ in range(50)))
    hits = [f for f in sf.findings if f.code == "SCRIPT_NON_ASCII"]
    assert len(hits) == 11
    assert "40 more" in hits[-1].message


# --- sources and errors -----------------------------------------------------------------


def test_path_and_missing_file(tmp_path):
    p = tmp_path / "Ship.shp"
    p.write_bytes(b"A 1\nB \xe9\n")
    sf = tokenize(p)
    assert sf.path == str(p)
    assert all(f.file == str(p) for f in sf.findings)
    with pytest.raises(FormatError) as ei:
        tokenize(tmp_path / "Nope.shp", "shp")
    assert "Nope.shp" in str(ei.value)
    with pytest.raises(FormatError):
        tokenize(tmp_path, "shp")


def test_resource_source():
    class Res:
        display = "Homeworld.big:R1\\Ship.shp"

        def read_bytes(self):
            return b"A 1 ; c\n"

    sf = tokenize(Res())
    assert sf.path == "Homeworld.big:R1\\Ship.shp"
    assert sf.findings[0].file == "Homeworld.big:R1\\Ship.shp"


# --- C number parsing ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "s, v, used",
    [
        ("0.5", 0.5, 3),
        ("  .5x", 0.5, 4),
        ("1.", 1.0, 2),
        ("-2e3", -2000.0, 4),
        ("1e", 1.0, 1),
        ("+3.25E-1;", 0.325, 8),
        ("\t7", 7.0, 2),
        ("0,5", 0.0, 1),
        ("abc", None, 0),
        ("", None, 0),
        (".", None, 0),
        ("inf", None, 0),  # a 1999 runtime reads no number
        ("\xa00.5", None, 0),  # NBSP is not C whitespace
        ("1e999", float("inf"), 5),
    ],
)
def test_c_strtod(s, v, used):
    assert c_strtod(s) == (v, used)


def test_c_atof_atoi_strtol():
    assert c_atof("abc") == 0.0 and c_atof(" 2.5 ") == 2.5
    assert c_atoi("Open") == 0 and c_atoi("1\tGun") == 1 and c_atoi(" -3x") == -3
    assert c_strtol("  +12,") == (12, 5)
    assert c_strtol("+") == (None, 0)
    assert c_strtol("9" * 5000) == (2**31 - 1, 5000)  # no Python int-digits error
    assert c_strtol("-" + "9" * 20) == (-(2**31), 21)
    assert is_c_int("12") and is_c_int("-1") and not is_c_int("1.0") and not is_c_int("")
    assert script.to_float32(1e300) == float("inf")


# --- robustness -------------------------------------------------------------------------


@given(st.binary(max_size=2000))
def test_random_bytes_never_raise(data):
    sf = tokenize(data)
    for f in sf.findings:
        assert f.code in CODES and f.severity == CODES[f.code][0]
    for e in sf.entries:
        assert e.key and e.line >= 1
        assert "\n" not in e.key + e.value


FRAGMENTS = ["A", "key", " ", "\t", "=", ";", "//", "[", "]", "\r", "\n", "\r\n", "\0", "\xe9", "1", ","]


@given(st.lists(st.sampled_from(FRAGMENTS), max_size=60))
def test_structured_text_never_raises(parts):
    sf = tokenize("".join(parts).encode("latin-1"))
    for e in sf.entries:
        assert not any(c in e.key for c in " \t=;")
        assert e.value == e.value.strip(" \t\r\n\v\f")
