import numpy as np
import pandas as pd


def test_an_unnamed_custom_crs_is_labelled_by_its_datum_and_projection() -> None:
    from pyproj import CRS

    from ugvplan.figures.common import crs_label

    albers = CRS.from_proj4(
        "+proj=aea +lat_0=23 +lon_0=-96 +lat_1=29.5 +lat_2=45.5 +datum=NAD83 +units=m"
    )
    assert crs_label(albers) != "unknown"
    assert "Albers" in crs_label(albers)
    assert crs_label(CRS.from_epsg(32611)) == "WGS 84 / UTM zone 11N"


# --------------------------------------------------------------------------- route profiles
_PNG = b"\x89PNG\r\n\x1a\n"


def _profile(n: int, slope: float) -> pd.DataFrame:
    d = np.linspace(0.0, 100.0, n)
    seg = np.append(np.full(n - 1, 0.5), np.nan)
    return pd.DataFrame(
        {
            "distance_m": d,
            "elevation_m": 200.0 + slope * d / 100,
            "slope_pct": np.append(np.full(n - 1, slope), np.nan),
            "speed_mps": 10 * seg,
            "p_block": 0.1 * seg,
            "p": seg,
            "time_s": d / 5.0,
        }
    )


def test_the_profile_figure_is_written(tmp_path) -> None:
    profiles = {"most_likely_route": _profile(9, 4.0), "fastest_C": _profile(5, -2.0)}
    from ugvplan.figures.profile import profile_figure

    profile_figure(profiles, tmp_path / "profile.png")
    assert (tmp_path / "profile.png").read_bytes()[:8] == _PNG
    assert [p.name for p in tmp_path.iterdir()] == ["profile.png"]


def test_a_plan_without_routes_still_gets_its_figure(tmp_path) -> None:
    from ugvplan.figures.profile import profile_figure

    profile_figure({}, tmp_path / "profile.png")
    assert (tmp_path / "profile.png").read_bytes()[:8] == _PNG
