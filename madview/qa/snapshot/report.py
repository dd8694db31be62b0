"""The review report of a snapshot comparison: ``index.html`` and ``report.json`` in one folder.

``madview snapshot compare SPEC DIR --report OUT`` and the fixture's ``--madview-report OUT``
write it. ``OUT/index.html`` is one static page (inline CSS and script, no network; opens
from disk) with a summary at the top, filters by status and ship, and a row per image,
failures first: the expected, actual and diff images (``OUT/images/``, loaded lazily), an
A/B slider and an A/B toggle (with blink) over expected and actual, the metric and its
threshold (or the pixel hashes in exact mode), the ship, animation, time and camera, and a
``madview render`` command that shows the same picture. ``OUT/report.json`` holds the same
facts for machines; its JSON schema is ``OUT/report.schema.json`` (a copy of
``madview/qa/snapshot/report.schema.json``).

The folder is madview's: a folder that exists and holds files but no ``report.json`` is
refused; a previous report's files in it are replaced.
"""

from __future__ import annotations

import html
import json
import shutil
from pathlib import Path

from madview.errors import UsageError
from madview.qa.snapshot.store import PRIMARY, write_json

SCHEMA_FILE = "report.schema.json"
SCHEMA_PATH = Path(__file__).with_name(SCHEMA_FILE)
REPORT_JSON = "report.json"
INDEX = "index.html"
IMAGES = "images"
SCHEMA_VERSION = 1
_ORDER = {"FAIL": 0, "ERROR": 1, "MISSING": 2, "PASS": 3}


def prepare(out: Path, stored: Path | None = None) -> Path:
    """Check ``out`` can take a report (new, empty, or an earlier report) and empty its images."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--report {out}: exists and is not a folder")
    if stored is not None and out.resolve() == Path(stored).resolve():
        raise UsageError(f"--report {out}: the report must go to another folder than the recorded images")
    if out.is_dir() and any(out.iterdir()) and not (out / REPORT_JSON).is_file():
        raise UsageError(
            f"--report {out}: the folder holds other files and no {REPORT_JSON}; give a new or "
            "empty folder (madview replaces only its own reports)"
        )
    img = out / IMAGES
    if img.is_dir():
        for p in img.glob("*.png"):
            p.unlink()
    img.mkdir(parents=True, exist_ok=True)
    return out


def _sort_key(item):
    i, r = item
    failing = 0 if not r.ok else 1 if (r.known_failure and r.status != "PASS") else 2 if r.attempts > 1 else 3
    return failing, _ORDER.get(r.status, 9), i


def _copy(src: Path | None, out: Path, name: str) -> str | None:
    if src is None or not Path(src).is_file():
        return None
    dst = out / IMAGES / name
    if Path(src).resolve() != dst.resolve():
        shutil.copyfile(src, dst)
    return f"{IMAGES}/{name}"


def _size(path: Path | None) -> list[int] | None:
    if path is None:
        return None
    from PIL import Image

    with Image.open(path) as im:
        return [im.width, im.height]


def write_report(
    out: Path,
    rows,
    *,
    title: str,
    renderer: str = "",
    baseline_renderer: str = PRIMARY,
    exact: bool = False,
    notes=(),
    source: str = "",
    baselines: str = "",
) -> Path:
    """Write ``out/index.html``, ``out/report.json`` and ``out/report.schema.json`` for ``rows``
    (:class:`~madview.qa.snapshot.compare.Row`); images are copied into ``out/images``.
    Returns the HTML page's path."""
    from madview import __version__
    from madview.qa.imagecompare import DEFAULT_TOLERANCE

    out = Path(out)
    (out / IMAGES).mkdir(parents=True, exist_ok=True)
    tol = DEFAULT_TOLERANCE
    items = []
    for _i, r in sorted(enumerate(rows), key=_sort_key):
        stem = Path(r.file).stem
        exp_src = (
            r.expected
            if r.expected is not None
            else (
                r.baseline
                if r.status != "PASS" and r.baseline is not None and Path(r.baseline).is_file()
                else None
            )
        )
        images = {
            "expected": _copy(exp_src, out, f"{stem}.expected.png"),
            "actual": _copy(r.actual, out, f"{stem}.actual.png"),
            "diff": _copy(r.diff, out, f"{stem}.diff.png"),
        }
        any_img = next((out / v for v in images.values() if v), None)
        items.append(
            {
                "view": r.view,
                "time": r.time,
                "file": r.file,
                "status": r.status,
                "failing": not r.ok,
                "known_failure": bool(r.known_failure and r.status != "PASS"),
                "reason": r.reason,
                "attempts": r.attempts,
                "ship": r.ship,
                "animation": r.scenario,
                "seconds": r.seconds,
                "camera": (
                    {"azimuth": r.camera[0], "elevation": r.camera[1], "distance": r.camera[2]}
                    if r.camera
                    else None
                ),
                "command": r.command,
                "mode": r.mode,
                "metric": {
                    "differing": r.differing,
                    "total": r.total,
                    "fraction": r.fraction,
                    "max_diff": r.max_diff,
                    "threshold": tol.threshold,
                    "max_fraction": tol.max_fraction,
                },
                "pixels_sha256": r.pixels_sha256,
                "expected_sha256": r.expected_sha256,
                "baseline_renderer": r.baseline_renderer,
                "message": r.message,
                "images": images,
                "image_size": _size(any_img),
            }
        )
    counts = {s: sum(it["status"] == s and not it["known_failure"] for it in items) for s in _ORDER}
    counts["known_failures"] = sum(it["known_failure"] for it in items)
    counts["flaky"] = sum(it["status"] == "PASS" and it["attempts"] > 1 for it in items)
    counts["total"] = len(items)
    doc = {
        "$schema": SCHEMA_FILE,
        "schema_version": SCHEMA_VERSION,
        "madview": __version__,
        "title": title,
        "source": source,
        "baselines": baselines,
        "ok": not any(it["failing"] for it in items),
        "mode": "exact" if exact else "metric",
        "tolerance": {"threshold": tol.threshold, "max_fraction": tol.max_fraction},
        "renderer": renderer,
        "baseline_renderer": baseline_renderer,
        "counts": counts,
        "notes": list(notes),
        "rows": items,
    }
    write_json(out / REPORT_JSON, doc)
    shutil.copyfile(SCHEMA_PATH, out / SCHEMA_FILE)
    page = out / INDEX
    page.write_text(_html(doc), "utf-8")
    return page


# ----------------------------------------------------------------------------- the page

_CSS = """
:root{color-scheme:dark}body{margin:0;font:13px/1.4 system-ui,sans-serif;background:#16161a;color:#ddd}
header{position:sticky;top:0;z-index:2;background:#1f1f25;padding:10px 16px;border-bottom:1px solid #333}
h1{font-size:16px;margin:0 0 6px}.ok{color:#7d7}.bad{color:#f77}
.chips span{display:inline-block;margin:0 6px 4px 0;padding:1px 8px;border-radius:9px;background:#2b2b33;cursor:pointer}
.meta{color:#aaa}.notes{margin:4px 0 0;padding-left:18px;color:#cb8}
label{margin-right:12px}select,input{background:#2b2b33;color:#ddd;border:1px solid #444}
table{border-collapse:collapse;width:100%}td{vertical-align:top;padding:8px;border-bottom:1px solid #2a2a30}
.st{font-weight:bold;padding:1px 6px;border-radius:4px}.FAIL{background:#7a1f2b}.ERROR{background:#7a4a10}
.MISSING{background:#5a2a7a}.PASS{background:#1f5a2b}.known{background:#555}
.imgs{display:flex;gap:8px;align-items:flex-start}.thumbs{display:flex;flex-direction:column;gap:4px}
figure{margin:0;text-align:center}figcaption{color:#999}
img{max-width:160px;height:auto;background:#000;display:block}figcaption{font-size:11px}
.ab{position:relative;display:inline-block;vertical-align:top}.ab img{width:320px;max-width:none;height:auto}
.ab img.b{position:absolute;left:0;top:0;clip-path:inset(0 0 0 50%)}
.ab.showa img.b{visibility:hidden}.ab.showb img.b{clip-path:none}
.imgs input{width:320px}code{display:block;white-space:pre-wrap;word-break:break-all;color:#9bd;user-select:all;
max-width:300px}.msg{color:#bbb;max-width:360px}
"""

_JS = """
(function(){
var rows=[].slice.call(document.querySelectorAll('tbody tr'));
var st=document.getElementById('f-status'),sh=document.getElementById('f-ship'),q=document.getElementById('f-text');
var shown=document.getElementById('shown');
function apply(){var s=st.value,h=sh.value,t=q.value.toLowerCase(),n=0;
rows.forEach(function(r){var d=r.dataset,ok=(s==='all'||(s==='failing'&&d.failing==='1')||(s==='known'&&d.known==='1')||
(s==='flaky'&&d.flaky==='1')||d.status===s)&&(h===''||d.ship===h)&&(t===''||d.text.indexOf(t)>=0);
r.hidden=!ok;if(ok)n++;});shown.textContent=n;}
st.addEventListener('change',apply);sh.addEventListener('change',apply);q.addEventListener('input',apply);
document.querySelectorAll('.chips span[data-f]').forEach(function(c){c.addEventListener('click',function(){
st.value=c.dataset.f;apply();});});
document.addEventListener('input',function(e){if(!e.target.matches('input[type=range]'))return;
var ab=e.target.closest('td').querySelector('.ab');ab.classList.remove('showa','showb');ab.dataset.shown='split';
ab.querySelector('img.b').style.clipPath='inset(0 0 0 '+e.target.value+'%)';});
document.addEventListener('click',function(e){var b=e.target.closest('button[data-ab]');if(!b)return;
var ab=b.closest('td').querySelector('.ab');
if(b.dataset.ab==='toggle'){flip(ab);}else{if(ab._t){clearInterval(ab._t);ab._t=0;b.textContent='blink';}
else{flip(ab);ab._t=setInterval(function(){flip(ab);},500);b.textContent='stop';}}});
function flip(ab){var a=ab.classList.contains('showa');ab.classList.toggle('showa',!a);ab.classList.toggle('showb',a);
ab.querySelector('img.b').style.clipPath='';ab.dataset.shown=a?'actual':'expected';}
apply();})();
"""


def _img(src: str | None, cls: str = "", size=None, alt: str = "") -> str:
    if not src:
        return ""
    wh = f' width="{size[0]}" height="{size[1]}"' if size else ""
    c = f' class="{cls}"' if cls else ""
    return f'<img{c} src="{html.escape(src)}" alt="{html.escape(alt)}" loading="lazy" decoding="async"{wh}>'


def _row(it: dict) -> str:
    e = html.escape
    im, size = it["images"], it["image_size"]
    status = it["status"]
    badge = f'<span class="st {status}">{status}</span>'
    if it["known_failure"]:
        badge += ' <span class="st known">known failure</span>'
        if it["reason"]:
            badge += f'<div class="msg">{e(it["reason"])}</div>'
    if it["attempts"] > 1:
        badge += f'<div class="meta">attempt {it["attempts"]}</div>'
    cam = it["camera"]
    cam_s = f"{cam['azimuth']:.1f}, {cam['elevation']:.1f}, {cam['distance']:.4g}" if cam else "-"
    secs = f"{it['seconds']:.3f} s" if it["seconds"] is not None else "-"
    facts = (
        f'<b>{e(it["view"])}</b> @ {e(it["time"])}<div class="meta">ship {e(it["ship"])}<br>animation '
        f"{e(it['animation'])}<br>time {secs}<br>camera {cam_s}<br>baseline {e(it['baseline_renderer'])}"
        f"</div>"
    )
    m = it["metric"]
    if it["mode"].startswith("exact") and it["expected_sha256"]:
        same = it["pixels_sha256"] == it["expected_sha256"]
        metric = (
            f'{e(it["mode"])}: SHA-256 {"equal" if same else "differs"}<div class="meta">recorded '
            f"{e(it['expected_sha256'][:16])}…<br>new {e((it['pixels_sha256'] or '')[:16])}…</div>"
        )
    else:
        metric = e(it["mode"])
    if m["fraction"] is not None:
        metric += f"<div><b>{m['fraction']:.3%}</b> of pixels over {m['threshold']}/255, worst {m['max_diff']}</div>"
    metric += (
        f'<div class="msg">{e(it["message"])}</div><div class="meta">threshold: a pixel differs when a '
        f"channel moves more than {m['threshold']}/255; an image fails over {m['max_fraction']:.3%}</div>"
    )
    figs = "".join(
        f"<figure>{_img(im[k], size=size, alt=k + ' ' + it['file'])}<figcaption>{k}</figcaption></figure>"
        for k in ("expected", "actual", "diff")
        if im[k]
    )
    ab = ""
    if im["expected"] and im["actual"]:
        ab = (
            f'<div><div class="ab" data-shown="split">{_img(im["expected"], "a", size, "expected")}'
            f"{_img(im['actual'], 'b', size, 'actual')}</div>"
            f'<div><input type="range" min="0" max="100" value="50" aria-label="A/B slider"></div>'
            f'<div><button data-ab="toggle">A/B</button> <button data-ab="blink">blink</button> '
            f'<span class="meta">slider: expected left, actual right</span></div></div>'
        )
    text = " ".join([it["view"], it["time"], it["ship"], it["animation"], it["file"]]).lower()
    data = (
        f' data-status="{status}" data-ship="{e(it["ship"])}" data-failing="{1 if it["failing"] else 0}"'
        f' data-known="{1 if it["known_failure"] else 0}" data-flaky="{1 if it["attempts"] > 1 else 0}"'
        f' data-text="{e(text)}"'
    )
    return (
        f'<tr id="{e(it["file"])}"{data}><td>{badge}</td><td>{facts}</td><td>{metric}</td>'
        f'<td><div class="imgs">{ab}<div class="thumbs">{figs}</div></div></td>'
        f"<td><code>{e(it['command'])}</code></td></tr>"
    )


def _html(doc: dict) -> str:
    e = html.escape
    c = doc["counts"]
    ships = sorted({it["ship"] for it in doc["rows"]})
    verdict = (
        '<b class="ok">all images match</b>'
        if doc["ok"]
        else f'<b class="bad">{c["FAIL"] + c["ERROR"] + c["MISSING"]} failing</b>'
    )
    chips = "".join(
        f'<span data-f="{f}">{label} {n}</span>'
        for f, label, n in (
            ("all", "all", c["total"]),
            ("failing", "failing", c["FAIL"] + c["ERROR"] + c["MISSING"]),
            ("FAIL", "FAIL", c["FAIL"]),
            ("ERROR", "ERROR", c["ERROR"]),
            ("MISSING", "MISSING", c["MISSING"]),
            ("known", "known failures", c["known_failures"]),
            ("flaky", "flaky", c["flaky"]),
            ("PASS", "PASS", c["PASS"]),
        )
    )
    tol = doc["tolerance"]
    crit = (
        "exact: SHA-256 of the pixels"
        if doc["mode"] == "exact"
        else f"metric: a pixel differs when a channel moves more than {tol['threshold']}/255; an image fails when "
        f"more than {tol['max_fraction']:.3%} of its pixels differ"
    )
    notes = "".join(f"<li>{e(n)}</li>" for n in doc["notes"])
    options = "".join(f'<option value="{e(s)}">{e(s)}</option>' for s in ships)
    status_opts = "".join(
        f'<option value="{v}">{lab}</option>'
        for v, lab in (
            ("all", "all"),
            ("failing", "failing"),
            ("FAIL", "FAIL"),
            ("ERROR", "ERROR"),
            ("MISSING", "MISSING"),
            ("known", "known failures"),
            ("flaky", "flaky (passed on a retry)"),
            ("PASS", "PASS"),
        )
    )
    body = "\n".join(_row(it) for it in doc["rows"])
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(doc["title"])}</title>
<meta name="viewport" content="width=device-width,initial-scale=1"><link rel="icon" href="data:,">
<style>{_CSS}</style></head><body>
<header><h1>{e(doc["title"])} — {verdict}</h1>
<div class="chips">{chips}</div>
<div class="meta">{e(crit)} · renderer {e(doc["renderer"])} · baselines {e(doc["baseline_renderer"])}
{(" · " + e(doc["baselines"])) if doc["baselines"] else ""} · madview {e(doc["madview"])} · report.json beside this page</div>
{f'<ul class="notes">{notes}</ul>' if notes else ""}
<div><label>status <select id="f-status">{status_opts}</select></label>
<label>ship <select id="f-ship"><option value="">all ships</option>{options}</select></label>
<label>search <input id="f-text" type="search" placeholder="view, ship, animation"></label>
<span class="meta">showing <span id="shown">{len(doc["rows"])}</span> of {len(doc["rows"])}</span></div>
</header>
<table><thead><tr><th>status</th><th>view</th><th>comparison</th><th>images</th><th>reproduce</th></tr></thead>
<tbody>
{body}
</tbody></table>
<script>{_JS}</script>
</body></html>
"""


def load(path: Path) -> dict:
    """A report.json (for tools and tests)."""
    return json.loads(Path(path).read_text("utf-8"))
