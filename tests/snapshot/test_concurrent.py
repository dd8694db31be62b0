"""Two ``madview snapshot record --view`` runs into one folder at the same time keep each
other's entries: the manifest is merged under a lock on the folder and written atomically."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.gl  # renders (EGL or OSMesa)


def test_parallel_records_of_one_folder_merge_their_manifests(pack, tmp_path):
    orig, _ = pack
    out = tmp_path / "shared"
    env = dict(os.environ)
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "madview",
                "snapshot",
                "record",
                str(orig / "spec.toml"),
                "-o",
                str(out),
                "--view",
                name,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for name in ("halberd", "kestrel", "kestrel-built")
    ]
    for p in procs:
        stdout, stderr = p.communicate(timeout=180)
        assert p.returncode == 0, stderr
    man = json.loads((out / "manifest.json").read_text())
    # whatever order they finished in, every view's entries are there, in the SPEC's order
    assert [e["file"] for e in man["images"]] == [
        "halberd.png",
        "kestrel-0.000s.png",
        "kestrel-end.png",
        "kestrel-built.png",
    ]
    assert list(man["views"]) == ["halberd", "kestrel", "kestrel-built"]
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")], "no temporary or lock files left"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "madview",
            "snapshot",
            "compare",
            str(orig / "spec.toml"),
            str(out),
            "--exact",
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert r.returncode == 0, r.stdout + r.stderr
