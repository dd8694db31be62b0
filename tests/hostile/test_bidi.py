"""Unicode's bidirectional controls in file names are escaped like the C0/C1 controls (issue 28
item 9): a U+202E in a name would show the rest of the terminal line reversed."""

from __future__ import annotations

import pytest

from madview.errors import escape_controls

BIDI = ["\u061c", "\u200e", "\u200f", *map(chr, range(0x202A, 0x202F)), *map(chr, range(0x2066, 0x206A))]


def test_every_bidi_control_is_escaped_and_nothing_else_changes():
    for c in BIDI:
        assert escape_controls(f"a{c}b") == f"a\\u{ord(c):04x}b"
    plain = "Kestrel é ß 日本 \u05d0\u05d1 \u0627 \u200b \ufeff"  # letters of any script, not controls
    assert escape_controls(plain) == plain
    assert escape_controls("x\u202ey\n", keep="\n") == "x\\u202ey\n"


@pytest.mark.parametrize("c", ["\u202e", "\u2066", "\u200f"])
def test_a_file_name_with_a_bidi_control_reaches_the_terminal_escaped(tmp_path, cli, c):
    ship = tmp_path / f"Evil{c}pls.shp"
    ship.write_bytes(b"LODFile Missing.lod\nBindAnimations 1\n")
    shown = f"Evil\\u{ord(c):04x}pls.shp"
    for args in (
        ["info", ship],
        ["check", ship],
        ["pose", tmp_path / f"Gone{c}.shp"],
    ):
        rc, out, err = cli(*args)
        assert c not in out + err, args
        assert shown in out + err or f"Gone\\u{ord(c):04x}.shp" in err, (args, out, err)
