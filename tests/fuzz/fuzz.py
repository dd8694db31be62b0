#!/usr/bin/env python3
"""One fuzzing process of ``make fuzz`` (atheris: libFuzzer's coverage-guided mutation, in-process).

    python tests/fuzz/fuzz.py GROUP SECONDS      # GROUP: readers | ship | gltf | mesh

Run as a file, so that its own folder is first on ``sys.path`` (``import targets``), from the
repository's root with ``PYTHONPATH=.`` (as ``make fuzz`` does): madview and the tests' ship
writers (``tests.check.shipfactory``, for the mesh group) must be importable.

The working corpus lives in ``build/fuzz/GROUP`` (seeded from the demo fleet and the saved corpus);
at the end the inputs that add coverage are merged into ``tests/fuzz/corpus/GROUP`` (kept small).
A failure (an exception other than MadviewError) is minimised — bytes are cut away while the same
failure (same type, same line) still happens — and saved once per failure as
``tests/fuzz/crashes/GROUP-SIGNATURE.bin``; fuzzing goes on. A hang (5 s) or a memory blow-up
(2 GiB) ends libFuzzer; the input is saved as ``tests/fuzz/crashes/GROUP-timeout-*.bin`` /
``-oom-*`` and the process restarts until SECONDS are used.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

MAX_LEN = 200_000
TIMEOUT_S = 5
RSS_MB = 2048
# libFuzzer is restarted this often (seconds): a libFuzzer + atheris process grows by ~80 MB a
# minute whatever the inputs do (measured: the same targets on ~600k mutated inputs in plain
# loops stay under 60 MB), so after ~25 minutes its RSS passes RSS_MB and the input running then
# is blamed. Restarting keeps the limit about one input's memory; the working corpus carries over.
RESTART_S = 300
SAVE_MAX = 32 * 1024  # bytes: larger corpus inputs are not kept in the repo


def _minimise(group: str, data: bytes, sig: str, budget_s: float = 20.0) -> bytes:
    """Delta-debugging light: drop chunks (halves down to single bytes) while ``sig`` still reproduces."""
    import targets

    def same(d: bytes) -> bool:
        try:
            targets.run_one(group, d)
        except Exception as e:  # noqa: BLE001 - any failure is compared by signature
            return targets.signature(e) == sig
        return False

    t_end = time.monotonic() + budget_s
    chunk = max(1, len(data) // 2)
    while chunk >= 1 and time.monotonic() < t_end:
        i = 1  # keep the target byte
        changed = False
        while i < len(data) and time.monotonic() < t_end:
            cand = data[:i] + data[i + chunk :]
            if same(cand):
                data = cand
                changed = True
            else:
                i += chunk
        if not changed:
            chunk //= 2
    return data


def _worker(group: str) -> None:
    import atheris

    with atheris.instrument_imports(include=["madview"]):
        import madview.anim.pose  # noqa: F401
        import madview.export.gltf  # noqa: F401
        import madview.formats.big  # noqa: F401
        import madview.formats.geo  # noqa: F401
        import madview.formats.lif  # noqa: F401
        import madview.formats.lod  # noqa: F401
        import madview.formats.lzss  # noqa: F401
        import madview.formats.mad  # noqa: F401
        import madview.formats.shp  # noqa: F401
        import madview.importer.build  # noqa: F401
        import madview.importer.gltfread  # noqa: F401
        import madview.importer.validate  # noqa: F401
        import madview.info  # noqa: F401
        import madview.model  # noqa: F401
        import madview.qa.check  # noqa: F401
        import madview.qa.motion  # noqa: F401
        import madview.render.capture  # noqa: F401
        import madview.scenario  # noqa: F401
        import madview.ship  # noqa: F401
    import targets

    targets.CRASHES.mkdir(parents=True, exist_ok=True)
    known = {p.stem.split("-", 1)[1] for p in targets.CRASHES.glob(f"{group}-*.bin")}

    def one(data: bytes) -> None:
        try:
            targets.run_one(group, data)
        except Exception as e:  # noqa: BLE001 - a failure: save one minimal repro per signature
            sig = targets.signature(e)
            safe = re.sub(r"[^A-Za-z0-9_.@-]", "_", sig)
            if safe in known:
                return
            known.add(safe)
            small = _minimise(group, bytes(data), sig)
            (targets.CRASHES / f"{group}-{safe}.bin").write_bytes(small)
            print(
                f"fuzz: NEW FAILURE {group} {sig}: {type(e).__name__}: {str(e)[:200]} "
                f"({len(data)} -> {len(small)} bytes)",
                file=sys.stderr,
                flush=True,
            )

    atheris.Setup(sys.argv, one)
    atheris.Fuzz()


def main() -> int:
    if os.environ.get("MADVIEW_FUZZ_GROUP"):  # a libFuzzer process (libFuzzer re-runs argv[0] to merge)
        sys.argv[0] = os.environ["MADVIEW_FUZZ_EXE"]
        _worker(os.environ["MADVIEW_FUZZ_GROUP"])
        return 0
    group, seconds = sys.argv[1], float(sys.argv[2])
    import targets

    work = HERE.parents[1] / "build" / "fuzz" / group
    work.mkdir(parents=True, exist_ok=True)
    exe = work.parent / f"{group}-run.sh"  # libFuzzer's merge runs argv[0] as a program
    exe.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{Path(__file__).resolve()}" "$@"\n')
    exe.chmod(0o755)
    seeds = work.parent / f"{group}-seeds"
    seeds.mkdir(parents=True, exist_ok=True)
    for i, s in enumerate(targets.seeds(group)):
        (seeds / f"seed{i:03d}").write_bytes(s)
    saved = targets.CORPUS / group
    saved.mkdir(parents=True, exist_ok=True)
    art = work.parent / f"{group}-artifacts"
    art.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, MADVIEW_FUZZ_GROUP=group, MADVIEW_FUZZ_EXE=str(exe))
    t0 = time.monotonic()
    runs = 0
    execs = 0
    while True:
        left = int(seconds - (time.monotonic() - t0))
        if left < 5:
            break
        cmd = [
            str(exe),
            str(work),
            str(seeds),
            str(saved),
            f"-max_total_time={min(left, RESTART_S)}",
            f"-timeout={TIMEOUT_S}",
            f"-rss_limit_mb={RSS_MB}",
            f"-max_len={MAX_LEN}",
            "-print_final_stats=1",
            f"-artifact_prefix={art}/",
        ]
        p = subprocess.run(cmd, env=env, stderr=subprocess.PIPE, text=True, errors="replace")
        runs += 1
        for line in p.stderr.splitlines():
            if line.startswith("fuzz: NEW FAILURE"):
                print(line, flush=True)
            m = re.match(r"stat::number_of_executed_units:\s*(\d+)", line)
            if m:
                execs += int(m.group(1))
        for a in art.iterdir():
            kind = a.name.split("-", 1)[0]  # timeout / oom / crash / slow-unit
            if kind in ("timeout", "oom", "crash"):
                dest = targets.CRASHES / f"{group}-{a.name}.bin"
                dest.write_bytes(a.read_bytes())
                print(f"fuzz: NEW FAILURE {group} {kind}: saved {dest.name}", flush=True)
            a.unlink()
    elapsed = time.monotonic() - t0
    # keep the corpus small: merge into a fresh folder what adds coverage
    merged = work.parent / f"{group}-merged"
    if merged.exists():
        for f in merged.iterdir():
            f.unlink()
    merged.mkdir(exist_ok=True)
    subprocess.run(
        [
            str(exe),
            "-merge=1",
            f"-max_len={MAX_LEN}",
            f"-timeout={TIMEOUT_S}",
            str(merged),
            str(saved),
            str(work),
        ],
        env=env,
        stderr=subprocess.DEVNULL,
    )
    if any(merged.iterdir()):
        for f in saved.iterdir():
            f.unlink()
        for f in merged.iterdir():
            if f.stat().st_size <= SAVE_MAX:  # big inputs are the fleet's own files, re-seeded each run
                (saved / f.name).write_bytes(f.read_bytes())
    n = len(list(saved.iterdir()))
    size = sum(f.stat().st_size for f in saved.iterdir())
    print(
        f"fuzz {group}: {execs} inputs in {elapsed:.0f} s ({execs / max(elapsed, 1e-9):.1f}/s), "
        f"{runs} libFuzzer run(s); saved corpus {n} files ({size / 1024:.0f} KiB); "
        f"failures saved: {len(list(targets.CRASHES.glob(group + '-*')))}",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
