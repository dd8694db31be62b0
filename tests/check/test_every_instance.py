"""Issue 28 items 2 and 13: check keeps every instance (its own line, offset and message), names
every missing name with a did-you-mean from the .mad, folds for the text only; .mad findings
carry a byte offset into SARIF; madview.toml may raise a severity; --fail-on warning."""

from __future__ import annotations

import json
from pathlib import Path

import junitparser
import pytest

from madview.findings import ERROR, INFO, WARNING, Finding
from madview.formats import mad as mad_fmt
from madview.qa import report
from tests import support
from tests.check.shipfactory import ShipFactory


def run(*args, capsys):
    return support.run_inprocess(capsys, "check", *map(str, args))


@pytest.fixture()
def names_ship(tmp_path) -> Path:
    """The issue's .shp: MadDockAnims names Wings_Opn (line 6), MadGunAnims names Mech twice
    (line 7; the .mad has Mech_OPEN), MadStartInfo names Mech _OPEN (a space broke it)."""
    fac = ShipFactory()
    fac.clips = [("Wings_Close", 0, 15), ("Wings_Open", 16, 31), ("Mech_OPEN", 32, 47)]
    fac.keys = {k: v + [(f + 32, val) for f, val in v[-2:]] for k, v in fac.keys.items()}
    fac.set_shp("MadDockAnims", "1, Wings_Opn, 1, Wings_Close, 0, 0")
    fac.set_shp("MadGunAnims", "1, Mech, 1, Mech, 0, 0")
    fac.set_shp("MadStartInfo", "1 , Mech_OPEN , 1 , Mech _OPEN")
    return fac.write(tmp_path)


def _missing(found):
    return [f for f in found if f["code"] in ("SHP_ANIM_MISSING", "SHP_STARTINFO_ANIM_MISSING")]


def test_json_carries_every_missing_name_at_its_own_line(names_ship, capsys):
    rc, out, _ = run(names_ship, "--json", capsys=capsys)
    assert rc == 1
    found = _missing(json.loads(out))
    got = sorted((f["code"], f["line"], f["animation"]) for f in found)
    assert got == [
        ("SHP_ANIM_MISSING", 6, "Wings_Opn"),
        ("SHP_ANIM_MISSING", 7, "Mech"),
        ("SHP_ANIM_MISSING", 7, "Mech"),
        ("SHP_STARTINFO_ANIM_MISSING", 8, "Mech"),
    ]
    by_name = {f["animation"]: f["message"] for f in found if f["code"] == "SHP_ANIM_MISSING"}
    assert "'Wings_Opn'" in by_name["Wings_Opn"] and "did you mean 'Wings_Open'?" in by_name["Wings_Opn"]
    gun = [f["message"] for f in found if f["animation"] == "Mech" and f["code"] == "SHP_ANIM_MISSING"]
    assert "group 1" in gun[0] and "group 2" in gun[1] and all("'Mech_OPEN'" in m for m in gun)
    assert all("count" not in f and "lines" not in f for f in found)  # no merged findings any more
    # MadStartInfo: the .mad name the space broke, and a fix that writes it (not '... , 1 , Mech')
    (si,) = [f["message"] for f in found if f["code"] == "SHP_STARTINFO_ANIM_MISSING"]
    assert "did you mean 'Mech_OPEN'?" in si and "a space after 'Mech' broke it" in si
    assert "write 'MadStartInfo 1 , Mech_OPEN , 1 , Mech_OPEN'" in si
    fmt = [f for f in json.loads(out) if f["code"] == "SHP_STARTINFO_FORMAT"]
    assert fmt and not any(", 1 , Mech'" in f["message"] for f in fmt)  # the parser no longer proposes it


def test_sarif_has_a_result_per_instance(names_ship, capsys, monkeypatch):
    monkeypatch.chdir(names_ship.parents[1])
    rc, out, _ = run(names_ship, "--format", "sarif", capsys=capsys)
    res = [r for r in json.loads(out)["runs"][0]["results"] if r["ruleId"] == "SHP_ANIM_MISSING"]
    lines = sorted(r["locations"][0]["physicalLocation"]["region"]["startLine"] for r in res)
    assert lines == [6, 7, 7]
    assert any("Wings_Opn" in r["message"]["text"] for r in res)
    assert all("count" not in r.get("properties", {}) for r in res)


def test_junit_lists_every_instance(names_ship, capsys, tmp_path):
    rc, out, _ = run(names_ship, "--format", "junit", capsys=capsys)
    xml = junitparser.JUnitXml.fromstring(out)
    (case,) = list(next(iter(xml)))
    text = case.result[0].text
    assert text.count("SHP_ANIM_MISSING") == 3 and "Wings_Opn" in text and text.count("'Mech'") >= 3


def test_text_shows_each_name_and_the_first_is_at_the_line_shown(names_ship, capsys):
    rc, out, _ = run(names_ship, capsys=capsys)
    lines = [ln for ln in out.splitlines() if "SHP_ANIM_MISSING" in ln]
    assert len(lines) == 3
    assert lines[0].split(": ")[0].endswith("Moth.shp:6") and "'Wings_Opn'" in lines[0]
    assert all("Moth.shp:7" in ln and "'Mech'" in ln for ln in lines[1:])


def test_text_folds_many_instances_for_display_only():
    fs = [
        Finding("MAD_PADDING", WARNING, f"track {n}", file="a.mad", offset=0x100 + 48 * n)
        for n in (9, 2, 5, 1, 7, 3, 8)
    ]
    fs += [Finding("SCRIPT_TRAILING_COMMENT", INFO, f"c{n}", file="a.shp", line=n) for n in (4, 2, 9)]
    fs.append(Finding("SHP_NO_BIND", ERROR, "e", file="a.shp", line=1))
    lines = report.fold(fs)
    pad = [ln for ln in lines if "MAD_PADDING" in ln]
    # five by offset, the first the lowest, then one line for the other two with where they are
    assert [ln.split(": ")[-1] for ln in pad[:5]] == ["track 1", "track 2", "track 3", "track 5", "track 7"]
    assert pad[0].startswith(f"a.mad:{0x100 + 48:#x}:")
    assert "2 more in this file at 0x280, 0x2b0" in pad[5] and len(pad) == 6
    # info: the first by line, then a count
    com = [ln for ln in lines if "SCRIPT_TRAILING_COMMENT" in ln]
    assert (
        com[0].startswith("a.shp:2:")
        and com[0].endswith("c2")
        and "2 more in this file at line 4, line 9" in com[1]
    )
    assert any("SHP_NO_BIND" in ln for ln in lines)


def test_sarif_locates_mad_rule_findings_at_their_record(tmp_path, capsys, monkeypatch):
    """MAD_TRACK_UNUSED (track 0) and MAD_TCB_RANGE (track 1) are findings of check's .mad rules:
    each has the byte offset of its track record (objPath + 48 x index)."""
    fac = ShipFactory()
    fac.bits["Body"] = 0
    m = fac.build_mad()
    m.tracks[1].tcb[3, 0] = 2.0
    fac.mad = m
    fac.bits.clear()
    shp = fac.write(tmp_path)
    mad = mad_fmt.read(tmp_path / "R1" / "Moth.mad")
    assert mad.track_table == 40 + 16 * len(mad.animations)
    monkeypatch.chdir(tmp_path)
    rc, out, _ = run(shp, "--format", "sarif", capsys=capsys)
    res = {r["ruleId"]: r for r in json.loads(out)["runs"][0]["results"]}
    for code, track in (("MAD_TRACK_UNUSED", 0), ("MAD_TCB_RANGE", 1)):
        region = res[code]["locations"][0]["physicalLocation"]["region"]
        assert region["byteOffset"] == mad.track_table + 48 * track, code
    rc, out, _ = run(shp, "--json", capsys=capsys)
    assert {f["code"]: f["offset"] for f in json.loads(out)}["MAD_TRACK_UNUSED"] == mad.track_table


def test_config_may_raise_a_severity_and_fail_on_warning(tmp_path, capsys):
    fac = ShipFactory()
    fac.set_shp("MadDockAnims", "1, Wings_Open, 1, Wings_Close, 0, 0")
    fac.set_shp("BindAnimations", None)  # SHP_NO_BIND: a warning
    shp = fac.write(tmp_path)
    rc, out, _ = run(shp, "--json", capsys=capsys)
    assert rc == 0 and {f["code"]: f["severity"] for f in json.loads(out)}.get("SHP_NO_BIND") == WARNING
    rc, _, _ = run(shp, "--fail-on", "warning", capsys=capsys)
    assert rc == 1
    rc, _, _ = run(shp, "--fail-on", "error", capsys=capsys)
    assert rc == 0
    (tmp_path / "madview.toml").write_text('[check.severity]\nSHP_NO_BIND = "error"\n', encoding="utf-8")
    rc, out, _ = run(shp, "--json", capsys=capsys)
    assert rc == 1 and {f["code"]: f["severity"] for f in json.loads(out)}["SHP_NO_BIND"] == ERROR
    (tmp_path / "madview.toml").write_text('[check.severity]\nSHP_NO_BIND = "fatal"\n', encoding="utf-8")
    rc, _, err = run(shp, capsys=capsys)
    assert rc == 2 and "severity.SHP_NO_BIND" in err
