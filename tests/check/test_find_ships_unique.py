"""A ship named twice (a folder and a file in it) is checked once."""

from madview.qa.check import check_paths, find_ships
from madview.resources import assets_dir

R1 = assets_dir() / "ships" / "R1"


def test_a_ship_named_twice_is_checked_once():
    ships = find_ships([str(R1), str(R1 / "Kestrel.shp"), str(R1 / "." / "Kestrel.shp")])
    assert len(ships) == 4
    assert sorted(p.rsplit("/", 1)[-1] for p in ships) == [
        "Bastion.shp",
        "Halberd.shp",
        "Kestrel.shp",
        "Lantern.shp",
    ]
    once = check_paths([str(R1 / "Kestrel.shp")], jobs=1)
    twice = check_paths([str(R1 / "Kestrel.shp"), str(R1 / "Kestrel.shp")], jobs=1)
    assert [f.to_dict() for f in once] == [f.to_dict() for f in twice]
