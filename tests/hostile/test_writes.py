"""No write outside what the user named: 'view --screenshot' never overwrites unasked and never
follows a symbolic link; 'extract' checks each folder before creating it."""

from __future__ import annotations

import os

import pytest

from madview.formats.big import write_archive

SHIP = "assets/ships/R1/Kestrel.shp"
PNG = b"\x89PNG\r\n\x1a\n"


def _view(cli, display, shot, *extra):
    env = {"DISPLAY": display} if display else {"DISPLAY": ""}
    return cli(
        "view",
        SHIP,
        "--exit-after",
        "0.1",
        "--size",
        "320x200",
        "--screenshot",
        shot,
        *extra,
        env=env,
        cwd=os.getcwd(),
        timeout=180,
    )


def test_screenshot_refuses_an_existing_file_before_the_window(tmp_path, cli):
    shot = tmp_path / "shot.png"
    shot.write_bytes(b"mine")
    rc, out, err = _view(cli, None, shot)  # no display needed: refused first
    assert rc == 2 and "exists" in err and "--force" in err and err.count("\n") == 1, err
    assert shot.read_bytes() == b"mine"


@pytest.mark.parametrize("dangling", [False, True])
def test_screenshot_never_follows_a_link(tmp_path, cli, dangling):
    target = tmp_path / "elsewhere.png"
    if not dangling:
        target.write_bytes(b"precious")
    link = tmp_path / "shot.png"
    link.symlink_to(target)
    rc, out, err = _view(cli, None, link)
    assert rc == 2 and "symbolic link" in err, err
    assert link.is_symlink()
    assert (target.read_bytes() == b"precious") if not dangling else not target.exists()


def test_screenshot_writes_new_and_force_replaces_the_link_not_its_target(tmp_path, cli, xdisplay):
    new = tmp_path / "new.png"
    rc, out, err = _view(cli, xdisplay, new)
    assert rc == 0, err
    assert new.read_bytes().startswith(PNG)
    target = tmp_path / "elsewhere.png"
    target.write_bytes(b"precious")
    link = tmp_path / "shot.png"
    link.symlink_to(target)
    rc, out, err = _view(cli, xdisplay, link, "--force")
    assert rc == 0, err
    assert not link.is_symlink() and link.read_bytes().startswith(PNG)
    assert target.read_bytes() == b"precious"


def test_screenshot_into_a_missing_folder_is_refused(tmp_path, cli):
    rc, out, err = _view(cli, None, tmp_path / "no" / "such" / "shot.png")
    assert rc == 2 and "does not exist" in err
    assert not (tmp_path / "no").exists()


def test_extract_checks_each_folder_before_creating_it(tmp_path, cli):
    arc = tmp_path / "mod.big"
    arc.write_bytes(write_archive([("R1\\Sub\\Deep\\a.shp", b"LODFile a.lod\n"), ("R1\\top.txt", b"x")]))
    outside = tmp_path / "outside"
    outside.mkdir()
    out = tmp_path / "OUT"
    out.mkdir()
    (out / "R1").symlink_to(outside, target_is_directory=True)
    rc, stdout, err = cli("extract", arc, "-o", out)
    assert rc == 1, err
    assert "leads outside" in err
    assert list(outside.iterdir()) == []  # no folder and no file made at the link's target


def test_extract_to_a_dangling_link_is_one_line(tmp_path, cli):
    arc = tmp_path / "mod.big"
    arc.write_bytes(write_archive([("R1\\a.txt", b"x")]))
    link = tmp_path / "OUT"
    link.symlink_to(tmp_path / "gone")
    rc, stdout, err = cli("extract", arc, "-o", link)
    assert rc == 2 and "does not exist" in err and err.count("\n") == 1, err
    assert not (tmp_path / "gone").exists()


# ---------------------------------------------------------------------------- one policy for every writer


def _writers(tmp_path):
    """(what, write(target, force)) for each library writer, each writing one named file."""
    import numpy as np

    from madview.formats.bigpack import pack
    from madview.render.capture import write_png
    from madview.safefile import write_files, write_new

    data = tmp_path / "data"
    (data / "R1").mkdir(parents=True, exist_ok=True)
    (data / "R1" / "a.txt").write_bytes(b"x")
    img = np.zeros((4, 4, 3), np.uint8)
    return [
        ("render", lambda t, force: write_png(t, img, force=force)),
        ("pack", lambda t, force: pack(data, t, compress="none", force=force)),
        ("write_files", lambda t, force: write_files({t: b"new"}, force)),
        ("write_new", lambda t, force: write_new(t, b"new", force)),
    ]


@pytest.mark.parametrize("dangling", [False, True])
def test_every_writer_refuses_a_taken_name_with_one_message(tmp_path, dangling):
    from madview.safefile import OutputExistsError

    for what, write in _writers(tmp_path):
        target = tmp_path / f"elsewhere-{what}"
        if not dangling:
            target.write_bytes(b"precious")
        link = tmp_path / f"{what}.png"
        link.symlink_to(target)
        with pytest.raises(OutputExistsError) as e:
            write(link, False)
        assert str(e.value) == f"{link} (a symbolic link) already exists; use --force to overwrite", what
        write(link, True)  # --force replaces the link, never writes through it
        assert not link.is_symlink() and link.stat().st_size > 0, what
        assert (target.read_bytes() == b"precious") if not dangling else not os.path.lexists(target), what
        # a plain file: the same words
        with pytest.raises(OutputExistsError, match=rf"^{link} already exists; use --force to overwrite$"):
            write(link, False)


def test_every_writer_refuses_a_folder_and_a_missing_folder_alike(tmp_path):
    from madview.errors import UsageError

    for what, write in _writers(tmp_path):
        folder = tmp_path / f"dir-{what}.png"
        folder.mkdir()
        with pytest.raises(UsageError, match=rf"^{folder} is a folder; cannot write a file there$"):
            write(folder, True)
        missing = tmp_path / "no" / f"{what}.png"
        with pytest.raises(UsageError, match="the folder .* does not exist"):
            write(missing, True)
        assert not (tmp_path / "no").exists(), what


def test_several_taken_names_are_counted(tmp_path):
    from madview.safefile import OutputExistsError, write_files

    names = [tmp_path / f"{i}.bin" for i in range(3)]
    for p in names[1:]:
        p.write_bytes(b"mine")
    with pytest.raises(OutputExistsError, match=r"1.bin already exists \(and 1 more\); use --force"):
        write_files(dict.fromkeys(names, b"new"))
    assert not names[0].exists() and [p.read_bytes() for p in names[1:]] == [b"mine"] * 2  # nothing written
