"""Fixtures of the snapshot tests: the pack (an original fleet and a modded copy) and one renderer."""

from __future__ import annotations

import pytest
from snapfleet import PACK_SPEC, copy_ships, move_kestrel_wing


@pytest.fixture(scope="session")
def pack(tmp_path_factory):
    """(orig, mod): two folders with the ships and PACK_SPEC as spec.toml; mod's Kestrel has a moved wing."""
    top = tmp_path_factory.mktemp("pack")
    orig, mod = top / "orig", top / "mod"
    for d in (orig, mod):
        copy_ships(d)
        (d / "spec.toml").write_text(PACK_SPEC)
    move_kestrel_wing(mod)
    return orig, mod


@pytest.fixture(scope="session")
def snap_renderer():
    from madview.qa.snapshot import SnapshotRenderer

    with SnapshotRenderer("auto", 4) as r:
        yield r
