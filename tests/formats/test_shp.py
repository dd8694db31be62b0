"""The .shp keys madview uses, read as the game reads them."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview.errors import FormatError
from madview.findings import ERROR, INFO, SEVERITIES, WARNING
from madview.formats import script, shp
from madview.formats.shp import CODES, KINDS, read, scanf

BASE = "LODFile R1\\Ship.lod\nBindAnimations TRUE\n"
ALL_CODES = {**CODES, **script.CODES}


def rd(text: str | bytes):
    return read(text.encode("latin-1") if isinstance(text, str) else text)


def codes(s):
    return [f.code for f in s.findings]


def gun(value: str, extra: str = ""):
    return rd(BASE + f"MadGunAnims {value}\n" + extra)


# --- a clean ship ---------------------------------------------------------------------

CLEAN = (
    "; Ship stats\r\n"
    "[Stats]\r\n"
    "maxhealth 1200\r\n"
    "LODFile R1\\Ship.lod\r\n"
    "BindAnimations TRUE\r\n"
    "MadStartInfo 1 , Wings_Close , 1 , Wings_Close\r\n"
    "MadGunAnims 1, Gun_Open, 1, Gun_Close, 1, Gun_Open_Dmg, 0\r\n"
    "MadDockAnims 1, Wings_Open, 1, Wings_Close, 0, 0\r\n"
    "MadSpecialCaseAnims 2, Spec_A, Spec_B, 1, Spec_Close, 0, 0\r\n"
    "MadMothershipDockingAnims 1, Door_Open, 1, Door_Close\r\n"
    "madGunOpenDamagedHealthThreshold 0.25\r\n"
    "madWingOpenDamagedHealthThreshold 0.5\r\n"
)


def test_clean_ship():
    s = rd(CLEAN)
    assert s.findings == []
    assert s.lod_file == "R1\\Ship.lod"
    assert s.bind_animations
    assert s.start_info.placed and s.start_info.built
    assert s.start_info.placed_name == "Wings_Close" and s.start_info.built_name == "Wings_Close"
    assert s.start_info.line == 6
    assert set(s.anims) == set(KINDS)
    g = s.anims["gun"]
    assert (g.kind, g.key, g.line) == ("gun", "MadGunAnims", 7)
    assert g.open == ["Gun_Open"] and g.close == ["Gun_Close"]
    assert g.damaged_open == ["Gun_Open_Dmg"] and g.damaged_close == []
    assert g.counts == [1, 1, 1, 0]
    assert s.anims["special"].open == ["Spec_A", "Spec_B"]
    d = s.anims["door"]
    assert d.groups == [["Door_Open"], ["Door_Close"]]
    assert (
        d.open == ["Door_Open"]
        and d.close == ["Door_Close"]
        and d.damaged_open == []
        and d.damaged_close == []
    )
    assert s.gun_threshold == pytest.approx(0.25) and s.wing_threshold == pytest.approx(0.5)
    assert s.script.get("maxhealth").value == "1200"


def test_defaults_when_absent():
    s = rd("LODFile a.lod\n")
    assert s.anims == {} and s.start_info is None and not s.bind_animations
    assert s.gun_threshold == 0.0 and s.wing_threshold == 0.0
    assert s.findings == []


def test_four_groups_with_zero_counts():
    s = gun("1, Wings_Open, 1, Wings_Close, 0, 0")
    g = s.anims["gun"]
    assert g.groups == [["Wings_Open"], ["Wings_Close"], [], []]
    assert g.effective == g.groups
    assert s.findings == []


# --- every .shp code: a trigger and a clean variant --------------------------------------

GA = "MadGunAnims 1, a, 1, b, 0, 0\n"
CASES = {
    "SHP_NO_LODFILE": ("BindAnimations\n" + GA, BASE + GA),
    "SHP_GROUP_MISSING": (BASE + "MadGunAnims 1, a, 1, b\n", BASE + GA),
    "SHP_GROUP_COUNT": (
        BASE + "MadGunAnims 1, a, b, 1, c, 0, 0\n",
        BASE + "MadGunAnims 2, a, b, 1, c, 0, 0\n",
    ),
    "SHP_GROUP_SHORT": (
        BASE + "MadGunAnims 1, a, 1, b, 0, 2, c\n",
        BASE + "MadGunAnims 1, a, 1, b, 0, 1, c\n",
    ),
    "SHP_GROUP_EXTRA": (BASE + "MadGunAnims 1, a, 1, b, 0, 0, c\n", BASE + GA),
    "SHP_NAME_SPACE": (
        BASE + "MadGunAnims 1, Mech Open, 1, Mech_Close, 0, 0\n",
        BASE + "MadGunAnims 1, Mech_Open, 1, Mech_Close, 0, 0\n",
    ),
    "SHP_TAB_SEPARATOR": (
        BASE + "MadGunAnims 1,\tGun_Open, 1, Gun_Close, 0, 0\n",
        BASE + "MadGunAnims\t1, Gun_Open, 1, Gun_Close, 0, 0\t\n",  # tabs around the value are fine
    ),
    "SHP_DOCK_COUNT_SWAP": (
        BASE + "MadDockAnims 2, A, B, 1, C, 0, 0\n",
        BASE + "MadDockAnims 2, A, B, 2, C, D, 0, 0\n",
    ),
    "SHP_DOCK_SWAP_OVERRUN": (
        BASE + "MadDockAnims 1, A, 2, C, D, 0, 0\n",
        BASE + "MadDockAnims 1, A, 1, C, 0, 0\n",
    ),
    "SHP_NO_BIND": ("LODFile a.lod\n" + GA, BASE + GA),
    "SHP_BIND_VALUE": ("LODFile a.lod\nBindAnimations FALSE\n" + GA, BASE + GA),
    "SHP_BIND_UNUSED": (BASE, BASE + GA),
    "SHP_THRESHOLD_PARSE": (
        BASE + "madGunOpenDamagedHealthThreshold 0,5\n",
        BASE + "madGunOpenDamagedHealthThreshold 0.5\n" + GA,
    ),
    "SHP_THRESHOLD_RANGE": (
        BASE + GA + "madWingOpenDamagedHealthThreshold 1.5\n",
        BASE + GA + "madWingOpenDamagedHealthThreshold 1.0\n",
    ),
    "SHP_DAMAGED_UNUSED": (
        BASE + "MadGunAnims 1, a, 1, b, 1, c, 1, d\n",
        BASE + "MadGunAnims 1, a, 1, b, 1, c, 1, d\nmadGunOpenDamagedHealthThreshold 0.3\n",
    ),
    "SHP_STARTINFO_SCANF": (
        BASE + "MadStartInfo 1,Wings_Close,1,Wings_Close\n",
        BASE + "MadStartInfo 1 , Wings_Close , 1 , Wings_Close\n",
    ),
    "SHP_STARTINFO_LOST": (
        BASE + "MadStartInfo 0,x,1,Wings_Close\n",
        BASE + "MadStartInfo 0 , x , 1 , Wings_Close\n",
    ),
    "SHP_STARTINFO_FORMAT": (
        BASE + "MadStartInfo 0,x,0,y\n",
        BASE + "MadStartInfo 0 , x , 0 , y\n",
    ),
    "SHP_STARTINFO_FLAG": (
        BASE + "MadStartInfo 2 , a , 0 , b\n",
        BASE + "MadStartInfo 1 , a , 0 , b\n",
    ),
    "SHP_KEY_CASE": ("LODFile a.lod\nbindAnimations\n" + GA, BASE + GA),
    "SHP_UNKNOWN_KEY": (BASE + "MadGunAnim 1, a, 1, b, 0, 0\n", BASE + GA),
    "SHP_DUPLICATE_KEY": (BASE + "LODFile b.lod\n" + GA, BASE + GA),
    "SHP_TOO_MANY_TOKENS": (
        BASE + "MadGunAnims 65532" + ", x" * 65_532 + ", 1, b, 0, 0\n",  # 65,537 tokens
        BASE + "MadGunAnims 65531" + ", x" * 65_531 + ", 1, b, 0, 0\n",
    ),
}


def test_every_code_has_a_case():
    assert set(CASES) == set(CODES)
    for code, (sev, desc) in CODES.items():
        assert code.startswith("SHP_") and sev in SEVERITIES and desc


@pytest.mark.parametrize("code", sorted(CASES))
def test_code_triggered_and_clean(code):
    bad, clean = CASES[code]
    s = rd(bad)
    hits = [f for f in s.findings if f.code == code]
    assert hits, [str(f) for f in s.findings]
    for f in hits:
        assert f.severity == CODES[code][0]
        assert f.message
        assert f.line is not None or code == "SHP_NO_LODFILE"  # a missing key has no line
    c = rd(clean)
    assert code not in codes(c), [str(f) for f in c.findings]
    assert [f for f in c.findings if f.severity != INFO] == [], [str(f) for f in c.findings]


def test_severities():
    assert CODES["SHP_GROUP_MISSING"][0] == ERROR
    assert CODES["SHP_GROUP_COUNT"][0] == ERROR
    assert CODES["SHP_NO_LODFILE"][0] == ERROR
    assert CODES["SHP_TAB_SEPARATOR"][0] == WARNING
    assert CODES["SHP_DOCK_COUNT_SWAP"][0] == WARNING
    assert CODES["SHP_NO_BIND"][0] == WARNING
    assert CODES["SHP_THRESHOLD_RANGE"][0] == WARNING


def test_findings_name_the_file(tmp_path):
    p = tmp_path / "Ship.shp"
    p.write_bytes(b"MadGunAnims 1, a\n")
    s = read(p)
    assert s.path == str(p)
    assert s.findings and all(f.file == str(p) for f in s.findings)
    assert {"SHP_NO_LODFILE", "SHP_NO_BIND", "SHP_GROUP_MISSING"} <= set(codes(s))
    no_lod = next(f for f in s.findings if f.code == "SHP_NO_LODFILE")
    assert "'LODFile Ship.lod'" in no_lod.message


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FormatError) as ei:
        read(tmp_path / "Missing.shp")
    assert "Missing.shp" in str(ei.value)
    with pytest.raises(FormatError):
        read(tmp_path)


# --- tutorial-style mistakes (FORMATS.md) ---------------------------------------------------


def test_name_with_space():
    s = gun("1, Mech Open, 1, Mech_Close, 0, 0")
    g = s.anims["gun"]
    assert g.groups[0] == ["Mech"]  # what the game reads
    c = codes(s)
    assert "SHP_NAME_SPACE" in c and "SHP_GROUP_COUNT" in c
    ns = next(f for f in s.findings if f.code == "SHP_NAME_SPACE")
    assert "Mech Open" in ns.message and "Mech_Open" in ns.message
    assert ns.animation == "Mech Open"


def test_name_with_space_space_style_list():
    s = gun("1 , Mech Open , 1 , Mech Close , 0 , 0")
    spaced = [f for f in s.findings if f.code == "SHP_NAME_SPACE"]
    assert {f.animation for f in spaced} == {"Mech Open", "Mech Close"}
    assert "SHP_DAMAGED_UNUSED" not in codes(s)  # no noise from a list that does not line up


def test_missing_commas_are_tolerated():
    s = gun("1 Mech_Open, 1 Mech_Close 0 0")
    assert s.anims["gun"].groups == [["Mech_Open"], ["Mech_Close"], [], []]
    assert s.findings == []


def test_tab_stays_inside_a_token():
    s = gun("1,\tGun_Open,\t1,\tGun_Close,\t0,\t0")
    g = s.anims["gun"]
    # counts with a leading tab still read as numbers (atoi skips whitespace); names keep the tab
    assert g.groups == [["\tGun_Open"], ["\tGun_Close"], [], []]
    assert codes(s) == ["SHP_TAB_SEPARATOR"]


def test_tabs_as_only_separators():
    s = gun("1\tGun_Open\t1\tGun_Close\t0\t0")
    assert s.anims["gun"].groups == [[], [], [], []]
    c = codes(s)
    assert "SHP_TAB_SEPARATOR" in c and "SHP_GROUP_COUNT" in c and "SHP_GROUP_SHORT" in c
    tab = next(f for f in s.findings if f.code == "SHP_TAB_SEPARATOR")
    assert "would read correctly" in tab.message


def test_stray_comment_after_value():
    s = gun("1, Gun_Open, 1, Gun_Close, 0, 0 ; the guns")
    assert s.anims["gun"].groups == [["Gun_Open"], ["Gun_Close"], [], []]
    assert codes(s) == ["SCRIPT_TRAILING_COMMENT"]
    s = gun("1, Gun_Open, 1, ;Gun_Close, 0, 0")
    assert "SHP_GROUP_SHORT" in codes(s)


def test_mixed_case_names_kept_as_written():
    s = gun("1, gun_OPEN, 1, Gun_close, 0, 0")
    assert s.anims["gun"].open == ["gun_OPEN"] and s.anims["gun"].close == ["Gun_close"]
    assert s.findings == []


def test_mixed_case_keys_are_ignored():
    s = rd("lodfile a.lod\nBindAnimations\nmadgunanims 1, a, 1, b, 0, 0\n")
    assert s.lod_file is None and "gun" not in s.anims
    c = codes(s)
    assert c.count("SHP_KEY_CASE") == 2 and "SHP_NO_LODFILE" in c


def test_crlf_and_non_ascii_comments():
    text = b"; Schiff \xfc\xe9\r\nLODFile R1\\Ship.lod\r\nBindAnimations\r\nMadGunAnims 1, a, 1, b, 0, 0\r\n"
    s = rd(text)
    assert s.lod_file == "R1\\Ship.lod"
    assert s.anims["gun"].groups == [["a"], ["b"], [], []]
    assert codes(s) == ["SCRIPT_NON_ASCII"]
    assert s.findings[0].severity == INFO and s.findings[0].line == 1


def test_name_where_a_count_is_expected():
    s = gun("2, Gun_Open, 1, Gun_Close, 0, 0")
    g = s.anims["gun"]
    assert g.groups[0] == ["Gun_Open", "1"]
    f = next(f for f in s.findings if f.code == "SHP_GROUP_COUNT")
    assert "Gun_Close" in f.message and f.severity == ERROR


def test_negative_and_non_integer_counts():
    s = gun("-1, 1, a, 0, 0")
    assert s.anims["gun"].counts[0] == -1
    assert "negative" in next(f for f in s.findings if f.code == "SHP_GROUP_COUNT").message
    s = gun("1.0, a, 1, b, 0, 0")
    assert "SHP_GROUP_COUNT" in codes(s)


def test_missing_group_padded():
    s = rd(BASE + "MadMothershipDockingAnims 1, Door_Open\n")
    d = s.anims["door"]
    assert d.groups == [["Door_Open"], []] and d.counts == [1, None]
    assert "SHP_GROUP_MISSING" in codes(s)
    s = rd(BASE + "MadGunAnims\n")
    assert s.anims["gun"].groups == [[], [], [], []]
    assert "SHP_GROUP_MISSING" in codes(s)


def test_huge_count():
    s = gun("99999999999999999999999, a")
    assert "SHP_GROUP_SHORT" in codes(s)


# --- Dock count swap --------------------------------------------------------------------------


def test_dock_equal_counts_no_swap_effect():
    s = rd(BASE + "MadDockAnims 2, Open_A, Open_B, 2, Close_A, Close_B, 1, Dmg_Open, 1, Dmg_Close\n")
    d = s.anims["dock"]
    assert d.groups == d.effective
    assert d.open == ["Open_A", "Open_B"] and d.close == ["Close_A", "Close_B"]
    assert d.damaged_open == ["Dmg_Open"] and d.damaged_close == ["Dmg_Close"]
    assert "SHP_DOCK_COUNT_SWAP" not in codes(s)


def test_dock_unequal_counts():
    s = rd(BASE + "MadDockAnims 2, Open_A, Open_B, 1, Close_A, 0, 0\n")
    d = s.anims["dock"]
    assert d.groups == [["Open_A", "Open_B"], ["Close_A"], [], []]
    # the game uses count(close)=1 open names and count(open)=2 close names (reading past the list)
    assert d.open == ["Open_A"]
    assert d.close == ["Close_A"]
    c = codes(s)
    assert "SHP_DOCK_COUNT_SWAP" in c
    over = [f for f in s.findings if f.code == "SHP_DOCK_SWAP_OVERRUN"]
    assert len(over) == 1 and "wings-close" in over[0].message and over[0].severity == ERROR


def test_dock_swap_open_overrun():
    s = rd(BASE + "MadDockAnims 0, 1, Close_A, 0, 0\n")
    d = s.anims["dock"]
    assert d.open == [] and d.close == []
    over = [f for f in s.findings if f.code == "SHP_DOCK_SWAP_OVERRUN"]
    assert len(over) == 1 and "wings-open" in over[0].message


def test_swap_only_for_dock():
    s = gun("2, A, B, 1, C, 0, 0")
    g = s.anims["gun"]
    assert g.effective == g.groups and g.open == ["A", "B"]
    assert "SHP_DOCK_COUNT_SWAP" not in codes(s)


# --- MadStartInfo scanf ---------------------------------------------------------------------


def start(value):
    s = rd(BASE + f"MadStartInfo {value}\n")
    return s.start_info, codes(s)


def test_scanf_emulation():
    assert scanf("1 , Wings_Close , 1 , Wings_Close") == [1, "Wings_Close", 1, "Wings_Close"]
    assert scanf("1,Wings_Close,1,Wings_Close") == [1, "Wings_Close,1,Wings_Close"]
    assert scanf("1 ,Wings_Close, 1, x") == [1, "Wings_Close,"]
    assert scanf("  1\t,\tA\t,\t0\t,\tB") == [1, "A", 0, "B"]
    assert scanf("x") == [] and scanf("") == [] and scanf("1") == [1]
    assert scanf("1 Wings_Close") == [1]
    assert scanf("-1,a , +2 ,b") == [-1, "a", 2, "b"]


def test_startinfo_spaced():
    si, c = start("1 , Wings_Close , 1 , Wings_Close")
    assert (si.placed, si.placed_name, si.built, si.built_name) == (True, "Wings_Close", True, "Wings_Close")
    assert si.fields_read == 4 and c == []


def test_startinfo_no_spaces():
    si, c = start("1,Wings_Close,1,Wings_Close")
    assert si.placed and si.placed_name == "Wings_Close,1,Wings_Close"
    assert not si.built and si.built_name is None and si.built_flag == 0
    assert c == ["SHP_STARTINFO_SCANF"]


def test_startinfo_placed_off():
    si, c = start("0 , x , 1 , Wings_Close")
    assert not si.placed and si.placed_name == "x"
    assert si.built and si.built_name == "Wings_Close"
    assert c == []


def test_startinfo_flag_without_name():
    si, c = start("1 Wings_Close")
    assert si.placed and si.placed_name is None
    assert c == ["SHP_STARTINFO_SCANF"]


def test_startinfo_partial():
    si, c = start("1 , Wings_Close")
    assert si.placed and si.placed_name == "Wings_Close" and not si.built
    assert c == ["SHP_STARTINFO_FORMAT"]
    si, c = start("1 , A , 0 , B , extra")
    assert c == ["SHP_STARTINFO_FORMAT"]
    si, c = start("garbage")
    assert not si.placed and not si.built and si.fields_read == 0
    assert c == ["SHP_STARTINFO_LOST"]


def test_startinfo_message_says_what_to_write():
    s = rd(BASE + "MadStartInfo 1,Wings_Close,1,Wings_Close\n")
    msg = s.findings[0].message
    assert "'1 , Wings_Close , 1 , Wings_Close'" in msg


# --- thresholds -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value, expect, code",
    [
        ("0.5", 0.5, None),
        ("  .25  ", 0.25, None),
        ("1", 1.0, None),
        ("0", 0.0, None),
        ("0.5f", 0.5, "SHP_THRESHOLD_PARSE"),
        ("half", 0.0, "SHP_THRESHOLD_PARSE"),
        ("50", 50.0, "SHP_THRESHOLD_RANGE"),
        ("-0.1", -0.1, "SHP_THRESHOLD_RANGE"),
        ("1e999", float("inf"), "SHP_THRESHOLD_RANGE"),
    ],
)
def test_thresholds(value, expect, code):
    s = rd(BASE + GA + f"madGunOpenDamagedHealthThreshold {value}\n")
    assert s.gun_threshold == pytest.approx(expect, rel=1e-6)
    c = [x for x in codes(s) if x.startswith("SHP_THRESHOLD")]
    assert c == ([code] if code else [])


def test_threshold_is_float32():
    s = rd(BASE + "madWingOpenDamagedHealthThreshold 0.1\n")
    import numpy as np

    assert s.wing_threshold == float(np.float32(0.1))


# --- robustness -------------------------------------------------------------------------------


def _check_invariants(s):
    for f in s.findings:
        assert f.code in ALL_CODES and f.severity == ALL_CODES[f.code][0] and f.message
    for kind, g in s.anims.items():
        n = shp.GROUP_COUNTS[kind]
        assert len(g.groups) == n and len(g.effective) == n and len(g.counts) == n
        for a, b in zip(g.groups, g.effective):
            assert all(isinstance(x, str) and x for x in a + b)


@given(st.binary(max_size=2000))
def test_random_bytes_never_raise(data):
    _check_invariants(read(data))


KEYS = [
    "LODFile ",
    "BindAnimations",
    "MadStartInfo ",
    "MadGunAnims ",
    "MadDockAnims ",
    "MadSpecialCaseAnims ",
    "MadMothershipDockingAnims ",
    "madGunOpenDamagedHealthThreshold ",
    "madWingOpenDamagedHealthThreshold ",
]
BITS = [
    "1",
    "0",
    "2",
    "-1",
    "99999999999999",
    ",",
    " , ",
    " ",
    "\t",
    "a",
    "Mech Open",
    ";",
    "\r",
    "\xe9",
    ".5",
    "e9",
]


@given(st.lists(st.tuples(st.sampled_from(KEYS), st.lists(st.sampled_from(BITS), max_size=12)), max_size=8))
def test_structured_shp_never_raises(lines):
    text = "".join(k + "".join(v) + "\n" for k, v in lines)
    _check_invariants(rd(text))


# the hint for an unknown key checks difflib's bounds itself before it imports difflib: the
# same answer as difflib for typos of every known key, for a real ship's stat keys and for noise
_KEYS_LOWER = {k.lower(): k for k in shp.KNOWN_KEYS}


def _typos(word: str):
    for i in range(len(word)):
        yield word[:i] + word[i + 1 :]  # a letter dropped
        yield word[:i] + "x" + word[i + 1 :]  # one replaced
        if i + 1 < len(word):
            yield word[:i] + word[i + 1] + word[i] + word[i + 2 :]  # two swapped


def test_close_key_hint_is_difflibs():
    import difflib

    words = [t for k in _KEYS_LOWER for t in _typos(k)] + list(_KEYS_LOWER)
    words += ["maxhealth", "maxvelocity", "buildcost", "", "m", "mad", "lodfile2", "madanims"]
    found = 0
    for w in words:
        want = difflib.get_close_matches(w, list(_KEYS_LOWER), n=1, cutoff=0.85)
        assert shp._close_keys(w, _KEYS_LOWER) == want, w
        found += bool(want)
    assert found > len(words) // 2  # most typos are in reach: the bounds do not throw them out


@given(st.text(alphabet="abcdefghilmnoprstuwxyADGLMOSTW_0123", max_size=40))
def test_close_key_hint_is_difflibs_for_any_word(word):
    import difflib

    want = difflib.get_close_matches(word.lower(), list(_KEYS_LOWER), n=1, cutoff=0.85)
    assert shp._close_keys(word.lower(), _KEYS_LOWER) == want


def test_stat_keys_do_not_import_difflib():
    import subprocess
    import sys

    code = (
        "import sys; from madview.formats import shp\n"
        "s = shp.read(b'[Ship]\\nmaxhealth 350\\nbuildCost 70\\nLODFile a.lod\\n')\n"
        "assert not [f for f in s.findings if f.code == 'SHP_UNKNOWN_KEY'], s.findings\n"
        "print('difflib' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
