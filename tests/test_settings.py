"""Tests of ugvplan.settings: one typed, frozen RegionSettings per region, region.json."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest
import yaml
from conftest import REPO

from ugvplan.errors import InputError
from ugvplan.models.dem_error import MemberSettings
from ugvplan.settings import (
    SETTINGS_VERSION,
    Mission,
    ObserverSettings,
    RegionSettings,
    TessellationSettings,
    job_blocks,
)
from ugvplan.workflow.config import check_config, check_storage

TEST_CONFIG = REPO / "config" / "test" / "config.yaml"


def settings_of(tmp_path: Path, change=None) -> RegionSettings:
    config = yaml.safe_load(TEST_CONFIG.read_text())
    if change:
        change(config["regions"]["tiny"])
    return check_config(config, REPO / "config" / "schema.yaml", base=REPO)["tiny"]


def test_settings_are_typed_frozen_and_complete(tmp_path: Path) -> None:
    s = settings_of(tmp_path)
    assert isinstance(s.member, MemberSettings) and s.member.corr_length_m == 5
    assert s.member.rmse_m == 0.3 and s.members == 4
    assert isinstance(s.tessellation, TessellationSettings)
    assert s.tessellation.region == (429380, 5150580, 429530, 5150730)
    assert s.tessellation.spacing_m == 10 and "GF" in s.tessellation.soil_classes
    assert isinstance(s.observers, ObserverSettings)
    assert s.observers.fixed == "tests/data/tiny_observers.csv"
    assert s.observers.candidates is None and s.observers.detection["model"] == "none"
    assert s.visibility.target_height_m == pytest.approx(1.83)  # the HMMWV's
    assert s.missions["across"] == Mission((429395.0, 5150595.0), ((429515.0, 5150715.0),))
    from ugvplan.evaluation.settings import EvaluationSettings

    assert EvaluationSettings.for_region(s).realizations == 30
    assert EvaluationSettings.for_region(s, realizations=3).seed == s.member.seed
    assert s.planner_options().exposure_weight == 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.members = 5  # type: ignore[misc]


def test_blocks_pass_as_plain_params_and_come_back_typed(tmp_path: Path) -> None:
    """What a rule passes (plain, so Snakemake tracks it) is what the job rebuilds."""
    s = settings_of(tmp_path)
    params = {name: s.block(name) for name in ("member", "tessellation", "observers")}
    params["visibility"] = s.block("visibility")
    params["planner"] = s.block("planner")
    params["members"] = [0, 1]
    json.dumps(params)  # plain
    job = job_blocks(params)
    assert job.member == s.member and job.tessellation == s.tessellation
    assert job.observers == s.observers and job.visibility == s.visibility
    assert job.planner == s.planner_options() and job.members == [0, 1]
    with pytest.raises(InputError, match=r"params.member: unknown key\(s\) \['rmse'\]"):
        job_blocks({"member": {"rmse": 1.0}})


def test_region_json_is_relative_and_reads_back_from_a_moved_folder(tmp_path: Path) -> None:
    s = settings_of(tmp_path)
    folder = tmp_path / "results" / "tiny"
    s.write(folder / "region.json")
    text = (folder / "region.json").read_text()
    data = json.loads(text)
    assert data["version"] == SETTINGS_VERSION

    def strings(v):
        if isinstance(v, dict):
            return [x for w in v.values() for x in strings(w)]
        if isinstance(v, list):
            return [x for w in v for x in strings(w)]
        return [v] if isinstance(v, str) else []

    assert not [v for v in strings(data) if v.startswith("/")]  # no absolute path
    assert (
        data["vehicle"] == "inputs/vehicle.yaml" and data["soil_table"] == "inputs/soil_table.csv"
    )
    assert (folder / "inputs" / "vehicle.yaml").read_bytes() == Path(s.vehicle).read_bytes()
    back = RegionSettings.read(folder / "region.json")
    assert back.member == s.member and back.tessellation == s.tessellation
    assert Path(back.vehicle) == folder / "inputs" / "vehicle.yaml"
    # moved: the copies move with it; the DEM is named relative to the folder
    moved = tmp_path / "elsewhere" / "deeper" / "tiny"
    shutil.copytree(folder, moved)
    again = RegionSettings.read(moved / "region.json")
    assert Path(again.vehicle) == moved / "inputs" / "vehicle.yaml"
    assert Path(again.vehicle).exists() and Path(again.soil_table).exists()


@pytest.mark.parametrize(
    "corrupt, message",
    [
        (lambda d: d.pop("member"), r"missing key\(s\) \['member'\]"),
        (lambda d: d.update(version=1), "settings version 1"),
        (lambda d: d["member"].update(sigma=2), r"member: unknown key\(s\) \['sigma'\]"),
    ],
)
def test_a_bad_region_json_is_a_clear_error(tmp_path: Path, corrupt, message: str) -> None:
    s = settings_of(tmp_path)
    path = tmp_path / "r" / "region.json"
    s.write(path)
    data = json.loads(path.read_text())
    corrupt(data)
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=message) as err:
        RegionSettings.read(path)
    assert str(path) in str(err.value) and "delete it" in str(err.value)


def test_a_missing_or_broken_region_json_says_what_to_do(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"no region\.json; run the workflow"):
        RegionSettings.read(tmp_path / "region.json")
    (tmp_path / "region.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        RegionSettings.read(tmp_path / "region.json")


def test_tiles_are_not_prepared_at_parse_time(tmp_path: Path, monkeypatch) -> None:
    """A DEM that needs preparing is checked on its header grid: nothing is written, no
    temporary folder is left, and the grid equals the prepared DEM's."""
    import tempfile

    from ugvplan.io.dem_prepare import prepare_dem, prepared_grid, resolve_sources
    from ugvplan.io.raster import read_dem

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    config = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    config["regions"] = {"bigtujunga": config["regions"]["bigtujunga"]}
    config["results"] = str(tmp_path / "results")
    s = check_config(config, REPO / "config" / "schema.yaml", base=REPO)["bigtujunga"]
    assert s.prepared and s.dem == str(tmp_path / "results" / "bigtujunga" / "dem.tif")
    assert list(tmp.iterdir()) == [] and not (tmp_path / "results").exists()
    sources = resolve_sources("data/geographic/tiles/*.tif", REPO)
    grid = prepared_grid(sources)
    prepare_dem(sources, tmp_path / "dem.tif")
    dem = read_dem(tmp_path / "dem.tif")
    assert grid.transform == dem.transform and grid.shape == dem.shape
    assert grid.crs.equals(dem.crs)


def test_the_schema_bounds_are_the_settings_bounds() -> None:
    """members and evaluation.realizations are bounded against runs of days, in the schema
    as in ugvplan.settings (which ugvplan evaluate --realizations reads)."""
    from ugvplan.settings import MAX_MEMBERS, MAX_REALIZATIONS

    region = yaml.safe_load((REPO / "config" / "schema.yaml").read_text())["$defs"]["region"]
    props = region["properties"]
    assert props["members"]["maximum"] == MAX_MEMBERS
    assert props["evaluation"]["properties"]["realizations"]["maximum"] == MAX_REALIZATIONS
    for key in (props["members"], props["evaluation"]["properties"]["realizations"]):
        assert f"at most {key['maximum']}: more would run for days" in key["description"]


def test_a_missions_file_is_refused_under_a_storage_provider(tmp_path: Path) -> None:
    check_storage({"tiny": settings_of(tmp_path)})  # the configured missions travel

    def with_file(region: dict) -> None:
        missions = tmp_path / "missions.csv"
        missions.write_text(
            "name,start_x,start_y,goal_x,goal_y\nm1,429400,5150600,429500,5150700\n"
        )
        region["missions_file"] = str(missions)

    with pytest.raises(InputError, match=r"regions\.tiny\.missions_file: .*shared file system"):
        check_storage({"tiny": settings_of(tmp_path, with_file)})
