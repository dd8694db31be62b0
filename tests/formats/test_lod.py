"""The .lod text script: levels of detail and team-colour scalars."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview.errors import FormatError
from madview.findings import ERROR, SEVERITIES
from madview.formats import lod, script
from madview.formats.lod import CODES, LEVEL_TYPES, level_type, read

ALL_CODES = {**CODES, **script.CODES}

CLEAN = (
    "; Ship LODs\r\n"
    "type0 Mesh\r\n"
    "pMeshFile0 R1\\Ship\\Rl0\\LOD0\\Ship.geo\r\n"
    "mOn0 0.0\r\n"
    "mOff0 1000\r\n"
    "bOn0 0\r\n"
    "bOff0 900.5\r\n"
    "type1 Mesh\r\n"
    "pMeshFile1 R1\\Ship\\Rl0\\LOD1\\Ship.geo\r\n"
    "type2 SubPixel\r\n"
    "type3 NULL\r\n"
    "pointColor 200, 180, 90\r\n"
    "baseScalar 0.5\r\n"
    "stripeScalar 1.25\r\n"
)


def rd(text):
    return read(text.encode("latin-1") if isinstance(text, str) else text)


def codes(x):
    return [f.code for f in x.findings]


def test_clean_lod():
    f = rd(CLEAN)
    assert f.findings == []
    assert [(lv.index, lv.type, lv.mesh_file) for lv in f.levels] == [
        (0, "Mesh", "R1\\Ship\\Rl0\\LOD0\\Ship.geo"),
        (1, "Mesh", "R1\\Ship\\Rl0\\LOD1\\Ship.geo"),
        (2, "SubPixel", None),
        (3, "NULL", None),
    ]
    l0 = f.levels[0]
    assert (l0.m_on, l0.m_off, l0.b_on, l0.b_off) == (0.0, 1000.0, 0.0, 900.5)
    assert f.levels[1].m_on is None and f.levels[1].line == 8
    assert f.point_color == "200, 180, 90"
    assert f.base_scalar == 0.5 and f.stripe_scalar == 1.25


def test_scalar_defaults_are_one():
    f = rd("type0 Mesh\npMeshFile0 a.geo\n")
    assert f.base_scalar == 1.0 and f.stripe_scalar == 1.0 and f.point_color is None
    assert f.findings == []


@pytest.mark.parametrize(
    "value, expect",
    [
        ("Mesh", "Mesh"),
        ("mesh", "Mesh"),
        ("  MESH ", "Mesh"),
        ("LOD_Mesh_type", "Mesh"),
        ("TinySprite", "TinySprite"),
        ("tinysprite", "TinySprite"),
        ("SUBPIXEL", "SubPixel"),
        ("Function", "Function"),
        ("null", "NULL"),
        ("Nothing", None),
        ("", None),
    ],
)
def test_level_type(value, expect):
    assert level_type(value) == expect


def test_all_types_read():
    text = "type0 Mesh\npMeshFile0 a.geo\n" + "".join(
        f"type{i} {t}\n" for i, t in enumerate(LEVEL_TYPES[1:], 1)
    )
    f = rd(text)
    assert [lv.type for lv in f.levels] == list(LEVEL_TYPES)
    assert f.findings == []


def test_float32_numbers():
    f = rd("type0 Mesh\npMeshFile0 a.geo\nmOn0 0.1\n")
    assert f.levels[0].m_on == float(np.float32(0.1))


def test_mesh_file_only_for_mesh_levels():
    f = rd("type0 Mesh\npMeshFile0 a.geo\ntype1 SubPixel\npMeshFile1 b.geo\n")
    assert f.levels[1].mesh_file is None


# --- every code --------------------------------------------------------------------------

OK0 = "type0 Mesh\npMeshFile0 a.geo\n"
CASES = {
    "LOD_NO_LEVELS": ("baseScalar 1\n", OK0),
    "LOD_LEVEL_GAP": (OK0 + "type2 Mesh\npMeshFile2 c.geo\n", OK0 + "type1 Mesh\npMeshFile1 c.geo\n"),
    "LOD_TYPE_UNKNOWN": (OK0 + "type1 Sprite\n", OK0 + "type1 TinySprite\n"),
    "LOD_NO_MESHFILE": (OK0 + "type1 Mesh\n", OK0 + "type1 Mesh\npMeshFile1 b.geo\n"),
    "LOD_LEVEL0_NOT_MESH": ("type0 SubPixel\n", OK0 + "type1 SubPixel\n"),
    "LOD_EXTRA_LEVEL": (
        OK0 + "".join(f"type{i} NULL\n" for i in range(1, 7)),
        OK0 + "".join(f"type{i} NULL\n" for i in range(1, 6)),
    ),
    "LOD_NUMBER": (OK0 + "mOn0 1,000\n", OK0 + "mOn0 1000\n"),
    "LOD_SCALAR_RANGE": (OK0 + "stripeScalar -0.5\n", OK0 + "stripeScalar 0\n"),
    "LOD_KEY_CASE": (OK0 + "BaseScalar 2\nPMeshFile0 x\n", OK0 + "baseScalar 2\n"),
    "LOD_DUPLICATE_KEY": (OK0 + "pMeshFile0 b.geo\n", OK0),
}


def test_every_code_has_a_case():
    assert set(CASES) == set(CODES)
    for code, (sev, desc) in CODES.items():
        assert code.startswith("LOD_") and sev in SEVERITIES and desc


@pytest.mark.parametrize("code", sorted(CASES))
def test_code_triggered_and_clean(code):
    bad, clean = CASES[code]
    f = rd(bad)
    hits = [x for x in f.findings if x.code == code]
    assert hits, [str(x) for x in f.findings]
    for x in hits:
        assert x.severity == CODES[code][0] and x.message
    c = rd(clean)
    assert c.findings == [], [str(x) for x in c.findings]


def test_list_ends_at_first_invalid_level():
    f = rd(OK0 + "type1 Mesh\ntype2 Mesh\npMeshFile2 c.geo\n")
    assert len(f.levels) == 1
    msg = next(x for x in f.findings if x.code == "LOD_NO_MESHFILE").message
    assert "pMeshFile1" in msg and "2" in msg
    f = rd(OK0 + "type1 Mesh\npMeshFile1   \n")
    assert len(f.levels) == 1 and "LOD_NO_MESHFILE" in codes(f)


def test_no_levels_is_an_error():
    f = rd("")
    assert f.levels == [] and codes(f) == ["LOD_NO_LEVELS"]
    assert f.findings[0].severity == ERROR
    f = rd("type0 Mesh\n")
    assert set(codes(f)) == {"LOD_NO_MESHFILE", "LOD_NO_LEVELS"}


def test_numbers_like_atof():
    f = rd(OK0 + "mOn0 abc\nmOff0 12.5km\nbaseScalar .5\n")
    assert f.levels[0].m_on == 0.0 and f.levels[0].m_off == 12.5 and f.base_scalar == 0.5
    assert codes(f) == ["LOD_NUMBER", "LOD_NUMBER"]


def test_comments_crlf_and_non_ascii():
    f = rd(b"; D\xe9fenseur\r\ntype0 Mesh ; main\r\npMeshFile0 a.geo\r\n")
    assert f.levels[0].mesh_file == "a.geo"
    assert sorted(codes(f)) == ["SCRIPT_NON_ASCII", "SCRIPT_TRAILING_COMMENT"]


def test_path_missing_and_directory(tmp_path):
    p = tmp_path / "Ship.lod"
    p.write_bytes(b"type0 Blah\n")
    f = read(p)
    assert f.path == str(p) and all(x.file == str(p) for x in f.findings)
    assert f.script is not None and f.script.get("type0").value == "Blah"
    with pytest.raises(FormatError) as ei:
        read(tmp_path / "Gone.lod")
    assert "Gone.lod" in str(ei.value)
    with pytest.raises(FormatError):
        read(tmp_path)


# --- robustness ---------------------------------------------------------------------------


def _check(f):
    for x in f.findings:
        assert x.code in ALL_CODES and x.severity == ALL_CODES[x.code][0]
    assert [lv.index for lv in f.levels] == list(range(len(f.levels)))
    assert len(f.levels) <= lod.MAX_LEVELS
    for lv in f.levels:
        assert lv.type in LEVEL_TYPES
        assert (lv.mesh_file is not None) == (lv.type == "Mesh")


@given(st.binary(max_size=2000))
def test_random_bytes_never_raise(data):
    _check(read(data))


KEYS = ["type", "pMeshFile", "mOn", "mOff", "bOn", "bOff", "TYPE", "baseScalar", "stripeScalar", "pointColor"]
VALS = ["Mesh", "NULL", "subpixel", "x", "a.geo", "1.5", "-1", "1e999", "", ";c", "\xe9"]


@given(
    st.lists(
        st.tuples(
            st.sampled_from(KEYS),
            st.sampled_from(["", "0", "1", "2", "5", "6", "01", "99"]),
            st.sampled_from(VALS),
        ),
        max_size=20,
    )
)
def test_structured_lod_never_raises(lines):
    _check(rd("".join(f"{k}{i} {v}\n" for k, i, v in lines)))
