"""``madview.toml``: a mod team's settings for ``madview check``, committed beside the ships.

::

    [check]
    ignore = ["MAD_WINDOW_GAP", "SCRIPT_TRAILING_COMMENT"]   # codes not reported
    min-severity = "warning"                                 # hide lesser findings
    visible-px = 2.0     # motion findings are warnings from this many px (default 1)
    noise-px = 0.05      # ... and not reported below this many px (default 0.05)

    [check.severity]     # a code's severity for this pack: lower it, or raise it to gate CI
    MAD_NO_END_KEY = "info"
    LOD_PART_STILL = "error"

The file that applies to a ship is the first ``madview.toml`` found in the ship's folder or a
folder above it (for ``ARCHIVE.big:PATH``: beside the archive); ``--config FILE`` names one
for every ship instead and ``--no-config`` reads none. Bad settings are an error naming the
file, the key and what was expected (exit 2).
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from madview.errors import MadviewError
from madview.findings import INFO, REGISTRY, SEVERITIES, WARNING, Finding

FILENAME = "madview.toml"


@dataclass(frozen=True)
class CheckConfig:
    path: str | None = None  # the file it came from (None: the defaults)
    ignore: frozenset[str] = frozenset()
    min_severity: str = INFO
    visible_px: float = 1.0
    noise_px: float = 0.05
    severity: dict[str, str] = field(default_factory=dict)

    def apply(self, findings: list[Finding]) -> list[Finding]:
        """The findings as this pack sees them: ignored codes dropped, motion findings re-sized
        by ``visible-px``/``noise-px``, severities overridden. (``min-severity`` only hides:
        the caller applies it to what it shows.)"""
        out = []
        for f in findings:
            if f.code in self.ignore:
                continue
            px = REGISTRY[f.code].px if f.code in REGISTRY else ""
            if f.jump_px is not None and px:
                if f.jump_px < self.noise_px or (px == "report" and f.jump_px < self.visible_px):
                    continue
                if px == "severity":
                    f = replace(f, severity=WARNING if f.jump_px >= self.visible_px else INFO)
            sev = self.severity.get(f.code)
            if sev is not None and sev != f.severity:
                f = replace(f, severity=sev)
            out.append(f)
        return out


DEFAULT = CheckConfig()


def _fail(path, key: str, expected: str, got) -> MadviewError:
    return MadviewError(f"{path}: [check] {key} is {got!r}, expected {expected}")


def load(path) -> CheckConfig:
    """Read one ``madview.toml`` (a missing [check] table gives the defaults)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise MadviewError(f"{p}: cannot read the config file ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise MadviewError(f"{p}: byte {e.start}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise MadviewError(f"{p}: not valid TOML ({e})") from None
    # the settings live in [check]; a file without that table may give them at the top level.
    # Keys take '-' or '_' (visible-px = visible_px).
    sec = data.get("check", data if "check" not in data else {})
    if not isinstance(sec, dict):
        raise _fail(p, "", "a table", sec)
    sec = {k.replace("_", "-") if k != "severity" else k: v for k, v in sec.items()}
    known = {"ignore", "min-severity", "visible-px", "noise-px", "severity"}
    unknown = sorted(set(sec) - known)
    if unknown:
        raise MadviewError(
            f"{p}: [check] has unknown key(s) {', '.join(unknown)}; expected {', '.join(sorted(known))}"
        )
    ignore = sec.get("ignore", [])
    if not isinstance(ignore, list) or not all(isinstance(c, str) for c in ignore):
        raise _fail(p, "ignore", "a list of finding codes", ignore)
    bad = [c for c in ignore if c not in REGISTRY]
    if bad:
        raise _fail(p, "ignore", "finding codes (madview check --codes lists them)", bad[0])
    minsev = sec.get("min-severity", INFO)
    if minsev not in SEVERITIES:
        raise _fail(p, "min-severity", "one of error, warning, info", minsev)
    nums = {}
    for key, default in (("visible-px", 1.0), ("noise-px", 0.05)):
        v = sec.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0 or v == float("inf"):
            raise _fail(p, key, "a number of pixels >= 0", v)
        nums[key] = float(v)
    sevs = sec.get("severity", {})
    if not isinstance(sevs, dict):
        raise _fail(p, "severity", "a table of CODE = severity", sevs)
    for c, s in sevs.items():
        if c not in REGISTRY:
            raise _fail(p, f"severity.{c}", "a finding code", c)
        if s not in SEVERITIES:  # any of the three: a pack may raise a warning to an error to gate CI
            raise _fail(p, f"severity.{c}", "one of error, warning, info", s)
    return CheckConfig(str(p), frozenset(ignore), minsev, nums["visible-px"], nums["noise-px"], dict(sevs))


def _anchor(ship: str) -> Path:
    """The folder a ship's config is looked for from."""
    s = str(ship)
    low = s.lower()
    if ".big:" in low and not os.path.exists(s):
        s = s[: low.index(".big:") + 4]
    p = Path(s)
    return p if p.is_dir() else p.parent


def find(ship: str) -> Path | None:
    """The ``madview.toml`` that applies to ``ship``: in its folder or the nearest folder above."""
    d = _anchor(ship).resolve()
    for folder in (d, *d.parents):
        f = folder / FILENAME
        if f.is_file():
            return f
    return None


class Configs:
    """Config per ship, each file read once."""

    def __init__(self, explicit=None, enabled: bool = True):
        self.explicit = load(explicit) if explicit is not None else None
        self.enabled = enabled
        self._cache: dict[Path, CheckConfig] = {}

    def for_ship(self, ship: str) -> CheckConfig:
        if self.explicit is not None:
            return self.explicit
        if not self.enabled:
            return DEFAULT
        f = find(ship)
        if f is None:
            return DEFAULT
        if f not in self._cache:
            self._cache[f] = load(f)
        return self._cache[f]
