"""``--jobs N``: run a task over a SPEC's views in N worker processes on one machine.

Views are grouped by ship (a worker loads each ship once) and handed out one group at a
time, so a slow ship does not hold the others back. Each worker makes its own headless GL
context (processes are started with ``spawn``: a GL context does not survive a fork). The
results come back in the SPEC's order whatever finishes first; a task writes only its own
views' files (per-view names), and the caller writes the manifest once, in one process.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from madview.qa.snapshot.render import SnapshotRenderer
from madview.qa.snapshot.spec import Spec, ViewSpec

_worker: SnapshotRenderer | None = None


def default_jobs() -> int:
    """``--jobs 0``: one worker per CPU this process may use (its affinity mask where the system
    has one, Linux; else every CPU: Windows, macOS)."""
    affinity = getattr(os, "sched_getaffinity", None)
    if affinity is not None:
        return max(1, len(affinity(0)))
    return max(1, os.cpu_count() or 1)


def _init(backend: str, samples: int) -> None:
    global _worker
    _worker = SnapshotRenderer(backend, samples)


def _run_group(task: Callable, views: list[ViewSpec], args) -> list:
    assert _worker is not None
    return [(v.name, task(_worker, v, args)) for v in views]


def groups(views: list[ViewSpec]) -> list[list[ViewSpec]]:
    """The views grouped by what loads the same ship (ship, data, lod), in first-seen order."""
    out: dict[tuple, list[ViewSpec]] = {}
    for v in views:
        out.setdefault((v.ship, tuple(v.data), v.lod), []).append(v)
    return list(out.values())


def run_views(
    spec: Spec,
    task: Callable,
    args,
    *,
    jobs: int,
    renderer: SnapshotRenderer | None,
    backend: str,
    samples: int,
    bar=None,
) -> dict:
    """``{view name: task(renderer, view, args)}`` for every view of ``spec``; with ``jobs`` > 1
    in that many processes (each its own renderer), else here with ``renderer``. ``task`` is
    a module-level function (it is pickled to the workers by name). ``bar.update(n)`` is
    called with each finished view's number of images."""
    results: dict = {}
    if jobs <= 1 or len(spec.views) <= 1:
        assert renderer is not None
        for v in spec.views:
            results[v.name] = task(renderer, v, args)
            if bar is not None:
                bar.update(len(v.shots))
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    gs = groups(spec.views)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=min(jobs, len(gs)), mp_context=ctx, initializer=_init, initargs=(backend, samples)
    ) as pool:
        futs = {pool.submit(_run_group, task, g, args): g for g in gs}
        try:
            for f in as_completed(futs):
                for name, res in f.result():
                    results[name] = res
                if bar is not None:
                    bar.update(sum(len(v.shots) for v in futs[f]))
        except BaseException:
            for f in futs:
                f.cancel()
            raise
    return {v.name: results[v.name] for v in spec.views}
