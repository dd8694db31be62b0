"""``madview pack DIR`` and symbolic links (issue 28 item 8): a link inside DIR to a file outside
it is refused, naming the link, and no archive is written; a link to a file inside DIR is packed
under the link's name."""

from __future__ import annotations

import os

import pytest

from madview.cli import main

pytestmark = pytest.mark.skipif(not hasattr(os, "symlink"), reason="no symbolic links")


def _mod(tmp_path):
    d = tmp_path / "mod"
    (d / "R1").mkdir(parents=True)
    (d / "R1" / "a.shp").write_bytes(b"LODFile a.lod\r\n")
    return d


def test_a_link_to_a_file_outside_is_refused(tmp_path, capsys):
    d = _mod(tmp_path)
    secret = tmp_path / "secret.txt"
    secret.write_bytes(b"host-name-secret\n")
    try:
        (d / "R1" / "hostname").symlink_to(secret)
    except OSError:
        pytest.skip("this account may not make symbolic links")
    out = tmp_path / "mod.big"
    rc = main(["pack", str(d), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert f"{d / 'R1' / 'hostname'}: a symbolic link to {str(secret)!r}, outside {d}" in err, err
    assert not out.exists()


def test_a_link_to_a_file_inside_is_packed(tmp_path, capsys):
    d = _mod(tmp_path)
    (d / "R1" / "b.shp").symlink_to(d / "R1" / "a.shp")
    out = tmp_path / "mod.big"
    assert main(["pack", str(d), "-o", str(out)]) == 0
    assert main(["extract", str(out), "-o", str(tmp_path / "x")]) == 0
    assert (tmp_path / "x" / "R1" / "b.shp").read_bytes() == b"LODFile a.lod\r\n"
    assert not (tmp_path / "x" / "R1" / "b.shp").is_symlink()
