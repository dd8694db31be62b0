"""One machine-readable line per benchmark figure, for ``benchmarks/perf_table.py``.

Every benchmark prints its human table as before and, for each figure docs/performance.md shows, a
line ``BENCH {json}`` with: ``what`` (the row's name), ``figure`` (madview's figure, text),
``anchor`` (the figure it is measured against in the same run, text), ``ratio`` (text, e.g.
"3.1x faster"), ``goal`` (the issue's target, text) and ``holds`` (true/false/None: whether
the goal holds in this run).
"""

from __future__ import annotations

import json
import os


def bench(
    what: str,
    figure: str,
    anchor: str = "",
    ratio: str = "",
    goal: str = "",
    holds: bool | None = None,
    group: str = "",
) -> None:
    row = {
        "what": what,
        "figure": figure,
        "anchor": anchor,
        "ratio": ratio,
        "goal": goal,
        "holds": holds,
        "group": group,
    }
    print("BENCH " + json.dumps(row), flush=True)


def load_line() -> str:
    """The machine's load averages (1, 5, 15 min) and CPU count, as one string."""
    try:
        a, b, c = os.getloadavg()
        return f"load average {a:.1f} / {b:.1f} / {c:.1f} on {os.cpu_count()} CPUs"
    except OSError:  # pragma: no cover - no getloadavg
        return f"{os.cpu_count()} CPUs"


def times(r: float) -> str:
    """A ratio as 'N.NNx faster' / 'N.NNx slower' (r = anchor time / our time)."""
    if r != r:  # nan
        return "n/a"
    return f"{r:.2f}x faster" if r >= 1 else f"{1 / r:.2f}x slower"
