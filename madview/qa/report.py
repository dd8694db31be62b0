"""``madview check`` output: text, JSON, SARIF 2.1.0 and JUnit XML.

- **text**: each finding on a line (``file:line: severity CODE: message``; a code met more often
  in one file than :data:`FOLD_AFTER` allows for its severity (20 errors, 5 warnings, 1 info) shows
  those, then a line counting the rest), a
  summary line per ship (and per archive named), one per pack (each command-line PATH), and the
  totals.
- **json**: one list of findings (every field of :class:`madview.findings.Finding`).
- **sarif**: SARIF 2.1.0, one run; a rule per code reported (id, help text, default level);
  results with ``ruleId``, ``level`` (error / warning / note), ``message`` and a location:
  the file (relative to the working folder when below it) with ``startLine`` for text files or
  ``byteOffset`` for binary ones; a file inside a ``.big`` is located at the archive, the member
  named as a logical location. ``jump_*``, ``animation`` and ``objects`` go in ``properties``.
  Every finding is a result of its own.
- **junit**: JUnit XML, a ``<testsuite>`` per pack and a ``<testcase>`` per ship (and per archive
  named); a ship with an error fails (``<failure>``; a madview bug, ``CHECK_INTERNAL``, is an
  ``<error>``); its warnings and info are in ``<system-out>``.
"""

from __future__ import annotations

import json
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import quote

from madview import __version__
from madview.findings import ERROR, INFO, RANK, REGISTRY, WARNING, Finding

FORMATS = ("text", "json", "sarif", "junit")
SARIF_SCHEMA = "https://docs.oasis-open.org/sarif/sarif/v2.1.0/errata01/os/schemas/sarif-schema-2.1.0.json"
DOCS = "docs/check-codes.md"  # in the madview source tree
_LEVEL = {ERROR: "error", WARNING: "warning", INFO: "note"}


def counts(findings: list[Finding]) -> tuple[int, int, int]:
    return (
        sum(f.severity == ERROR for f in findings),
        sum(f.severity == WARNING for f in findings),
        sum(f.severity == INFO for f in findings),
    )


def summary(findings: list[Finding]) -> str:
    e, w, i = counts(findings)
    return f"{e} error(s), {w} warning(s), {i} info"


def shown(findings: list[Finding], min_severity: str) -> list[Finding]:
    return [f for f in findings if RANK[f.severity] >= RANK[min_severity]]


def _vis(c, min_severity: str | None) -> list[Finding]:
    """What is shown of one ship: ``min_severity``, else the ship's own (``c.min_severity``)."""
    return shown(c.findings, min_severity or getattr(c, "min_severity", INFO))


# --------------------------------------------------------------------------- text


#: text shows this many findings of one code in one file (by severity), then one line for the rest
FOLD_AFTER = {ERROR: 20, WARNING: 5, INFO: 1}


def _where(f: Finding) -> tuple:
    return (f.line if f.line is not None else -1, f.offset if f.offset is not None else -1)


def _at(f: Finding) -> str | None:
    return f"line {f.line}" if f.line is not None else (f"{f.offset:#x}" if f.offset is not None else None)


def fold(findings: list[Finding], after: dict[str, int] = FOLD_AFTER) -> list[str]:
    """The text lines of one ship's findings, each on its line; a code met more often in one file
    than ``after`` allows for its severity shows its first ones by line (or offset), then one
    line that says how many more and where. Display only: JSON, SARIF and JUnit carry every one."""
    groups: dict[tuple, list[Finding]] = {}
    for f in findings:
        groups.setdefault((f.code, f.file, f.severity), []).append(f)
    lines: list[str] = []
    for (code, file, sev), fs in groups.items():
        fs = sorted(fs, key=_where)  # stable: findings at one line keep their order
        keep = max(1, after.get(sev, 1))
        lines += [str(f) for f in fs[:keep]]
        rest = fs[keep:]
        if rest:
            at = list(dict.fromkeys(a for a in map(_at, rest) if a is not None))
            where = f" at {', '.join(at[:10])}{' ...' if len(at) > 10 else ''}" if at else ""
            lines.append(
                f"{file or ''}: {sev} {code}: {len(rest)} more in this file{where} (--format json lists every one)"
            )
    return lines


def text(results, min_severity: str | None = None) -> str:
    lines: list[str] = []
    packs: dict[str, list] = {}
    for c in results:
        packs.setdefault(c.pack, []).append(c)
    for pack, items in packs.items():
        for c in items:
            lines += fold(_vis(c, min_severity))
            lines.append(f"{c.kind} {c.name}: {summary(c.findings)}")
        ships = sum(c.kind == "ship" for c in items)
        every = [f for c in items for f in c.findings]
        clean = sum(c.kind == "ship" and not any(f.severity != INFO for f in c.findings) for c in items)
        lines.append(f"pack {pack}: {ships} ship(s), {clean} without errors or warnings; {summary(every)}")
    every = [f for c in results for f in c.findings]
    lines.append(summary(every))
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- json


def to_json(results, min_severity: str | None = None) -> str:
    return json.dumps([f.to_dict() for c in results for f in _vis(c, min_severity)], indent=1) + "\n"


# --------------------------------------------------------------------------- sarif


def _uri(path: str) -> tuple[str, str | None, str | None]:
    """(artifact URI, uriBaseId or None, member inside an archive or None) for a shown path."""
    member = None
    p = path
    low = p.lower()
    if ".big:" in low and not os.path.exists(p):
        k = low.index(".big:") + 4
        p, member = p[:k], p[k + 1 :]
    ap = Path(p).absolute()
    try:
        rel = ap.relative_to(Path.cwd())
        return quote(rel.as_posix()), "%SRCROOT%", member
    except ValueError:
        return ap.as_uri(), None, member


def _archive_of(name: str) -> str | None:
    """The archive path of a ship named ``ARCHIVE.big:PATH`` (None for a loose ship)."""
    low = name.lower()
    if ".big:" in low and not os.path.exists(name):
        return name[: low.index(".big:") + 4]
    return None


def _location(f: Finding, archive: str | None = None) -> list[dict]:
    if not f.file:
        return []
    file = f.file
    if archive is not None:  # members are shown as NAME.big:PATH; locate them at the archive itself
        low, arc_name = file.lower(), Path(archive).name.lower()
        if low.startswith(arc_name + ":"):
            file = archive + file[len(arc_name) :]
        elif low == arc_name:
            file = archive
    uri, base, member = _uri(file)
    art: dict = {"uri": uri}
    if base:
        art["uriBaseId"] = base
    phys: dict = {"artifactLocation": art}
    if f.line is not None and f.line >= 1:
        phys["region"] = {"startLine": int(f.line)}
    elif f.offset is not None and f.offset >= 0 and member is None:
        phys["region"] = {"byteOffset": int(f.offset), "byteLength": 1}
    loc: dict = {"physicalLocation": phys}
    if member is not None:
        where = member + (f", line {f.line}" if f.line is not None else "")
        where += f", byte offset {f.offset}" if f.offset is not None and f.line is None else ""
        loc["logicalLocations"] = [{"fullyQualifiedName": where, "kind": "member"}]
        loc["message"] = {"text": f"{member} inside the archive"}
    return [loc]


def _rule(code: str) -> dict:
    v = REGISTRY.get(code)
    if v is None:
        return {"id": code, "name": code, "shortDescription": {"text": code}}
    return {
        "id": code,
        "name": code,
        "shortDescription": {"text": v.text},
        "fullDescription": {"text": v.text},
        "help": {
            "text": v.fix,
            "markdown": f"**{code}** ({' / '.join(v.severities)}): {v.text}\n\n{v.fix}\n\n(madview's {DOCS})",
        },
        "defaultConfiguration": {"level": _LEVEL[v.severity]},
        "properties": {"area": v.area, "severities": list(v.severities)},
    }


def sarif(results, min_severity: str | None = None) -> str:
    found = [
        (f, _archive_of(c.name) or (c.name if c.kind == "archive" else None))
        for c in results
        for f in _vis(c, min_severity)
    ]
    codes = sorted({f.code for f, _ in found})
    index = {c: i for i, c in enumerate(codes)}
    out_results = []
    for f, archive in found:
        r: dict = {
            "ruleId": f.code,
            "ruleIndex": index[f.code],
            "level": _LEVEL[f.severity],
            "message": {"text": f.message},
            "locations": _location(f, archive),
        }
        props = {
            k: getattr(f, k)
            for k in ("jump_units", "jump_deg", "jump_px", "animation")
            if getattr(f, k) is not None
        }
        if f.objects:
            props["objects"] = list(f.objects)
        if props:
            r["properties"] = props
        out_results.append(r)
    doc = {
        "$schema": SARIF_SCHEMA,
        "version": "2.1.0",
        "runs": [
            {
                "tool": {
                    "driver": {
                        "name": "madview",
                        "version": __version__,
                        "rules": [_rule(c) for c in codes],
                    }
                },
                "results": out_results,
            }
        ],
    }
    return json.dumps(doc, indent=1) + "\n"


# --------------------------------------------------------------------------- junit


_XML_BAD = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _x(text: str) -> str:
    """Text XML 1.0 can hold (control characters shown as \\xNN)."""
    return _XML_BAD.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


def junit(results, min_severity: str | None = None) -> str:
    packs: dict[str, list] = {}
    for c in results:
        packs.setdefault(c.pack, []).append(c)
    root = ET.Element("testsuites", name="madview check")
    tot = {"tests": 0, "failures": 0, "errors": 0}
    for pack, items in packs.items():
        suite = ET.SubElement(root, "testsuite", name=_x(pack))
        n = {"tests": 0, "failures": 0, "errors": 0}
        for c in items:
            n["tests"] += 1
            case = ET.SubElement(
                suite,
                "testcase",
                name=_x(c.name),
                classname=f"madview.check.{c.kind}",
                file=_x(c.name),
                time="0",
            )
            errs = [f for f in c.findings if f.severity == ERROR]
            internal = [f for f in errs if f.code == "CHECK_INTERNAL"]
            if internal:
                n["errors"] += 1
                el = ET.SubElement(
                    case, "error", message=_x(internal[0].message[:500]), type="CHECK_INTERNAL"
                )
                el.text = _x("\n".join(str(f) for f in internal))
            elif errs:
                n["failures"] += 1
                e, w, i = counts(c.findings)
                el = ET.SubElement(
                    case,
                    "failure",
                    message=f"{e} error(s): " + ", ".join(sorted({f.code for f in errs})),
                    type="error",
                )
                el.text = _x("\n".join(str(f) for f in errs))
            rest = [f for f in _vis(c, min_severity) if f.severity != ERROR]
            if rest:
                ET.SubElement(case, "system-out").text = _x("\n".join(str(f) for f in rest))
        for k, v in n.items():
            suite.set(k, str(v))
            tot[k] += v
        suite.set("skipped", "0")
        suite.set("time", "0")
    for k, v in tot.items():
        root.set(k, str(v))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def render(fmt: str, results, min_severity: str | None = None) -> str:
    return {"text": text, "json": to_json, "sarif": sarif, "junit": junit}[fmt](results, min_severity)
