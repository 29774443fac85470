def test_an_unnamed_custom_crs_is_labelled_by_its_datum_and_projection() -> None:
    from pyproj import CRS

    from ugvplan.figures.common import crs_label

    albers = CRS.from_proj4(
        "+proj=aea +lat_0=23 +lon_0=-96 +lat_1=29.5 +lat_2=45.5 +datum=NAD83 +units=m"
    )
    assert crs_label(albers) != "unknown"
    assert "Albers" in crs_label(albers)
    assert crs_label(CRS.from_epsg(32611)) == "WGS 84 / UTM zone 11N"
