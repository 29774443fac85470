"""Tests of ``ugvplan hyperpath`` run as a subprocess."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import pandas as pd
import pytest
from conftest import TEST_DATA

CASE1 = TEST_DATA / "case1_bell_network.csv"
CASE3 = TEST_DATA / "case3_grid_5x5.csv"

# Until every sub-command of ugvplan.cli exists, run the same main loop with hyperpath only.
_FALLBACK = """
import argparse, sys
from ugvplan.commands import hyperpath
from ugvplan.errors import InputError
p = argparse.ArgumentParser(prog="ugvplan")
sub = p.add_subparsers(dest="command", required=True)
hyperpath.register(sub)
args = p.parse_args(sys.argv[1:])
try:
    sys.exit(int(args.func(args) or 0))
except InputError as exc:
    print(f"ugvplan {args.command}: error: {exc}", file=sys.stderr)
    sys.exit(2)
"""


def _full_cli_available() -> bool:
    try:
        return all(
            importlib.util.find_spec(f"ugvplan.commands.{name}") is not None
            for name in ("hyperpath", "tessellate", "viewshed")
        )
    except ImportError:
        return False


def ugvplan(*args: str) -> subprocess.CompletedProcess:
    if _full_cli_available():
        cmd = [sys.executable, "-m", "ugvplan.cli", "hyperpath", *args]
    else:
        cmd = [sys.executable, "-c", _FALLBACK, "hyperpath", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_case1_with_speed_writes_output_and_summary(tmp_path):
    out = tmp_path / "out.csv"
    p = ugvplan(
        str(CASE1), "--origin", "1", "--destination", "4", "--length-unit-speed", "50",
        "--out", str(out),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["status"] == "ok"
    assert summary["route"] == [1, 2, 3, 4]
    assert summary["origin_cost"] == pytest.approx(3.9645833333333336, rel=1e-12)
    assert summary["links_with_flow"] == 5
    assert summary["links_scanned"] == 5
    table = pd.read_csv(out)
    assert list(table.columns) == ["tail", "head", "C", "R", "D", "accepted", "P"]
    assert table["C"].tolist() == [8, 16, 24, 10, 16]  # input columns unchanged
    assert table["accepted"].all()
    assert table["P"].tolist() == pytest.approx([0.625, 0.625 / 3, 0.375, 1.25 / 3, 0.7916667])


def test_case1_raw_and_dijkstra_heuristic():
    p = ugvplan(str(CASE1), "--origin", "1", "--destination", "4")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["route"] == [1, 2, 4]
    q = ugvplan(
        str(CASE1), "--origin", "1", "--destination", "4", "--length-unit-speed", "50",
        "--heuristic", "dijkstra",
    )  # fmt: skip
    assert q.returncode == 0, q.stderr
    s = json.loads(q.stdout)
    assert s["route"] == [1, 2, 3, 4]
    assert s["origin_cost"] == pytest.approx(3.9645833333333336, rel=1e-12)


@pytest.mark.parametrize(("scenario", "n_flow", "u1"), [("A", 19, 15.0767), ("C", 7, 10.5372)])
def test_case3_scenario_columns(scenario, n_flow, u1):
    p = ugvplan(
        str(CASE3), "--origin", "1", "--destination", "20",
        "--risk-column", f"R_{scenario}", "--delay-column", f"D_{scenario}",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["links_with_flow"] == n_flow
    assert s["origin_cost"] == pytest.approx(u1, abs=5e-5)


def test_weights_and_string_ids(tmp_path):
    net = tmp_path / "net.csv"
    net.write_text("tail,head,C,R,D,name\nA,B,1,0.5,1,x\nA,B,1,0,2,y\n")
    p = ugvplan(str(net), "--origin", "A", "--destination", "B", "--w-risk", "3")
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["route"] == ["A", "B"]
    assert s["origin_cost"] == pytest.approx(1.0 + 1.0 / 0.625)
    assert s["links_with_flow"] == 2


def test_unreachable_is_a_result_not_an_error(tmp_path):
    net = tmp_path / "net.csv"
    net.write_text("tail,head,C,R,D\n1,2,1,0,1\n3,4,1,0,1\n")
    p = ugvplan(str(net), "--origin", "1", "--destination", "4")
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s == {
        "status": "unreachable",
        "origin_cost": None,
        "route": [],
        "links_with_flow": 0,
        "links_scanned": 1,
    }


@pytest.mark.parametrize(
    ("content", "args", "message"),
    [
        ("tail,head,C,R\n1,2,1,0\n", [], "missing column 'D'"),
        ("tail,head,C,R,D\n1,2,1,0,abc\n2,3,1,0,1\n", [],
         "column 'D', row 0: 'abc' is not a number"),
        ("tail,head,C,R,D\n1,2,1,0,1\n2,3,1,1.5,1\n", [],
         "link 1 (2 -> 3): R = 1.5 is outside [0, 1]"),
        ("tail,head,C,R,D\n1,2,-1,0,1\n2,3,1,0,1\n", [], "link 0 (1 -> 2): C = -1.0 is negative"),
        ("tail,head,C,R,D\n1,2,1,0,-2\n2,3,1,0,1\n", [], "link 0 (1 -> 2): D = -2.0 is negative"),
        ("tail,head,C,R,D\n1,2,1,0,1\n2,3,1,0,1\n", ["--origin", "9"], "unknown origin 9"),
        ("tail,head,C,R,D\n1,2,1,0,1\n2,3,1,0,1\n", ["--origin", "x"], "unknown origin 'x'"),
        ("tail,head,C,R,D\n1,2,1,0,1\n", ["--length-unit-speed", "0"], "--length-unit-speed"),
        ("", [], "the file is empty"),
        ("tail,head,C,R,D\n1,2,1,0,1\n", ["--w-risk", "-1"], "--w-risk -1.0 must be"),
        ("tail,head,C,R_A,D\n1,2,1,0,1\n", [], "missing column 'R'"),
    ],
)  # fmt: skip
def test_bad_input_exits_2_with_one_line_and_no_output(tmp_path, content, args, message):
    net = tmp_path / "net.csv"
    net.write_text(content)
    out = tmp_path / "out.csv"
    base = {"--origin": "1", "--destination": "3"}
    for k in range(0, len(args), 2):
        base[args[k]] = args[k + 1]
    argv = [str(net), "--out", str(out)]
    for k, v in base.items():
        argv += [k, v]
    p = ugvplan(*argv)
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("ugvplan hyperpath: error: ")
    assert message in lines[0]
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [net]


def test_missing_file_exits_2(tmp_path):
    p = ugvplan(str(tmp_path / "nope.csv"), "--origin", "1", "--destination", "2")
    assert p.returncode == 2
    assert "no such file" in p.stderr


def _in_process(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    from ugvplan.cli import main

    rc = main(["hyperpath", str(CASE1), "--origin", "1", "--destination", "4", *argv])
    return rc, capsys.readouterr().err


def test_a_missing_out_folder_is_an_error_not_created(tmp_path, capsys):
    out = tmp_path / "nonexistent" / "x" / "out.csv"
    rc, err = _in_process(["--out", str(out)], capsys)
    assert rc == 2
    assert f"folder {out.parent} does not exist; create it first" in err
    assert not (tmp_path / "nonexistent").exists()


def test_an_existing_out_needs_force(tmp_path, capsys):
    out = tmp_path / "out.csv"
    out.write_text("mine\n")
    rc, err = _in_process(["--out", str(out)], capsys)
    assert rc == 2 and f"--out {out}: the file exists; pass --force" in err
    assert out.read_text() == "mine\n"
    rc, _ = _in_process(["--out", str(out), "--force"], capsys)
    assert rc == 0 and "accepted" in out.read_text()
