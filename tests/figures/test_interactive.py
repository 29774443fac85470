"""The offline interactive maps: self-contained HTML (no network resource), the layers
embedded, and — in headless Chromium with networking off — drawn without a page error,
with a hyperpath link's popup open."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import computed_region

from ugvplan.figures.interactive import (
    leaflet_assets,
    render_html,
    warp_to_mercator,
    write_mission_map,
    write_region_map,
)

#: Where the browser test copies its screenshots too (optional; never results/).
SCREENSHOT_DIR = os.environ.get("UGVPLAN_SCREENSHOT_DIR")


@pytest.fixture(scope="module")
def region(tmp_path_factory, hmmwv, soils) -> Path:
    """A planned mission on the tests' small computed region (flat 60 m square, 10 m
    spacing), with a risk gradient, one sector observer and one all-round observer."""
    from ugvplan.io.cog import write_cell_rasters
    from ugvplan.io.files import write_table
    from ugvplan.io.raster import read_dem
    from ugvplan.plan.mission import plan_and_write, read_region
    from ugvplan.plan.planner import PlannerOptions
    from ugvplan.settings import Mission

    base = computed_region(tmp_path_factory.mktemp("region"), hmmwv, soils)
    data = read_region(base)
    plan_and_write(
        data,
        Mission(start=(500010.0, 4000010.0), goals=((500050.0, 4000050.0),)),
        hmmwv,
        PlannerOptions(),
        base / "plans" / "diag",
        extra={"region": "tiny", "mission": "diag", "vehicle": "HMMWV"},
    )
    cells = pd.read_parquet(base / "grid" / "cells.parquet")
    n = len(cells)
    write_cell_rasters(
        read_dem(base / "flat.tif"),
        cells,
        {
            "risk": np.linspace(0.0, 1.0, n),
            "speed": np.full(n, 20.0),
            "status": np.where(np.arange(n) % 5 == 0, 1, 0).astype(np.uint8),
        },
        base / "maps",
        spacing=10.0,
    )
    observers = pd.DataFrame(
        {
            "observer": [0, 1],
            "x": [500030.0, 499990.0],
            "y": [4000070.0, 4000030.0],
            "height_m": [2.0, 2.0],
            "max_range_m": [40.0, np.inf],
            "azimuth_deg": [180.0, 0.0],
            "fov_deg": [90.0, 360.0],
        }
    )
    write_table(observers, base / "observers.parquet")
    return base


def _mission(region: Path, out: Path) -> Path:
    write_mission_map(
        region / "plans" / "diag",
        region / "flat.tif",
        region / "grid" / "cells.parquet",
        out,
        links=region / "grid" / "links.parquet",
        observers=region / "observers.parquet",
        risk=region / "maps" / "risk.tif",
    )
    return out


def _region(region: Path, out: Path) -> Path:
    write_region_map(
        region / "flat.tif",
        region / "grid" / "cells.parquet",
        out,
        {k: region / "maps" / f"{k}.tif" for k in ("risk", "speed", "status")},
        links=region / "grid" / "links.parquet",
        observers=region / "observers.parquet",
        region="tiny",
    )
    return out


def _data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="map-data">(.*?)</script>', html, re.S)
    assert m, "no map data"
    return json.loads(m[1])


# A resource the page would load: a script's or image's src, a stylesheet's href, a CSS
# url(...), an @import.
RESOURCE = re.compile(
    r"""<(?:script|img|iframe|source|video|audio|embed)\b[^>]*\bsrc\s*=\s*["']?(?!data:)[^"'\s>]+"""
    r"""|<link\b[^>]*\bhref\s*=|\burl\(\s*["']?(?!data:|#)[^)"']+|@import""",
    re.I,
)


def test_the_mission_map_is_self_contained(region: Path, tmp_path: Path) -> None:
    html = _mission(region, tmp_path / "map.html").read_text()
    assert not re.findall(r"""\bsrc\s*=\s*["']?https?://""", html, re.I)
    assert not re.findall(r"<link\b", html, re.I)
    assert not re.findall(r"url\(\s*['\"]?https?:", html, re.I)
    # Leaflet's own files hold URLs only in comments, its SVG namespace and the link of
    # its attribution (a link, not a resource); the rest of the page holds none
    js, css = leaflet_assets()
    assert js in html and css in html
    assert not re.findall(r"https?://", html.replace(js, "").replace(css, ""))
    assert not RESOURCE.findall(html), RESOURCE.findall(html)[:3]
    assert "L.imageOverlay" in html and "Leaflet " in html and "BSD-2-Clause" in html
    assert [p.name for p in tmp_path.iterdir()] == ["map.html"]  # atomic: no part file


def test_the_mission_map_embeds_its_layers(region: Path, tmp_path: Path) -> None:
    data = _data(_mission(region, tmp_path / "map.html").read_text())
    names = [layer["name"] for layer in data["layers"]]
    for expected in (
        "Hyperpath links (P > 0)",
        "Most-likely route",
        "Baseline: fastest on C (every arc)",
        "Baseline: fastest on C + D (allowed arcs)",
        "Start",
        "Goal",
        "Observers",
        "Observer sectors",
    ):
        assert expected in names, (expected, names)
    assert [im["name"] for im in data["images"]] == ["Hillshade (DEM)", "Visibility risk (p_any)"]
    assert all(im["url"].startswith("data:image/png;base64,") for im in data["images"])
    links = next(la for la in data["layers"] if la["name"] == "Hyperpath links (P > 0)")
    feats = links["data"]["features"]
    props = feats[-1]["properties"]  # sorted by P: the likeliest last (drawn on top)
    assert {"P", "C_s", "D_s", "p_block", "p_seen", "cost_s", "label_s"} <= set(props)
    assert [f["properties"]["P"] for f in feats] == sorted(f["properties"]["P"] for f in feats)
    assert 0 < props["P"] <= 1 and props["label_s"] > 0
    lon, lat = feats[0]["geometry"]["coordinates"][0]
    assert -118 < lon < -116 and 36 < lat < 37  # UTM 11N (500 km, 4000 km) in lon/lat
    assert len(str(lon).split(".")[1]) <= 6
    sectors = next(la for la in data["layers"] if la["name"] == "Observer sectors")
    assert [f["properties"]["sector"] for f in sectors["data"]["features"]] == ["field of view"]
    (s, w), (n, e) = data["bounds"]
    assert s < lat < n and w < lon < e


def test_the_region_map_embeds_its_rasters(region: Path, tmp_path: Path) -> None:
    html = _region(region, tmp_path / "region.html").read_text()
    data = _data(html)
    assert [im["name"] for im in data["images"]] == [
        "Hillshade (DEM)",
        "Visibility risk (p_any)",
        "Undelayed speed (km/h)",
        "Passability",
    ]
    assert {"Observers", "Observer sectors", "Roads / trails"} - {
        la["name"] for la in data["layers"]
    } == {"Roads / trails"}  # the flat square has no road
    assert not RESOURCE.findall(html)


def test_leaflet_is_inlined_with_its_images() -> None:
    js, css = leaflet_assets()
    assert js.startswith("/* @preserve\n * Leaflet 1.9.4")
    assert "url(images/" not in css
    assert css.count("url(data:image/png;base64,") == 3  # layers, layers-2x, marker-icon


def test_a_label_cannot_end_the_data_script() -> None:
    spec = {
        "title": "a</script><b>",
        "subtitle": [],
        "bounds": [[0, 0], [1, 1]],
        "images": [],
        "layers": [],
        "legend": [],
        "test_layer": "",
    }
    html = render_html(spec)
    assert html.count("</script>") == html.count("<script")
    assert "<title>a&lt;/script&gt;&lt;b&gt;</title>" in html
    assert _data(html)["title"] == "a</script><b>"


def test_the_warp_keeps_the_raster_where_it_is() -> None:
    from affine import Affine

    values = np.arange(12.0).reshape(3, 4)
    warped, ((s, w), (n, e)) = warp_to_mercator(
        values, Affine(10, 0, 500000, 0, -10, 4000030), "EPSG:32611", 40
    )
    assert warped.shape[1] >= 4 and np.nanmax(warped) == 11 and np.nanmin(warped) == 0
    from pyproj import Transformer

    lon, lat = Transformer.from_crs(32611, 4326, always_xy=True).transform(500020, 4000015)
    assert s < lat < n and w < lon < e
    assert (n - s) * 111e3 == pytest.approx(30, rel=0.1)


# ----------------------------------------------------------------------------- browser
def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _browse(html: Path, *args: str, timeout: float = 90.0) -> subprocess.CompletedProcess[str]:
    """Headless Chromium on a file, networking off (every request goes to a closed proxy
    port), bounded in time."""
    browser = _chromium()
    assert browser is not None
    profile = html.parent / f".chromium-{html.stem}"
    cmd = [
        browser,
        "--headless",
        "--disable-gpu",
        "--no-sandbox",
        "--no-first-run",
        "--disable-extensions",
        "--disable-background-networking",
        "--disable-sync",
        "--proxy-server=127.0.0.1:9",
        "--proxy-bypass-list=<-loopback>",
        f"--user-data-dir={profile}",
        "--window-size=1200,800",
        "--virtual-time-budget=5000",
        *args,
    ]
    # its own process group: on a timeout the browser's helper processes, which hold the
    # output pipes open, are killed with it (a plain kill would leave communicate waiting)
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"chromium did not finish within {timeout:g} s: {' '.join(cmd)}")
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


needs_chromium = pytest.mark.skipif(
    _chromium() is None,
    reason="chromium is not installed (apt-get install chromium); the browser test needs it",
)


@needs_chromium
@pytest.mark.parametrize("kind", ["mission", "region"])
def test_the_map_opens_offline_in_a_browser(region: Path, tmp_path: Path, kind: str) -> None:
    html = (_mission if kind == "mission" else _region)(region, tmp_path / f"{kind}.html")
    proc = _browse(html, "--dump-dom", f"{html.as_uri()}#test")
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    errors = re.search(r'<pre id="page-errors">(.*?)</pre>', dom, re.S)
    assert errors is not None and errors[1] == "", errors
    found = re.search(r'<pre id="test-report">(.*?)</pre>', dom, re.S)
    assert found and found[1], "the page wrote no test report (its script did not run)"
    report = json.loads(found[1].replace("&gt;", ">").replace("&lt;", "<").replace("&amp;", "&"))
    assert report["errors"] == []
    assert report["images"] >= 2
    assert "leaflet-control-layers" in dom and "leaflet-control-scale" in dom
    assert "ugv-legend" in dom
    if kind == "mission":
        assert {"Hyperpath links (P > 0)", "Most-likely route", "Start", "Goal"} <= set(
            report["shown"]
        )
        assert report["popup"].startswith("Hyperpath links (P > 0)")
        assert "P: probability the link is driven" in report["popup"]
        assert "leaflet-popup-content" in dom and "label u" in dom
        # the hyperpath's links are drawn as SVG paths
        assert dom.count("leaflet-interactive") > 10
    else:
        assert report["popup"].startswith("Observers") and "range (m)" in report["popup"]

    shot = tmp_path / f"{kind}.png"
    proc = _browse(html, f"--screenshot={shot}", html.as_uri())
    assert proc.returncode == 0 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    print(f"screenshot of the {kind} map: {shot}")
    if SCREENSHOT_DIR:
        Path(SCREENSHOT_DIR).mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, Path(SCREENSHOT_DIR) / shot.name)
