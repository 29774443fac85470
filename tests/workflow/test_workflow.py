"""End-to-end workflow run on the tiny test config, incremental re-runs, config errors."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pyogrio
import pytest
import yaml
from conftest import REPO

from ugvplan.evaluation.evaluate import STRATEGIES

SNAKEMAKE = Path(sys.executable).parent / "snakemake"
TEST_CONFIG = REPO / "config" / "test" / "config.yaml"

pytestmark = pytest.mark.workflow


def snakemake(workdir: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    cmd = [
        str(SNAKEMAKE),
        "--snakefile",
        str(REPO / "Snakefile"),
        "--directory",
        str(workdir),
        "--configfile",
        str(workdir / "config.yaml"),
        "--replace-workflow-config",
        "--cores",
        "2",
        *args,
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}")
    return proc


def planned_jobs(proc: subprocess.CompletedProcess) -> dict[str, int]:
    """Job counts of a dry run (the 'Job stats' table)."""
    text = proc.stdout + proc.stderr
    if "Nothing to be done" in text:
        return {}
    block = text.split("Job stats:")[1]
    counts = dict(re.findall(r"^(\w+)\s+(\d+)\s*$", block, flags=re.M))
    counts.pop("total", None)
    counts.pop("all", None)
    return {k: int(v) for k, v in counts.items()}


def write_config(workdir: Path, config: dict) -> None:
    (workdir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))


def base_config() -> dict:
    config = yaml.safe_load(TEST_CONFIG.read_text())
    region = config["regions"]["tiny"]
    region["dem"] = str(REPO / region["dem"])
    region["observers"]["file"] = str(REPO / region["observers"]["file"])
    return config


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A completed run of the test config (shared by the tests of this module)."""
    workdir = tmp_path_factory.mktemp("workflow")
    write_config(workdir, base_config())
    snakemake(workdir)
    return workdir


def test_every_output_exists_and_is_well_formed(run_dir: Path) -> None:
    res = run_dir / "results" / "tiny"
    cells = gpd.read_parquet(res / "grid" / "cells.parquet")
    assert cells.crs.to_epsg() == 26915
    assert len(cells) > 100
    risk = pd.read_parquet(res / "risk.parquet")
    assert len(risk) == len(cells)
    assert (risk["n_members"] == 4).all()
    assert ((risk["p_mean"] <= risk["R"] + 1e-12) & (risk["R"] <= 1)).all()
    costs = pd.read_parquet(res / "maneuver_costs.parquet")
    pooled = ["C_s", "D_s", "p_block", "n_inf", "limit", "nogo"]
    per_state = [f"{k}_{state}{u}" for k, u in (("C", "_s"), ("D", "_s"), ("p_block", ""),
                 ("mean", "_s"), ("n_inf", ""), ("limit", ""), ("nogo", ""))
                 for state in ("dry", "wet")]  # fmt: skip
    assert sorted(costs.columns) == sorted(["maneuver", *pooled, *per_state])
    assert not costs[["C_s", "D_s", "p_block"]].isna().any().any()
    # pooled at planner.wet_probability = 0.5: the mean of the states' blocking shares
    np.testing.assert_allclose(
        costs["p_block"], 0.5 * (costs["p_block_dry"] + costs["p_block_wet"]), atol=1e-6
    )
    assert (costs["C_s"] <= np.minimum(costs["C_dry_s"], costs["C_wet_s"])).all()
    assert (costs["C_s"] > 0).all() and costs["p_block"].between(0, 1).all()
    assert costs["C_s"].dtype == np.float32  # compact columns
    partials = sorted((res / "members").glob("b*/partial.parquet"))
    assert len(partials) == 2 and not list((res / "members").glob("b*/times.parquet"))

    plan = res / "plans" / "across"
    hp = pd.read_parquet(plan / "hyperpath.parquet")
    into_goal = hp[hp["kind"] == "arrive"]["P"].sum()
    out_of_start = hp[hp["kind"] == "depart"]["P"].sum()
    assert into_goal == pytest.approx(1.0, abs=1e-9)
    assert out_of_start == pytest.approx(1.0, abs=1e-9)
    assert (hp.loc[hp["P"] > 0, "accepted"]).all()
    summary = json.loads((plan / "summary.json").read_text())
    for key in ("sf_cost", "strategy", "most_likely_route", "baselines", "tradeoff", "planner"):
        assert key in summary
    st = summary["strategy"]
    fastest = summary["baselines"]["fastest_C"]
    # The fastest path on C is a lower bound of the strategy's undelayed time, and the
    # objective adds the waits and the price of exposure to it.
    assert fastest["time_s"] <= st["expected_time_s"] + 1e-9 <= summary["sf_cost"] + 1e-9
    assert 0 < summary["most_likely_route"]["probability"] <= 1
    assert summary["tradeoff"][0]["exposure_weight"] == 0.0
    assert summary["planner"]["risk_model"] == "exposure"

    layers = {name for name, _ in pyogrio.list_layers(plan / "hyperpath.gpkg")}
    assert {"hyperpath_links", "most_likely_route", "alternatives", "start", "goal"} <= layers
    assert {"fastest_C", "fastest_C_allowed", "fastest_C_plus_D"} <= layers
    links = gpd.read_file(plan / "hyperpath.gpkg", layer="hyperpath_links")
    assert links.crs.to_epsg() == 26915
    assert (links["P"] > 0).all() and (links["P"] <= 1 + 1e-12).all()

    evaluation = json.loads((plan / "evaluation.json").read_text())
    assert set(evaluation) == {
        "realizations", "seed", "stream", "truth", "last_resort", "settings", "strategies",
        "tradeoff_heldout",
    }  # fmt: skip
    assert evaluation["stream"] == "test" and evaluation["truth"] == "the plan's own models"
    assert set(evaluation["strategies"]) == set(STRATEGIES)
    paired = evaluation["strategies"]["hyperpath_adaptive"]["paired"]
    assert set(paired) == {"fastest_C", "priced_route"}
    held = evaluation["tradeoff_heldout"]
    assert held["stream"] == "validation" and len(held["points"]) >= 2
    assert any(not p["dominated"] for p in held["points"]) and held["in_sample"]
    runs = pd.read_parquet(plan / "evaluation.parquet")
    assert len(runs) == evaluation["realizations"] * len(STRATEGIES)

    for png in [
        plan / "map.png",
        plan / "tradeoff.png",
        plan / "profile.png",
        plan / "evaluation.png",
        *(
            res / "maps" / f"{n}.png"
            for n in ("risk", "time", "delay", "impassable", "convergence")
        ),
    ]:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
    assert (res / "layers.gpkg").stat().st_size > 0
    for html in (plan / "map.html", res / "maps" / "region.html"):
        text = html.read_text()
        assert text.startswith("<!DOCTYPE html>") and 'id="map-data"' in text, html
    assert (res / "benchmarks" / "visibility_b0.tsv").exists()
    assert "observer" in (res / "logs" / "visibility_b0.log").read_text()


def test_nothing_to_do_after_a_complete_run(run_dir: Path) -> None:
    assert planned_jobs(snakemake(run_dir, "-n")) == {}


def _job_files(proc: subprocess.CompletedProcess, kind: str) -> set[str]:
    """The ``input:`` or ``output:`` files of every job a dry run lists."""
    lines = re.findall(rf"^\s+{kind}: (.*)$", proc.stdout + proc.stderr, flags=re.M)
    return {f for line in lines for f in line.split(", ")}


def test_every_output_is_a_target(run_dir: Path) -> None:
    """Snakemake rebuilds a deleted file only when a job that runs needs it (an input of
    an up-to-date job is not rebuilt): every output of every job is an input of `all`."""
    proc = snakemake(run_dir, "-n", "--forceall")
    text = proc.stdout + proc.stderr
    targets = set(
        re.search(r"^(?:local)?rule all:\n\s+input: (.*)$", text, flags=re.M)[1].split(", ")
    )
    outputs = _job_files(proc, "output")
    assert "results/tiny/plans/across/evaluation.png" in outputs
    assert outputs - targets == set()


def test_a_deleted_output_is_rebuilt(run_dir: Path) -> None:
    """A deleted file is rebuilt; the job rebuilding it removes what a killed writer of
    the same file left (a hidden part file of a process no longer running)."""
    plan = run_dir / "results" / "tiny" / "plans" / "across"
    for name in ("evaluation.png", "routes.gpx"):
        (plan / name).unlink()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    leftovers = [plan / f".routes.part{dead.pid}.gpx", plan / f".evaluation.part{dead.pid}.png"]
    for leftover in leftovers:
        leftover.write_text("half a file")
    assert planned_jobs(snakemake(run_dir, "-n")) == {
        "plan": 1,
        "evaluate": 1,
        "interactive_map": 1,
        "missions_table": 1,
    }
    snakemake(run_dir)
    assert (plan / "evaluation.png").exists() and (plan / "routes.gpx").exists()
    assert not [p for p in leftovers if p.exists()]
    assert planned_jobs(snakemake(run_dir, "-n")) == {}


def test_a_removed_mission_is_reported_and_cleaned(run_dir: Path) -> None:
    """A plan folder of a mission no longer configured: one warning line at parse time
    naming it and the command; `ugvplan clean` removes it (and nothing else)."""
    import os

    region = run_dir / "results" / "tiny"
    stale = region / "plans" / "removed"
    stale.mkdir()
    (stale / "summary.json").write_text("{}\n")
    past = (region / "missions.csv").stat().st_mtime - 60
    os.utime(stale, (past, past))
    proc = snakemake(run_dir, "-n")
    lines = [line for line in proc.stderr.splitlines() if "removed/" in line]
    assert lines == [
        "warning: results/tiny/plans: 1 folder(s) of missions no longer in regions.tiny "
        "(config or missions file): removed/; once this run has written missions.csv, "
        "remove them with `ugvplan clean results/tiny` (--dry-run to list)"
    ]
    ugvplan = Path(sys.executable).parent / "ugvplan"
    before = sorted(p for p in region.rglob("*") if stale not in (p, *p.parents))
    done = subprocess.run(
        [str(ugvplan), "clean", "results/tiny"], capture_output=True, text=True, cwd=run_dir
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["removed results/tiny/plans/removed/"]
    assert not stale.exists() and sorted(region.rglob("*")) == before
    assert "removed/" not in snakemake(run_dir, "-n").stderr


FULL_DISK = """
import errno, os
if os.environ.get("UGVPLAN_TEST_FULL_DISK"):
    import pandas

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    pandas.DataFrame.to_csv = full
"""


def test_a_full_disk_in_a_job_is_one_line(run_dir: Path, tmp_path: Path, monkeypatch) -> None:
    """A job whose writer meets a full disk (simulated: missions.csv's to_csv raises
    ENOSPC, through a sitecustomize) fails with one line naming the file and the fix, no
    traceback, and no partial file; with space again the next run writes it."""
    (tmp_path / "sitecustomize.py").write_text(FULL_DISK)
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    monkeypatch.setenv("UGVPLAN_TEST_FULL_DISK", "1")
    table = run_dir / "results" / "tiny" / "missions.csv"
    table.unlink()
    proc = snakemake(run_dir, check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0
    errors = [line for line in out.splitlines() if line.startswith("ugvplan: error:")]
    assert len(errors) == 1, out[-3000:]
    assert re.fullmatch(
        r"ugvplan: error: results/tiny/missions.csv: the disk is full \(No space left on "
        r"device; \d+ MB free\); free space and re-run",
        errors[0],
    ), errors[0]
    assert "Traceback" not in out
    log = (run_dir / "results" / "tiny" / "logs" / "missions_table.log").read_text()
    assert errors[0].removeprefix("ugvplan: error: ") in log and "Traceback" not in log
    assert not table.exists() and not list(table.parent.glob(".missions*"))
    monkeypatch.delenv("UGVPLAN_TEST_FULL_DISK")
    assert planned_jobs(snakemake(run_dir, "-n")) == {"missions_table": 1}
    snakemake(run_dir)
    assert table.exists()


def _dry_run_with(run_dir: Path, change) -> dict[str, int]:
    config = base_config()
    change(config["regions"]["tiny"])
    write_config(run_dir, config)
    try:
        return planned_jobs(snakemake(run_dir, "-n"))
    finally:
        write_config(run_dir, base_config())


def test_changing_a_mission_replans_only(run_dir: Path) -> None:
    def change(region):
        region["missions"]["across"]["goal"] = [429505, 5150700]

    assert _dry_run_with(run_dir, change) == {
        "plan": 1,
        "evaluate": 1,
        "interactive_map": 1,
        "missions_table": 1,
    }


def test_changing_observers_recomputes_visibility_not_times(run_dir: Path) -> None:
    def change(region):
        region["observers"]["height_m"] = 3.0  # default height (file rows carry their own)
        region["observers"].pop("file")
        region["observers"].update(auto="grid", count=3)

    jobs = _dry_run_with(run_dir, change)
    assert jobs.get("visibility") == 2 and jobs.get("aggregate_risk") == 1
    assert jobs.get("plan") == 1 and jobs.get("evaluate") == 1
    # risk is joined at the plan step: the travel times and C / D are not touched
    assert "travel_times" not in jobs and "aggregate_costs" not in jobs
    assert "tessellate" not in jobs


def test_changing_the_vehicle_recomputes_times_not_visibility(run_dir: Path, tmp_path) -> None:
    vehicle = tmp_path / "heavier.yaml"
    text = (REPO / "config" / "vehicles" / "hmmwv.yaml").read_text()
    assert "mass_kg: 2359 " in text
    vehicle.write_text(text.replace("mass_kg: 2359 ", "mass_kg: 2600 "))

    def change(region):
        region["vehicle"] = str(vehicle)

    jobs = _dry_run_with(run_dir, change)
    assert jobs == {
        "travel_times": 2,
        "aggregate_costs": 1,
        "plan": 1,
        "region_maps": 1,
        "region_settings": 1,
        "evaluate": 1,
        "interactive_map": 1,
        "region_interactive_map": 1,
        "missions_table": 1,
    }


def test_a_taller_vehicle_is_seen_from_farther(run_dir: Path, tmp_path) -> None:
    vehicle = tmp_path / "taller.yaml"
    text = (REPO / "config" / "vehicles" / "hmmwv.yaml").read_text()
    vehicle.write_text(text.replace("height_m: 1.83 ", "height_m: 2.50 "))

    def change(region):
        region["vehicle"] = str(vehicle)

    jobs = _dry_run_with(run_dir, change)
    assert jobs.get("visibility") == 2 and jobs.get("travel_times") == 2


def test_editing_soil_coefficients_recomputes_times_not_visibility(run_dir, tmp_path) -> None:
    table = tmp_path / "soils.csv"
    text = (REPO / "config" / "soils" / "uscs.csv").read_text()
    assert "0.60,0.04,0.45,0.07" in text  # GF
    table.write_text(text.replace("0.60,0.04,0.45,0.07", "0.60,0.04,0.40,0.08"))

    def change(region):
        region["soil"]["table"] = str(table)

    jobs = _dry_run_with(run_dir, change)
    assert jobs.get("travel_times") == 2 and jobs.get("aggregate_costs") == 1
    assert "visibility" not in jobs and "aggregate_risk" not in jobs


def test_more_members_compute_only_the_new_ones(run_dir: Path) -> None:
    def change(region):
        region["members"] = 6

    jobs = _dry_run_with(run_dir, change)
    assert jobs.get("visibility") == 1 and jobs.get("travel_times") == 1
    assert jobs.get("aggregate_risk") == 1 and jobs.get("aggregate_costs") == 1
    assert "tessellate" not in jobs


def test_per_region_target_runs_only_that_region(tmp_path: Path) -> None:
    config = base_config()
    config["regions"]["other"] = yaml.safe_load(yaml.safe_dump(config["regions"]["tiny"]))
    write_config(tmp_path, config)
    everything = planned_jobs(snakemake(tmp_path, "-n"))
    one = planned_jobs(snakemake(tmp_path, "-n", "results/other/plans/across/summary.json"))
    assert everything["tessellate"] == 2 and everything["plan"] == 2
    assert everything["evaluate"] == 2
    assert one == {
        "tessellate": 1,
        "observers": 1,
        "visibility": 2,
        "travel_times": 2,
        "aggregate_risk": 1,
        "aggregate_costs": 1,
        "plan": 1,
    }


def _listing(folder: Path, skip: Path) -> dict[str, tuple[int, int]]:
    """Every file and folder under ``folder`` (but ``.snakemake/`` and ``skip``), a file
    with its size and modification time."""
    found = {}
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if rel.parts[0] == ".snakemake" or path == skip or skip in path.parents:
            continue
        st = path.lstat()
        found[str(rel)] = (st.st_size, st.st_mtime_ns) if path.is_file() else (0, 0)
    return found


@pytest.mark.long
def test_a_results_folder_with_shell_characters_is_only_a_name(tmp_path: Path) -> None:
    """No rule hands a path to a shell: a ``results:`` folder with a space, a quote and
    ``$(...)`` gets the outputs, and nothing else in the working directory changes (no
    PWNED file, the decoy folders whose names a split path would hit are untouched)."""
    results = tmp_path / "tmp" / "my res'ults $(touch PWNED)"
    for decoy in ("tmp/my", "tmp/res'ults", "tmp/decoy"):
        (tmp_path / decoy).mkdir(parents=True)
        (tmp_path / decoy / "keep.txt").write_text("keep me\n")
    config = base_config()
    config["results"] = "tmp/my res'ults $(touch PWNED)"
    write_config(tmp_path, config)
    before = _listing(tmp_path, results)
    snakemake(tmp_path)
    assert (results / "tiny" / "missions.csv").exists()
    assert (results / "tiny" / "plans" / "across" / "evaluation.png").exists()
    assert _listing(tmp_path, results) == before
    assert not list(tmp_path.rglob("PWNED")) and not (REPO / "PWNED").exists()
    for decoy in ("tmp/my", "tmp/res'ults", "tmp/decoy"):
        assert (tmp_path / decoy / "keep.txt").read_text() == "keep me\n"
    assert planned_jobs(snakemake(tmp_path, "-n")) == {}


def test_a_results_name_with_braces_is_refused(tmp_path: Path) -> None:
    from ugvplan.errors import InputError
    from ugvplan.workflow.config import check_schema

    for bad, message in (("out/{region}", "{ or }"), ("", "should be non-empty")):
        config = base_config()
        config["results"] = bad
        with pytest.raises(InputError, match=r"^config: results: ") as err:
            check_schema(config, REPO / "config" / "schema.yaml")
        assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda r: r.update(spacng_m=10), "unknown key 'spacng_m' (did you mean 'spacing_m'?)"),
        (
            lambda r: r.update(dem="/nonexistent/dem.tif"),
            "regions.tiny.dem: /nonexistent/dem.tif: DEM file not found",
        ),
        (
            lambda r: r["missions"]["across"].update(start=[429000, 5150595]),
            "regions.tiny.missions.across.start",
        ),
        (lambda r: r["soil"].update({"class": "XYZ"}), "unknown soil class 'XYZ'"),
        (lambda r: r["dem_error"].update(rmse_m=-1), "regions.tiny.dem_error.rmse_m"),
        (
            lambda r: r["missions"]["across"].update(start=[429381, 5150581]),
            "outside the tessellated region",
        ),
        (lambda r: r["soil"].update({"class": "W"}), "impassable cell"),
        (lambda r: r.update(planner={"exposure_weight": -1}), "planner.exposure_weight"),
        (lambda r: r.update(planner={"tradeoff_weights": [1, 2]}), "must contain 0"),
        (lambda r: r.update(planner={"max_block_probability": 0}), "max_block_probability"),
        (lambda r: r.update(evaluation={"realizations": -1}), "evaluation.realizations"),
        (lambda r: r.update(evaluation={"wet_probability": 2}), "evaluation.wet_probability"),
        (lambda r: r.update(speed_model={"tau": 2}), "speed_model.tau"),
        (
            lambda r: r["observers"].update(detection={"model": "logistic", "d50_m": 0}),
            "observers.detection.d50_m",
        ),
    ],
)
def test_config_errors_stop_before_any_job(tmp_path: Path, change, message: str) -> None:
    config = base_config()
    change(config["regions"]["tiny"])
    write_config(tmp_path, config)
    proc = snakemake(tmp_path, "-n", check=False)
    assert proc.returncode != 0
    assert message in proc.stdout + proc.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_results_folder_is_one_line_before_any_job(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    config = base_config()
    config["results"] = "locked/results"
    write_config(tmp_path, config)
    locked.chmod(0o555)
    try:
        proc = snakemake(tmp_path, "-n", check=False)
    finally:
        locked.chmod(0o755)
    assert proc.returncode != 0
    message = (
        f"config: results: locked/results (to be created in {locked}): the folder is not "
        "writable; make it writable"
    )
    assert message in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    assert not (locked / "results").exists()


def test_the_results_folder_is_checked_for_writing(tmp_path: Path, monkeypatch) -> None:
    """check_results_folder with os.access saying no (the tests run as root, whom
    permissions do not stop): the folder, the parent it is to be made in, a folder in it."""
    from ugvplan.errors import InputError
    from ugvplan.workflow import config as cfg

    monkeypatch.chdir(tmp_path)
    denied: set[Path] = set()
    real = os.access
    monkeypatch.setattr(
        cfg.os, "access", lambda p, mode: Path(p).absolute() not in denied and real(p, mode)
    )
    fix = "the folder is not writable; make it writable (chmod u+w) or set results: to a"
    (tmp_path / "done" / "tiny" / "plans" / "across").mkdir(parents=True)
    cfg.check_results_folder("done", ["tiny"])
    cfg.check_results_folder("new/results", ["tiny"])
    for folder, results, shown in (
        (tmp_path, "new/results", f"new/results (to be created in {tmp_path})"),
        (tmp_path / "done", "done", "done"),
        (tmp_path / "done" / "tiny" / "plans" / "across", "done", "done/tiny/plans/across"),
    ):
        denied = {folder}
        with pytest.raises(InputError) as err:
            cfg.check_results_folder(results, ["tiny"])
        assert str(err.value).startswith(f"config: results: {shown}: {fix}"), err.value
        assert "\n" not in str(err.value)
    denied = set()
    (tmp_path / "a_file").write_text("")
    with pytest.raises(InputError, match="a_file is a file, not a folder"):
        cfg.check_results_folder("a_file/results", ["tiny"])


def test_a_region_too_big_for_the_memory_is_refused_before_any_job(tmp_path: Path) -> None:
    write_config(tmp_path, base_config())
    proc = snakemake(tmp_path, "-n", "--resources", "mem_mb=200", check=False)
    assert proc.returncode != 0
    out = proc.stdout + proc.stderr
    assert "config: regions.tiny: about" in out and "more than the 0.2 GB available" in out
    assert "coarser spacing_m" in out and "fewer members per job" in out and "cluster" in out
    assert not (tmp_path / "results").exists()
    # the estimate is the rules' own mem_mb: with enough memory the same config passes
    assert snakemake(tmp_path, "-n", "--resources", "mem_mb=4000").returncode == 0


def test_missions_per_job_that_cannot_fit_is_refused_with_what_fits() -> None:
    """On the 100 km² square at 30 m (about 10.8 M maneuvers), a job of a missions file
    holding k missions needs the memory model's estimate for k; more than the limit is
    refused naming the key and the largest k that fits, which passes."""
    from ugvplan.errors import InputError
    from ugvplan.workflow.resources import check_missions_per_job, job_memory_mb, region_size

    region = {"spacing_m": 30.0, "connectivity": 12}
    box = (0.0, 0.0, 10_000.0, 10_000.0)
    cells, maneuvers = region_size(region, box)
    limit = 25_300.0

    def need(k: int) -> int:
        return max(job_memory_mb(rule, maneuvers, cells, k) for rule in ("plan", "evaluate"))

    fits = max(k for k in range(1, 51) if need(k) <= limit)
    # the square's missions file measured 6.8 GB for an evaluation job of 3 missions
    # (bench/missions200.py): 3 fit with room, 50 (the default) do not
    assert 3 < fits < 50
    check_missions_per_job("sq", region, box, limit, fits, given=True)
    with pytest.raises(InputError) as err:
        check_missions_per_job("sq", region, box, limit, 50, given=False)
    msg = str(err.value)
    assert msg.startswith("config: regions.sq.missions_per_job = 50 (the default): ")
    assert f"set missions_per_job: {fits} or less" in msg and "25.3 GB" in msg
    over = fits + 1
    with pytest.raises(InputError, match=rf"missions_per_job = {over}: .* holding {over} missions"):
        check_missions_per_job("sq", region, box, limit, over, given=True)


def test_code_digest_follows_package_edits(tmp_path: Path, monkeypatch) -> None:
    from ugvplan.workflow import digests

    pkg = tmp_path / "ugvplan"
    shutil.copytree(digests.PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(digests, "PACKAGE_DIR", pkg)
    digest = digests.code_digest

    def edit(module: str) -> None:
        with (pkg / module).open("a") as fh:
            fh.write("\n# an edit\n")

    before_plan = digest("ugvplan.plan.planner")
    before_grid = digest("ugvplan.terrain.grid")
    before_times = digest("ugvplan.models.travel_times")
    edit("engine/hyperstar.py")
    assert digest("ugvplan.plan.planner") != before_plan  # the planner imports hyperstar
    assert digest("ugvplan.terrain.grid") == before_grid
    # the speed model imports helpers of ugvplan.engine's __init__, not the searches
    assert digest("ugvplan.models.travel_times") == before_times
    edit("engine/__init__.py")
    assert digest("ugvplan.models.travel_times") != before_times
    # The two Monte Carlo stages depend on disjoint physics: editing the speed model
    # re-runs the travel times but not the visibility, and the other way round.
    vis = digest("ugvplan.models.visibility")
    times = digest("ugvplan.models.travel_times")
    costs = digest("ugvplan.models.costs")
    edit("models/mobility.py")
    assert digest("ugvplan.models.travel_times") != times
    assert digest("ugvplan.models.visibility") == vis
    # editing the aggregation does not touch the travel times
    times = digest("ugvplan.models.travel_times")
    edit("models/costs.py")
    assert digest("ugvplan.models.costs") != costs
    assert digest("ugvplan.models.travel_times") == times
    # a subpackage's digest covers every module in it, and only what they import: editing
    # the evaluation changes the evaluation's digest and no other stage's
    stages = {
        name: digest(*mods)
        for name, mods in {
            "grid": ("ugvplan.terrain",),
            "times": ("ugvplan.models.travel_times",),
            "visibility": ("ugvplan.models.visibility", "ugvplan.models.detection"),
            "plan": ("ugvplan.plan",),
            "evaluate": ("ugvplan.evaluation", "ugvplan.plan"),
        }.items()
    }
    edit("evaluation/evaluate.py")
    after = {
        "grid": digest("ugvplan.terrain"),
        "times": digest("ugvplan.models.travel_times"),
        "visibility": digest("ugvplan.models.visibility", "ugvplan.models.detection"),
        "plan": digest("ugvplan.plan"),
        "evaluate": digest("ugvplan.evaluation", "ugvplan.plan"),
    }
    assert [k for k in stages if stages[k] != after[k]] == ["evaluate"]
    # an import under `if TYPE_CHECKING:` is no run-time dependency
    (pkg / "terrain" / "extra.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
        "    from ugvplan.evaluation.evaluate import STRATEGIES\n"
    )
    grid = digest("ugvplan.terrain")
    edit("evaluation/evaluate.py")
    assert digest("ugvplan.terrain") == grid
    # ... but one in its `else:` is; and a module's imports follow its text, also when it
    # changes within one process (the parsed imports are kept per text, not per file)
    (pkg / "terrain" / "extra.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    pass\nelse:\n"
        "    from ugvplan.evaluation.evaluate import STRATEGIES\n"
    )
    grid = digest("ugvplan.terrain")
    edit("evaluation/evaluate.py")
    assert digest("ugvplan.terrain") != grid


def test_a_job_script_loads_no_config_machinery() -> None:
    """Job scripts import the workflow's runtime only: no jsonschema, no config checks."""
    code = (
        "import sys\n"
        "from ugvplan.workflow.runtime import mission_error, rule_logging\n"
        "from ugvplan.settings import RegionSettings, job_blocks\n"
        "bad = [m for m in ('jsonschema', 'ugvplan.workflow.config', "
        "'ugvplan.workflow.digests') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""
    for script in sorted((REPO / "scripts").glob("*.py")):
        text = script.read_text()
        assert "snakemake.config" not in text, script.name
        assert "ugvplan.workflow.config" not in text and "jsonschema" not in text, script.name


def test_member_batches_are_stable() -> None:
    from ugvplan.workflow.config import member_batches

    assert member_batches(4, 2) == [[0, 1], [2, 3]]
    assert member_batches(6, 2)[:2] == member_batches(4, 2)
    assert sum(len(b) for b in member_batches(40, 10)) == 40
    assert np.array_equal(np.concatenate(member_batches(7, 3)), np.arange(7))


def test_plan_command_reproduces_the_workflow_plan(run_dir: Path, tmp_path: Path) -> None:
    """`ugvplan plan` on the computed region gives the workflow's hyperpath."""
    ugvplan = Path(sys.executable).parent / "ugvplan"
    mission = base_config()["regions"]["tiny"]["missions"]["across"]
    out = tmp_path / "adhoc"
    cmd = [
        str(ugvplan),
        "plan",
        str(run_dir / "results" / "tiny"),
        "--start",
        *map(str, mission["start"]),
        "--goal",
        *map(str, mission["goal"]),
        "--out",
        str(out),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    printed = json.loads(proc.stdout)
    workflow_summary = json.loads(
        (run_dir / "results" / "tiny" / "plans" / "across" / "summary.json").read_text()
    )
    assert printed["sf_cost"] == pytest.approx(workflow_summary["sf_cost"], rel=1e-12)
    a = pd.read_parquet(out / "hyperpath.parquet")
    b = pd.read_parquet(run_dir / "results" / "tiny" / "plans" / "across" / "hyperpath.parquet")
    np.testing.assert_allclose(a["P"].to_numpy(), b["P"].to_numpy(), atol=1e-12)

    bad = subprocess.run(
        [*cmd[:4], "0", "0", *cmd[6:-1], str(tmp_path / "bad")], capture_output=True, text=True
    )
    assert bad.returncode == 2
    assert "start" in bad.stderr and "outside the tessellated region" in bad.stderr
    assert not (tmp_path / "bad").exists()


@pytest.mark.long
def test_evaluate_command_reproduces_the_workflow_evaluation(run_dir: Path, tmp_path: Path) -> None:
    ugvplan = Path(sys.executable).parent / "ugvplan"
    region = run_dir / "results" / "tiny"
    out = tmp_path / "ev"
    proc = subprocess.run(
        [str(ugvplan), "evaluate", str(region), "--mission", "across", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    mine = json.loads((out / "evaluation.json").read_text())
    theirs = json.loads((region / "plans" / "across" / "evaluation.json").read_text())
    assert mine == theirs
    # a truth unlike the plan (--truth): the same realizations, drawn from other models
    truth = tmp_path / "truth.yaml"
    truth.write_text("truth:\n  dem_error: {rmse_m: 1.5}\n  observers: {position_jitter_m: 30}\n")
    runs = {}
    for name, extra in (("plain", []), ("truth", ["--truth", str(truth)])):
        cmd = [str(ugvplan), "evaluate", str(region), "--mission", "across",
               "--realizations", "4", "--out", str(tmp_path / name), *extra]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        runs[name] = pd.read_parquet(tmp_path / name / "evaluation.parquet")
    ev = json.loads((tmp_path / "truth" / "evaluation.json").read_text())
    assert ev["truth"] == "overridden" and ev["settings"]["truth"]["dem_error"]["rmse_m"] == 1.5
    o = [r[r.strategy == "oracle"]["time_s"].to_numpy() for r in runs.values()]
    assert not np.allclose(o[0], o[1])  # the terrain is rougher
    bad = subprocess.run(
        [str(ugvplan), "evaluate", str(region), "--mission", "across", "--truth",
         str(tmp_path / "none.yaml"), "--out", str(tmp_path / "bad2")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert bad.returncode == 2 and "--truth" in bad.stderr and "not found" in bad.stderr
    # a plan whose objective the region's results no longer give (re-planned exactly)
    stale = tmp_path / "stale"
    shutil.copytree(region / "plans" / "across", stale)
    summary = json.loads((stale / "summary.json").read_text())
    summary["sf_cost"] += 1.0
    (stale / "summary.json").write_text(json.dumps(summary))
    for args, message in (
        (["--mission", "nowhere"], "known missions: across"),
        (["--mission", "across", "--realizations", "-2"], "--realizations"),
        (["--mission", "across", "--wet-probability", "1.5"], "--wet-probability"),
        (["--plan", str(tmp_path)], "no hyperpath.parquet"),
        (["--plan", str(stale)], "changed since this plan was made"),
    ):
        bad = tmp_path / "bad"
        proc = subprocess.run(
            [str(ugvplan), "evaluate", str(region), *args, "--out", str(bad)],
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
        assert not bad.exists()


def test_a_copied_results_folder_is_planned_and_evaluated_from_its_new_place(
    run_dir: Path, tmp_path: Path
) -> None:
    """region.json names its files relative to the region folder and holds copies of the
    small inputs, so a results folder moved elsewhere plans and evaluates as before (the
    DEM, which is not copied, is given with --dem when it did not move along)."""
    ugvplan = Path(sys.executable).parent / "ugvplan"
    moved = tmp_path / "another" / "place" / "tiny"
    shutil.copytree(run_dir / "results" / "tiny", moved)
    data = json.loads((moved / "region.json").read_text())
    assert not [v for v in json.dumps(data).split('"') if v.startswith("/")]
    mission = base_config()["regions"]["tiny"]["missions"]["across"]
    dem = base_config()["regions"]["tiny"]["dem"]
    plan = subprocess.run(
        [str(ugvplan), "plan", str(moved), "--start", *map(str, mission["start"]), "--goal",
         *map(str, mission["goal"]), "--dem", dem, "--out", str(tmp_path / "p")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert plan.returncode == 0, plan.stderr
    assert (tmp_path / "p" / "map.png").exists()
    summary = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert summary["region"] == "tiny" and summary["work"]["planning_time_s"] > 0
    cmd = [str(ugvplan), "evaluate", str(moved), "--mission", "across"]
    no_dem = subprocess.run([*cmd, "--out", str(tmp_path / "e0")], capture_output=True, text=True)
    assert no_dem.returncode == 2 and "--dem" in no_dem.stderr, no_dem.stderr
    ev = subprocess.run(
        [*cmd, "--dem", dem, "--out", str(tmp_path / "e")], capture_output=True, text=True
    )
    assert ev.returncode == 0, ev.stderr
    mine = json.loads((tmp_path / "e" / "evaluation.json").read_text())
    theirs = json.loads((moved / "plans" / "across" / "evaluation.json").read_text())
    assert mine == theirs


def test_a_broken_intermediate_file_is_named_with_its_fix(run_dir: Path, tmp_path: Path) -> None:
    """A member batch cut short stops the aggregation, and a cost table short of rows
    (valid Parquet) stops the plan, each with one line naming the file and the fix, not
    a traceback of Arrow or numpy; deleting the file and re-running mends the run."""
    work = tmp_path / "w"
    shutil.copytree(run_dir, work, symlinks=True)
    tiny = work / "results" / "tiny"
    partial = tiny / "members" / "b1" / "partial.parquet"
    partial.write_bytes(partial.read_bytes()[:300])
    proc = snakemake(work, str(tiny.relative_to(work) / "maneuver_costs.parquet"), check=False)
    assert proc.returncode != 0
    log = (tiny / "logs" / "aggregate_costs.log").read_text()
    # a user error is one line in the log (rule_logging) and on stderr, no traceback
    message = (
        f"{partial.relative_to(work)}: not a Parquet file "
        "(truncated or corrupted: 300 bytes); delete it and re-run the workflow"
    )
    assert [x for x in log.splitlines() if "ERROR" in x][-1].endswith(message)
    assert f"ugvplan: error: {message}" in proc.stderr
    assert "Traceback" not in log
    partial.unlink()
    snakemake(work, str(tiny.relative_to(work) / "maneuver_costs.parquet"))
    costs = pd.read_parquet(tiny / "maneuver_costs.parquet")
    n = len(costs)
    costs.iloc[: n // 2].to_parquet(tiny / "maneuver_costs.parquet", index=False)
    summary = tiny / "plans" / "across" / "summary.json"
    proc = snakemake(work, str(summary.relative_to(work)), check=False)
    assert proc.returncode != 0
    out = proc.stdout + proc.stderr
    assert f"maneuver_costs.parquet: {n // 2:,} rows, the graph has {n:,} maneuvers" in out
    assert "broadcast" not in out


def test_keep_member_times_is_opt_in(run_dir: Path) -> None:
    config = base_config()
    config["keep_member_times"] = True
    write_config(run_dir, config)
    try:
        jobs = planned_jobs(snakemake(run_dir, "-n"))
    finally:
        write_config(run_dir, base_config())
    assert jobs == {"member_times": 2}


@pytest.mark.long
def test_real_world_inputs_and_a_batch_of_missions(tmp_path: Path) -> None:
    """Geographic SRTM tiles, lon/lat bounds, a no-go layer, roads and a missions file of
    8 pairs: one prepare_dem job, one plan job for the 8 missions, missions.csv with 8
    rows, and the exports of every plan."""
    import geopandas as gpd
    from pyproj import Transformer

    data = REPO / "data"
    to_lonlat = Transformer.from_crs("EPSG:32611", "EPSG:4326", always_xy=True)
    rng = np.random.default_rng(5)
    rows = []
    for k in range(8):
        sx, sy = rng.uniform(394950, 395250), rng.uniform(3797800, 3798100)
        gx, gy = rng.uniform(395400, 395750), rng.uniform(3797950, 3798180)  # off the no-go
        (slon, glon), (slat, glat) = to_lonlat.transform([sx, gx], [sy, gy])
        rows.append(dict(name=f"m{k:02d}", start_lon=slon, start_lat=slat,
                         goal_lon=glon, goal_lat=glat))  # fmt: skip
    pd.DataFrame(rows).to_csv(tmp_path / "missions.csv", index=False)
    (w, e), (s, n) = to_lonlat.transform([394900, 395850], [3797650, 3798550])
    region = {
        "dem": str(data / "geographic" / "tiles" / "*.tif"),
        "bounds_lonlat": [w, s, e, n],
        "spacing_m": 30,
        "soil": {"class": "GF"},
        "dem_error": {"rmse_m": 0.35, "corr_length_m": 90},
        "members": 4,
        "observers": {"auto": "highest", "count": 3, "band_m": 500},
        "no_go": {"files": [str(data / "no_go" / "bigtujunga_no_go.geojson")]},
        "roads": {
            "file": str(data / "roads" / "bigtujunga_roads.geojson"),
            "class_field": "class",
            "classes": {"track": {"speed_kmh": 40}, "trail": {"speed_kmh": 15}},
        },
        "missions_file": str(tmp_path / "missions.csv"),
        "planner": {"tradeoff_weights": []},
        "evaluation": {"realizations": 5},
    }
    write_config(tmp_path, {"results": "results", "members_per_job": 4, "regions": {"geo": region}})
    dry = planned_jobs(snakemake(tmp_path, "-n"))
    assert dry["prepare_dem"] == 1 and dry["plan_batch"] == 1 and dry["evaluate_batch"] == 1
    assert "plan" not in dry and "evaluate" not in dry
    snakemake(tmp_path)
    res = tmp_path / "results" / "geo"
    table = pd.read_csv(res / "missions.csv")
    assert len(table) == 8 and set(table["source"]) == {"missions_file"}
    planned = table[table["status"] == "ok"]
    assert len(planned) >= 6, table[["mission", "status", "error"]]
    for name in planned["mission"]:
        plan = res / "plans" / name
        for f in ("hyperpath.gpkg", "summary.json", "routes.gpx", "routes.kml", "waypoints.csv",
                  "map.png", "map.html", "profile.png", "evaluation.json"):  # fmt: skip
            assert (plan / f).exists(), (name, f)
    cells = gpd.read_parquet(res / "grid" / "cells.parquet")
    assert cells.crs.to_epsg() == 32611 and cells["no_go"].any()
    links = pd.read_parquet(res / "grid" / "links.parquet")
    assert np.isfinite(links["road_speed_mps"]).any()
    way = pd.read_csv(res / "plans" / planned["mission"].iloc[0] / "waypoints.csv")
    assert list(way.columns) == ["x", "y", "z", "heading_deg", "speed_mps", "time_s"]
    assert way["z"].notna().all()
    assert planned_jobs(snakemake(tmp_path, "-n")) == {}

    # a lost file of a batch mission is rebuilt by the per-mission rules, that mission
    # alone, to the same contents
    a, b = (res / "plans" / name for name in planned["mission"].iloc[:2])
    summary = json.loads((a / "summary.json").read_text())
    evaluation = json.loads((b / "evaluation.json").read_text())
    (a / "map.png").unlink()
    (b / "evaluation.png").unlink()
    (b / "map.html").unlink()
    assert planned_jobs(snakemake(tmp_path, "-n")) == {
        "plan": 1,
        "evaluate": 1,
        "interactive_map": 1,
    }
    snakemake(tmp_path)
    assert (a / "map.png").exists() and (b / "evaluation.png").exists()
    assert (b / "map.html").exists()
    again = json.loads((a / "summary.json").read_text())
    assert again["batch"] is True and again["strategy"] == summary["strategy"]
    assert json.loads((b / "evaluation.json").read_text()) == evaluation
    assert planned_jobs(snakemake(tmp_path, "-n")) == {}


#: Three missions of the tiny region, in file order (groups of 2: m0 m1 | m2).
GROUPED = [
    ("m0", 429395, 5150595, 429515, 5150715),
    ("m1", 429400, 5150700, 429510, 5150600),
    ("m2", 429420, 5150600, 429500, 5150710),
]


def _grouped_config(tmp_path: Path, per_job: int, missions=GROUPED) -> None:
    csv = tmp_path / "missions.csv"
    rows = ["name,start_x,start_y,goal_x,goal_y", *(",".join(map(str, m)) for m in missions)]
    csv.write_text("\n".join(rows) + "\n")
    config = base_config()
    region = config["regions"]["tiny"]
    region.pop("missions")
    region.update(
        missions_file=str(csv),
        missions_per_job=per_job,
        planner={"tradeoff_weights": []},
        evaluation={"realizations": 6},
    )
    write_config(tmp_path, config)


def _mem_mb(proc: subprocess.CompletedProcess, rule: str) -> list[int]:
    """The mem_mb of every job of ``rule`` a dry run lists, in the order of the jobs'
    wildcards (a dry run lists the jobs in no fixed order)."""
    text = proc.stdout + proc.stderr
    jobs = re.split(r"\n(?=(?:local)?rule \w+:)", text)
    found = [
        (w[1] if (w := re.search(r"wildcards: ([^\n]*)", job)) else "", int(m[1]))
        for job in jobs
        if job.startswith((f"rule {rule}:", f"localrule {rule}:"))
        for m in [re.search(r"mem_mb=(\d+)", job)]
        if m
    ]
    return [mb for _, mb in sorted(found)]


def _mission_contents(res: Path) -> dict:
    """summary.json (without its timings) and evaluation.json of every mission."""
    out = {}
    for name, *_ in GROUPED:
        summary = json.loads((res / "plans" / name / "summary.json").read_text())
        summary.pop("work", None)
        out[name] = (summary, json.loads((res / "plans" / name / "evaluation.json").read_text()))
    return out


@pytest.mark.long
def test_missions_per_job_groups_the_missions_file(tmp_path: Path) -> None:
    """3 missions in groups of 2: 2 plan, 2 evaluate and 2 map jobs, each asking the
    memory of its own group; changing one mission re-runs its group only; a lost file is
    rebuilt alone; one group of 3 (missions_per_job: 50) gives the same files."""
    _grouped_config(tmp_path, 2)
    dry = snakemake(tmp_path, "-n")
    jobs = planned_jobs(dry)
    assert jobs["plan_batch"] == 2 and jobs["evaluate_batch"] == 2
    assert jobs["interactive_maps_batch"] == 2
    assert "plan" not in jobs and "evaluate" not in jobs
    small = _mem_mb(dry, "evaluate_batch")
    snakemake(tmp_path)
    res = tmp_path / "results" / "tiny"
    for g, names in enumerate((["m0", "m1"], ["m2"])):
        for index in ("plans.json", "evaluation.json", "maps.json"):
            listed = json.loads((res / "batch" / f"g{g}" / index).read_text())["missions"]
            assert list(listed) == names, (g, index)
    table = pd.read_csv(res / "missions.csv")
    assert sorted(table["mission"]) == [m[0] for m in GROUPED]
    assert set(table["status"]) == {"ok"}, table[["mission", "status", "error"]]
    grouped = _mission_contents(res)
    assert planned_jobs(snakemake(tmp_path, "-n")) == {}

    # one mission of the second group moves: that group alone re-runs
    moved = [m if m[0] != "m2" else ("m2", 429405, 5150650, 429505, 5150670) for m in GROUPED]
    _grouped_config(tmp_path, 2, moved)
    proc = snakemake(tmp_path, "-n")
    assert planned_jobs(proc) == {
        "plan_batch": 1,
        "evaluate_batch": 1,
        "interactive_maps_batch": 1,
        "missions_table": 1,
    }
    changed = {f for f in _job_files(proc, "output") if "/batch/" in f}
    assert changed == {f"results/tiny/batch/g1/{f}" for f in ("plans.json", "evaluation.json",
                                                               "maps.json")}  # fmt: skip
    _grouped_config(tmp_path, 2)

    # a lost file of a mission of the last group: that mission alone, to the same contents
    (res / "plans" / "m2" / "map.png").unlink()
    (res / "plans" / "m2" / "evaluation.png").unlink()
    assert planned_jobs(snakemake(tmp_path, "-n")) == {"plan": 1, "evaluate": 1}
    snakemake(tmp_path)
    assert (res / "plans" / "m2" / "map.png").exists()
    assert _mission_contents(res) == grouped
    assert planned_jobs(snakemake(tmp_path, "-n")) == {}

    # one group of all three: only the batch jobs re-run, with the same per-mission files
    _grouped_config(tmp_path, 50)
    dry = snakemake(tmp_path, "-n")
    assert planned_jobs(dry) == {
        "plan_batch": 1,
        "evaluate_batch": 1,
        "interactive_maps_batch": 1,
        "missions_table": 1,
    }
    (big,) = _mem_mb(dry, "evaluate_batch")
    # each group asks the memory of its own missions: in the first dry run (sizes
    # estimated before the graph exists) the group of 2 more than the group of 1; now
    # (sizes read from the graph) the group of 3 the estimate for 3
    assert len(small) == 2 and small[0] > small[1]
    from ugvplan.workflow.resources import job_memory_mb

    cells = pq.read_metadata(res / "grid" / "cells.parquet").num_rows
    maneuvers = pq.read_metadata(res / "grid" / "maneuvers.parquet").num_rows
    assert (
        big
        == job_memory_mb("evaluate", maneuvers, cells, 3)
        > job_memory_mb("evaluate", maneuvers, cells, 2)
    )
    snakemake(tmp_path)
    listed = json.loads((res / "batch" / "g0" / "evaluation.json").read_text())["missions"]
    assert list(listed) == [m[0] for m in GROUPED]
    assert _mission_contents(res) == grouped
    assert len(pd.read_csv(res / "missions.csv")) == 3


def test_batch_groups_keep_the_file_order_and_stay_out_of_region_json(tmp_path: Path) -> None:
    from ugvplan.settings import RegionSettings
    from ugvplan.workflow.config import check_config

    five = [*GROUPED, ("m3", 429405, 5150650, 429515, 5150660),
            ("m4", 429460, 5150600, 429470, 5150715)]  # fmt: skip
    _grouped_config(tmp_path, 2, five)
    config = yaml.safe_load((tmp_path / "config.yaml").read_text())
    s = check_config(config, REPO / "config" / "schema.yaml", base=tmp_path, fallback=REPO)["tiny"]
    assert s.batch_groups() == [["m0", "m1"], ["m2", "m3"], ["m4"]]
    assert RegionSettings.from_dict(s.to_dict()).batch_groups() == s.batch_groups()
    assert "missions_per_job" not in s.to_dict(missions=False)  # region.json
    config["regions"]["tiny"].pop("missions_per_job")
    s = check_config(config, REPO / "config" / "schema.yaml", base=tmp_path, fallback=REPO)["tiny"]
    assert s.missions_per_job == 50 and s.batch_groups() == [[m[0] for m in five]]


@pytest.mark.parametrize(
    ("per_job", "message"),
    [
        (0, "config: regions.tiny.missions_per_job: 0 is less than the minimum of 1"),
        (2.5, "config: regions.tiny.missions_per_job: 2.5 is not of type 'integer'"),
        ("10", "config: regions.tiny.missions_per_job: '10' is not of type 'integer'"),
    ],
)
def test_a_bad_missions_per_job_names_the_key(tmp_path: Path, per_job, message) -> None:
    from ugvplan.errors import InputError

    def change(region: dict, _tmp: Path) -> None:
        region["missions_per_job"] = per_job

    with pytest.raises(InputError) as err:
        _check(tmp_path, change)
    assert str(err.value) == message


def test_a_missions_file_without_missions_names_the_file(tmp_path: Path) -> None:
    from ugvplan.errors import InputError

    csv = tmp_path / "missions.csv"
    csv.write_text("name,start_x,start_y,goal_x,goal_y\n")

    def change(region: dict, _tmp: Path) -> None:
        region.pop("missions")
        region["missions_file"] = str(csv)

    with pytest.raises(InputError) as err:
        _check(tmp_path, change)
    assert str(err.value) == (
        f"config: regions.tiny.missions_file: {csv}: the missions file has a header but no "
        "mission rows"
    )


# --------------------------------------------------------------------------- config checks


def _check(tmp_path: Path, change) -> None:
    """check_config on the test config after ``change(region, tmp_path)``."""
    from ugvplan.workflow.config import check_config

    config = base_config()
    change(config["regions"]["tiny"], tmp_path)
    check_config(config, REPO / "config" / "schema.yaml", base=tmp_path, fallback=REPO)


def _hole_under_the_start(region: dict, tmp_path: Path) -> None:
    """The DEM with one nodata pixel inside the start's hexagon (off its centroid and its
    vertices, where a check on bilinear samples would not see it)."""
    import rasterio
    from conftest import write_dem

    with rasterio.open(region["dem"]) as src:
        z = src.read(1, masked=True).filled(np.nan)
        t, crs = src.transform, src.crs
    z[292, 143] = np.nan  # 3 m north-east of the centroid of the start's 10 m cell
    region["dem"] = str(write_dem(tmp_path / "hole.tif", z, t.c, t.f, t.a, crs, -9999.0))


def _start_outside_the_polygon(region: dict, tmp_path: Path) -> None:
    """A region_file whose polygon leaves out the corner of the box holding the start."""
    import shapely

    box = shapely.box(*region.pop("bounds"))
    poly = box.difference(shapely.box(429380, 5150580, 429420, 5150620))
    path = tmp_path / "region.geojson"
    gpd.GeoDataFrame(geometry=[poly], crs="EPSG:26915").to_file(path)
    region["region_file"] = str(path)


def test_the_config_check_rejects_a_start_the_tessellation_leaves_out(tmp_path: Path) -> None:
    from ugvplan.errors import InputError

    _check(tmp_path, lambda region, _: None)  # the test config itself passes
    for change, why in ((_hole_under_the_start, "nodata"), (_start_outside_the_polygon, "")):
        with pytest.raises(InputError) as err:
            _check(tmp_path, change)
        msg = str(err.value)
        assert "regions.tiny.missions.across.start (429395.0, 5150595.0" in msg
        assert "outside the tessellated region" in msg and "move it inside" in msg
        assert why in msg and "\n" not in msg
    with pytest.raises(InputError, match="inside the region_file polygon"):
        _check(tmp_path, _start_outside_the_polygon)


def _spike(region: dict, tmp_path: Path) -> None:
    """The DEM with one pixel of 1e30 (an undeclared nodata value) inside the box."""
    import rasterio
    from conftest import write_dem

    with rasterio.open(region["dem"]) as src:
        z = src.read(1, masked=True).filled(np.nan)
        t, crs = src.transform, src.crs
    z[250, 200] = 1e30
    region["dem"] = str(write_dem(tmp_path / "spike.tif", z, t.c, t.f, t.a, crs, -9999.0))


def test_the_config_check_rejects_an_implausible_dem(tmp_path: Path) -> None:
    """A 1e30 spike (slopes of 90°, impassable maneuvers all around) and a DEM error
    larger than the region's relief (metres given in centimetres) stop the run before any
    job, naming the key, the value and the fix."""
    from ugvplan.errors import InputError

    with pytest.raises(InputError) as err:
        _check(tmp_path, _spike)
    msg = str(err.value)
    assert msg.startswith(f"config: regions.tiny.dem: {tmp_path / 'spike.tif'}: elevation 1e+30 m")
    assert "at pixel row 250, col 200 (x " in msg and "[-500, 9000] m" in msg
    assert "nodata value" in msg and "\n" not in msg
    with pytest.raises(InputError) as err:
        _check(tmp_path, lambda r, _: r["dem_error"].update(rmse_m=1e6))
    msg = str(err.value)
    assert msg.startswith("config: regions.tiny.dem_error.rmse_m = 1e+06 m is larger than")
    assert "relief in the region (22.1 m" in msg and "in metres, not centimetres" in msg
    _check(tmp_path, lambda r, _: r["dem_error"].update(rmse_m=20))  # below the relief


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda r, _: r.update(members=5001),
            "config: regions.tiny.members = 5001: give at most 5000; more would run for days "
            "(a member costs about 26 s",
        ),
        (
            lambda r, _: r.update(evaluation={"realizations": 20000}),
            "config: regions.tiny.evaluation.realizations = 20000: give at most 10000; more "
            "would run for days (a realization costs about 12 s",
        ),
    ],
)
def test_the_config_check_bounds_runs_of_days(tmp_path: Path, change, message) -> None:
    from ugvplan.errors import InputError

    with pytest.raises(InputError) as err:
        _check(tmp_path, change)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def _lonlat(start: list[float]):
    def change(region: dict, _tmp: Path) -> None:
        mission = region["missions"]["across"]
        mission.pop("start")
        mission["start_lonlat"] = start

    return change


def _utm_missions_labelled_lonlat(region: dict, tmp_path: Path) -> None:
    """A missions CSV of UTM x, y with missions_crs: EPSG:4326."""
    csv = tmp_path / "missions.csv"
    csv.write_text("name,start_x,start_y,goal_x,goal_y\nb,429395,5150595,429515,5150715\n")
    region.pop("missions")
    region["missions_file"] = str(csv)
    region["missions_crs"] = "EPSG:4326"


def _start(x: float, y: float, spacing: float = 10):
    def change(region: dict, _tmp: Path) -> None:
        region["spacing_m"] = spacing
        region["missions"]["across"].update(start=[x, y], goal=[429480, 5150680])

    return change


UTM15 = "EPSG:26915 (NAD83 / UTM zone 15N)"


@pytest.mark.parametrize(
    ("change", "parts"),
    [
        (  # UTM numbers given as lon/lat
            _lonlat([429395, 5150595]),
            [
                "config: regions.tiny.missions.across.start_lonlat = (429395, 5150595) is not "
                "a longitude, latitude (|lon| <= 180, |lat| <= 90)",
                f"if they are x, y in the DEM CRS {UTM15}, give them as start: [x, y] "
                "(without _lonlat)",
            ],
        ),
        (_lonlat([200, 95]), ["start_lonlat = (200, 95) is not a longitude, latitude"]),
        (  # a lon/lat that UTM zone 15N cannot hold
            _lonlat([0, 0]),
            [f"start_lonlat = (0, 0) has no position in the DEM CRS {UTM15}"],
        ),
        (
            _utm_missions_labelled_lonlat,
            [
                "config: regions.tiny.missions_file: ",
                "read in EPSG:4326 as missions_crs says, but they look like metres, not "
                "longitudes and latitudes: remove missions_crs (they are then read in the "
                "DEM's CRS, EPSG:26915) or set it to their CRS",
            ],
        ),
        (  # a spacing as large as the region
            lambda r, _: r.update(spacing_m=500),
            [
                "config: regions.tiny.spacing_m = 500 is too coarse for the region: its box "
                "(150 m × 150 m) holds 0 whole hexagon(s) of that spacing, a mission needs 2; "
                "use spacing_m <= 51"
            ],
        ),
        (  # a start 1 m inside the box: its hexagon reaches out of it
            _start(429381, 5150581),
            [
                "config: regions.tiny.missions.across.start (429381.0, 5150581.0 in the DEM "
                "CRS) is outside the tessellated region: the 10 m hexagon around it (centre "
                "429384.1, 5150585.0) reaches out of the box",
                "move the point at least 11 m further inside",
            ],
        ),
        (
            _start(429403.5, 5150700, spacing=40),
            [
                "the 40 m hexagon around it",
                "move the point at least 23 m further inside, or use a finer spacing_m (at "
                "most 20 fits the hexagon around this point)",
            ],
        ),
    ],
)
def test_mission_point_messages_point_the_right_way(tmp_path: Path, change, parts) -> None:
    """Coordinates that are not lon/lat, or a spacing too coarse for the region, used to
    say "(inf, inf) / the start is outside the region; move it inside"."""
    from ugvplan.errors import InputError

    with pytest.raises(InputError) as err:
        _check(tmp_path, change)
    msg = str(err.value)
    assert all(part in msg for part in parts), msg
    assert "inf, inf in the DEM CRS" not in msg and "\n" not in msg


def test_the_largest_spacing_fits_two_hexagons_wherever_the_box_lies() -> None:
    from ugvplan.terrain.hexgrid import candidates_in_bbox
    from ugvplan.workflow.config import MIN_HEXAGONS, largest_spacing

    rng = np.random.default_rng(1)
    for _ in range(2000):
        (w, h), (x0, y0) = rng.uniform(10, 1000, 2), rng.uniform(-1e4, 1e4, 2)
        s = largest_spacing(w, h)
        assert candidates_in_bbox(x0, y0, x0 + w, y0 + h, s)[0].size >= MIN_HEXAGONS


def test_only_input_errors_become_user_errors(tmp_path: Path, capsys) -> None:
    """mission_error names the region and mission of an InputError (keeping its class)
    and lets any other exception through as it is; rule_logging turns a user error into
    one line (log and stderr) and exit code 2, and logs and re-raises a bug with its
    traceback. No script raises or catches a plain ValueError (a bug must not pass for
    bad input)."""
    import ast

    from ugvplan.errors import InputError, OutputError
    from ugvplan.workflow.runtime import mission_error, rule_logging

    with pytest.raises(InputError, match=r"^region r, mission m: start: outside"):
        with mission_error("r", "m"):
            raise InputError("start: outside")
    with pytest.raises(OutputError, match=r"^region r, mission m: x.json: the disk is full"):
        with mission_error("r", "m"):
            raise OutputError("x.json: the disk is full")
    with pytest.raises(ValueError, match=r"^a bug$") as err:
        with mission_error("r", "m"):
            raise ValueError("a bug")
    assert type(err.value) is ValueError
    log = tmp_path / "job.log"
    with pytest.raises(SystemExit) as stop, rule_logging(log):
        raise InputError("bad input")
    assert stop.value.code == 2
    assert capsys.readouterr().err == "ugvplan: error: bad input\n"
    assert "bad input" in log.read_text() and "Traceback" not in log.read_text()
    with pytest.raises(ValueError), rule_logging(log):
        raise ValueError("a bug")
    assert "Traceback" in log.read_text() and capsys.readouterr().err == ""
    for script in sorted((REPO / "scripts").glob("*.py")):
        for node in ast.walk(ast.parse(script.read_text())):
            names = []
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
                names = [getattr(node.exc.func, "id", "")]
            elif isinstance(node, ast.ExceptHandler) and node.type is not None:
                names = [getattr(n, "id", "") for n in ast.walk(node.type)]
            assert "ValueError" not in names and "Exception" not in names, script.name


def test_dem_error_source_resolves_into_the_region_settings(tmp_path: Path) -> None:
    """``dem_error.source`` gives the members the preset's values (explicit keys win), and
    region.json records them with the source; without source nothing changes."""
    from ugvplan.errors import InputError
    from ugvplan.models.dem_error import PRESETS
    from ugvplan.workflow.config import check_config

    def settings(dem_error: dict):
        config = base_config()
        config["regions"]["tiny"]["dem_error"] = dem_error
        infos = check_config(config, REPO / "config" / "schema.yaml", base=tmp_path, fallback=REPO)
        return infos["tiny"]

    lidar = settings({"source": "lidar"})
    assert (lidar.member.rmse_m, lidar.member.corr_length_m) == (0.10, 10.0)
    assert lidar.member.source == "lidar"
    member = lidar.to_dict()["member"]
    assert member["source"] == "lidar" and member["rmse_m"] == 0.10
    assert lidar.block("member") == member
    mixed = settings({"source": "lidar", "rmse_m": 0.2})
    assert (mixed.member.rmse_m, mixed.member.corr_length_m) == (0.2, 10.0)
    plain = settings({"rmse_m": 0.30, "corr_length_m": 5})
    assert "source" not in plain.to_dict()["member"] and plain.member.source is None
    assert settings({}).member.rmse_m == 0.30
    with pytest.raises(InputError) as err:
        settings({"source": "srtm"})
    msg = str(err.value)
    assert msg.startswith("config: regions.tiny.dem_error.source = 'srtm': unknown DEM product")
    assert all(name in msg for name in PRESETS)


def test_short_correlation_warning_of_a_preset_names_the_source() -> None:
    """A preset's length below 3 pixels of a coarser DEM (the 1/3″ preset on a 100 m
    resampling) warns with the fix that applies: give a length, not remove the key."""
    from ugvplan.models.dem_error import resolve_dem_error
    from ugvplan.workflow.config import short_correlation_warning

    region = {"dem_error": resolve_dem_error({"source": "usgs_3dep_1_3arcsec"})}
    msg = short_correlation_warning("inl", region, 100.0)
    assert msg is not None and "corr_length_m = 100 m is below 3 DEM pixels (300 m)" in msg
    assert "give a corr_length_m of at least 300 m" in msg and "'usgs_3dep_1_3arcsec'" in msg
    assert short_correlation_warning("inl", region, 10.0) is None
    plain = {"dem_error": resolve_dem_error({"corr_length_m": 5})}
    assert "remove the key" in str(short_correlation_warning("inl", plain, 10.0))


def _no_go_square(region: dict, tmp_path: Path) -> None:
    """A no-go polygon around (429455, 5150655), the middle of the box."""
    import geopandas as gpd
    import shapely

    path = tmp_path / "no_go.gpkg"
    square = shapely.box(429445, 5150645, 429465, 5150665)
    gpd.GeoDataFrame(geometry=[square], crs="EPSG:26915").to_file(path)
    region["no_go"] = {"files": [str(path)]}


@pytest.mark.parametrize(
    "mission, match",
    [
        (
            {"via": [[429000, 5150655]]},
            r"regions\.tiny\.missions\.across\.via\[0\] \(429000\.0, 5150655\.0 .*outside the "
            r"tessellated region.*move it inside",
        ),
        (
            {"via": [[429455, 5150655]], "no_go": True},
            r"regions\.tiny\.missions\.across\.via\[0\] \(429455\.0, 5150655\.0\) is in a no-go "
            r"area of regions\.tiny\.no_go; move it out",
        ),
        ({"via": [[429395, 5150595]]}, r"across: start and via\[0\] are in the same 10 m cell"),
        (
            {"goal": None, "goal_any": []},
            r"regions\.tiny\.missions\.across\.goal_any: is empty; give at least one",
        ),
        (
            {"goal_any": [[429505, 5150700]]},
            r"across: give exactly one of start / start_lonlat and one of goal / goal_lonlat / "
            r"goal_any",
        ),
        (
            {"goal": None, "goal_any": [[429515, 5150715], [429000, 5150715]]},
            r"across\.goal_any\[1\] \(429000\.0, 5150715\.0 .*outside the tessellated region",
        ),
    ],
)
def test_via_points_and_several_goals_are_checked_like_the_start(
    tmp_path: Path, mission: dict, match: str
) -> None:
    from ugvplan.errors import InputError

    def change(region: dict, tmp: Path) -> None:
        m = region["missions"]["across"]
        for key, value in mission.items():
            if key == "no_go":
                _no_go_square(region, tmp)
            elif value is None:
                m.pop(key)
            else:
                m[key] = value

    with pytest.raises(InputError, match=match) as err:
        _check(tmp_path, change)
    assert "\n" not in str(err.value)


def test_a_mission_with_via_points_and_several_goals_passes_the_check(tmp_path: Path) -> None:
    from ugvplan.settings import Mission
    from ugvplan.workflow.config import check_config

    config = base_config()
    region = config["regions"]["tiny"]
    region["missions"]["across"].pop("goal")
    region["missions"]["across"].update(
        via=[[429505, 5150600]], goal_any=[[429515, 5150715], [429400, 5150720]]
    )
    (settings,) = check_config(
        config, REPO / "config" / "schema.yaml", base=tmp_path, fallback=REPO
    ).values()
    assert settings.missions["across"] == Mission(
        (429395.0, 5150595.0), ((429515.0, 5150715.0), (429400.0, 5150720.0)),
        via=((429505.0, 5150600.0),),
    )  # fmt: skip
