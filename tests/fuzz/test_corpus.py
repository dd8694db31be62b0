"""Replay the fuzz campaign's saved corpus (``make fuzz`` writes it; see tests/fuzz/fuzz.py).

Every saved input — the inputs that reached new code, and the minimal repro of each failure ever
found (``crashes/``, kept once fixed) — must end in a result or a MadviewError, nothing else.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.fuzz import targets

#: ship inputs replayed by 'make test' (each loads, poses, renders and exports a ship: ~0.3 s);
#: MADVIEW_FUZZ_FULL=1 replays all of them. Every saved failure is always replayed.
SHIP_SAMPLE = 12
#: glTF inputs replayed by 'make test' (each imports a scene: ~0.1 s)
GLTF_SAMPLE = 40


def _inputs(group: str, sample: int | None = None) -> list[Path]:
    files = sorted((targets.CORPUS / group).glob("*")) if (targets.CORPUS / group).is_dir() else []
    if sample and len(files) > sample and os.environ.get("MADVIEW_FUZZ_FULL") != "1":
        step = len(files) / sample
        files = [files[int(i * step)] for i in range(sample)]
    files += sorted(targets.CRASHES.glob(f"{group}-*"))
    return files


def test_the_corpus_is_there():
    assert len(_inputs("readers")) >= 50 and len(_inputs("ship")) >= 10 and len(_inputs("mesh")) >= 4


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy on garbage; exceptions are what count
def test_replay_readers():
    for f in _inputs("readers"):
        try:
            targets.run_one("readers", f.read_bytes())
        except Exception as e:  # noqa: BLE001 - name the input that failed
            raise AssertionError(f"{f.name}: {targets.signature(e)}: {e}") from e


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_replay_ship_pipeline():
    """Ship loading + pose + render at 64x64 + export, one saved input at a time (EGL)."""
    for f in _inputs("ship", SHIP_SAMPLE):
        try:
            targets.run_one("ship", f.read_bytes())
        except Exception as e:  # noqa: BLE001
            raise AssertionError(f"{f.name}: {targets.signature(e)}: {e}") from e


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_replay_gltf_import():
    """``madview import`` of saved glTF inputs (tests/fuzz/targets.py ``_gltf``)."""
    files = _inputs("gltf", GLTF_SAMPLE)
    assert len(files) >= 5
    for f in files:
        try:
            targets.run_one("gltf", f.read_bytes())
        except Exception as e:  # noqa: BLE001
            raise AssertionError(f"{f.name}: {targets.signature(e)}: {e}") from e


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_replay_mesh_pipeline():
    """A ship with a mutated .geo: check + load + pose + draw data + a 16x16 render (EGL)."""
    for f in _inputs("mesh", SHIP_SAMPLE):
        try:
            targets.run_one("mesh", f.read_bytes())
        except Exception as e:  # noqa: BLE001
            raise AssertionError(f"{f.name}: {targets.signature(e)}: {e}") from e


def test_gltf_seeds_import_clean():
    """The exporter's own scenes import without an error: the fuzzing starts from valid files."""
    for s in targets.gltf_seeds():
        targets._gltf(s[1:])


def test_seeds_run_clean():
    for group in ("readers", "ship", "mesh"):
        for s in targets.seeds(group)[:4]:
            targets.run_one(group, s)  # the demo fleet's own files: no MadviewError either
