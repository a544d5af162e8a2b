"""skyroute.web (issue 23): the page's layers of one map, shared by the service and ``skyroute view``."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, InvalidInputError, default_map_path, load_city
from skyroute.serve import ServedMap
from skyroute.web import STATIC_DIR, MapLayers, layers, page


@pytest.fixture(scope="module")
def city_and_dec():
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=250.0)
    return city, skyroute.decompose(city.field, min_cell_m=8.0)


def test_map_layers_give_what_the_served_map_gives(city_and_dec):
    city, dec = city_and_dec
    ours, served = MapLayers("m", city, dec, name="Helsinki"), ServedMap("m", city, dec, name="Helsinki")
    assert ours.info() == served.info()
    assert ours.info()["buildings"] == len(city.buildings) and ours.info()["name"] == "Helsinki"
    assert ours.height_legend() == served.height_legend()
    assert ours.buildings() == served.buildings()
    assert ours.cells_compact() == served.cells_compact()
    assert len(ours.cells_compact()["zone"]) == len(dec)


def test_map_layers_of_a_field_without_buildings_table():
    field = skyroute.synthetic_city(n_buildings=4, size_m=150.0, seed=1)
    dec = skyroute.decompose(field, min_cell_m=6.0)
    proj = skyroute.LocalProjection.from_center(0.0, 0.0)
    geo = SimpleNamespace(
        field=field, extent=dec.extent, projection=proj, to_lonlat=proj.to_lonlat, to_local=proj.to_local
    )
    info = MapLayers("f", geo, dec, name="f").info()
    assert info["buildings"] == info["blocking_buildings"] == len(field)
    assert info["altitude_m"] is None and info["leaves"]["count"] == len(dec)
    legend = layers.map_height_legend(geo)
    assert legend[-1]["label"] == "unknown height"  # synthetic units carry no height
    with pytest.raises(InvalidInputError, match="no geographic reference"):
        MapLayers("f", SimpleNamespace(projection=None), dec, name="f")
    with pytest.raises(InvalidInputError, match="must be a Decomposition"):
        MapLayers("f", geo, np.zeros(3), name="f")  # type: ignore[arg-type]


def test_the_static_files_ship_with_the_web_package():
    for name in page.STATIC_FILES:
        assert (STATIC_DIR / name).is_file(), name
    assert STATIC_DIR.parent.name == "web"
    html = page.page_html({"mode": "file", "maps": []}, title="t", inline=True)
    assert "skyroute/web/static/vendor/maplibre-gl/LICENSE.txt" in html


def test_the_old_serve_paths_warn_and_resolve():
    from skyroute.serve import layers as old_layers
    from skyroute.serve import page as old_page

    with pytest.warns(DeprecationWarning, match="skyroute.web.layers"):
        assert old_layers.cells_compact is layers.cells_compact
    with pytest.warns(DeprecationWarning, match="skyroute.web.page"):
        assert old_page.file_page is page.file_page
    with pytest.raises(AttributeError):
        old_layers.MapLayers  # noqa: B018 - a new name is not offered at the old path
