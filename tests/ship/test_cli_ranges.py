"""Out-of-range --lod and --frames, and unknown --object names, are one-line errors (exit 2)."""

from madview.cli import main
from madview.resources import assets_dir

KESTREL = str(assets_dir() / "ships" / "R1" / "Kestrel.shp")
LANTERN = str(assets_dir() / "ships" / "R1" / "Lantern.shp")


def test_lod_out_of_range(capsys):
    assert main(["pose", KESTREL, "--lod", "7"]) == 2
    assert capsys.readouterr().err.strip() == "madview: --lod 7: Kestrel has LODs 0..1"
    assert main(["pose", LANTERN, "--lod", "-1"]) == 2
    assert "has only LOD 0" in capsys.readouterr().err
    assert main(["pose", KESTREL, "--lod", "1"]) == 0


def test_frames_below_one(tmp_path, capsys):
    out = tmp_path / "x.gif"
    assert main(["render", KESTREL, "--anim", "Wings_Open", "--frames", "0", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["madview: --frames 0: expected at least 1 frame"]
    assert not out.exists()


def test_pose_object_filter(capsys):
    import json

    from madview.cli import main

    kestrel = KESTREL
    assert main(["pose", kestrel, "--object", "Nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Nope" in err[0] and "Wing(1)" in err[0]
    assert main(["pose", kestrel, "--json", "--object", "Wing(1)"]) == 0
    line = json.loads(capsys.readouterr().out.splitlines()[0])
    assert [o["name"] for o in line["objects"]] == ["Wing(1)"]
