"""A SPEC's paths that the system refuses outright (a name longer than NAME_MAX / PATH_MAX, a
NUL) are a SpecError naming the field, never an OSError from the path check (issue 28 item 7)."""

from __future__ import annotations

import pytest

from madview.qa.snapshot.spec import SpecError, load_spec

LONG = "a" * 5000  # past PATH_MAX (4096 on Linux) and NAME_MAX (255 almost everywhere)


@pytest.mark.parametrize(
    "ship", [LONG + ".shp", "R1/" + LONG + "/Kestrel.shp", "R1/" + "b/" * 3000 + "K.shp"]
)
def test_ship_path_too_long_is_a_spec_error(tmp_path, ship):
    spec = tmp_path / "spec.toml"
    spec.write_text(f'[[view]]\nname = "v"\nship = "{ship}"\nanim = "Wings_Open"\n')
    with pytest.raises(SpecError) as e:
        load_spec(spec)
    assert "view 1" in str(e.value) and "ship: no such file" in str(e.value)


def test_spec_path_too_long_is_a_spec_error(tmp_path):
    with pytest.raises(SpecError) as e:
        load_spec(tmp_path / (LONG + ".toml"))
    assert "cannot read" in str(e.value)
