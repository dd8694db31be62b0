"""A mesh cut down to nothing (issue 28 item 6): a .geo with no objects is a finding for
``check`` (GEO_NO_OBJECTS, and no CHECK_INTERNAL from the motion rules) and an empty picture
with one warning for ``render``, never exit 3."""

from __future__ import annotations

from madview.formats import geo as geo_fmt
from madview.qa.check import check_ship
from tests.check.shipfactory import ShipFactory


def _empty_mesh_ship(tmp_path):
    f = ShipFactory()
    full = f.build_geo()
    f.geo = geo_fmt.GeoFile([], full.materials, name=f.name)
    return f.write(tmp_path)


def test_reader_reports_a_mesh_without_objects():
    g = geo_fmt.read(geo_fmt.write(geo_fmt.GeoFile([], [])))
    assert [(f.code, f.offset) for f in g.findings] == [("GEO_NO_OBJECTS", 40)]


def test_check_of_a_ship_whose_lod0_mesh_has_no_objects(tmp_path):
    codes = [f.code for f in check_ship(str(_empty_mesh_ship(tmp_path)))]
    assert "CHECK_INTERNAL" not in codes  # the motion sizing of the clips ran on no vertices
    assert "GEO_NO_OBJECTS" in codes


def test_render_of_a_mesh_without_objects(tmp_path, cli):
    shp = _empty_mesh_ship(tmp_path)
    geo = shp.parent / "Moth" / "Rl0" / "LOD0" / "Moth.geo"
    for ship, out, extra in ((geo, "g.png", ()), (shp, "s.gif", ("--anim", "Wings_Open", "--frames", "3"))):
        rc, _out, err = cli("render", ship, "-o", tmp_path / out, "--size", "64x48", *extra)
        assert rc == 0, err
        assert "mesh has no objects: nothing to draw" in err
        assert (tmp_path / out).stat().st_size > 0
