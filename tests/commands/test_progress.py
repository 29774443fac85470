"""The command line's progress bars: drawn on a terminal, absent when stderr is not one."""

from __future__ import annotations

import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios
import textwrap
import time
from pathlib import Path

import pytest

from ugvplan.commands.progress import progress_bar

SRC = str(Path(__file__).resolve().parents[2] / "src")

#: ``ugvplan evaluate`` with the evaluation replaced by three quick realizations, so that
#: the command's wiring of the bar is tested without computing a region.
_EVALUATE = textwrap.dedent(
    """
    import sys
    import ugvplan.evaluation.evaluate as ev
    from ugvplan.cli import main

    def fake(region, plan, out, overrides, progress=None, dem=None, workers=None):
        for k in range(3):
            progress(k + 1, 3, 0.01)
        return {"fake": True}

    ev.evaluate_plan = fake
    sys.exit(main(["evaluate", sys.argv[1], "--plan", sys.argv[2], "--out", sys.argv[3]]))
    """
)


def _folders(tmp_path: Path) -> list[str]:
    region, plan = tmp_path / "r", tmp_path / "p"
    region.mkdir()
    plan.mkdir()
    return [str(region), str(plan), str(tmp_path / "ev")]


def _read_all(fd: int, proc: subprocess.Popen) -> str:
    out = b""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # the slave end closed (Linux: EIO)
            break
        if not chunk:
            break
        out += chunk
    proc.wait(timeout=60)
    return out.decode(errors="replace")


def test_the_helper_draws_nothing_when_stderr_is_not_a_terminal(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with progress_bar(4, "realizations") as progress:
        for k in range(4):
            progress(k + 1, 4, 0.1)
    err = capsys.readouterr().err
    assert err == ""


def test_evaluate_draws_no_bar_into_a_pipe(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _EVALUATE, *_folders(tmp_path)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert '"fake": true' in proc.stdout
    assert "\r" not in proc.stderr and "realizations" not in proc.stderr
    assert "it/s" not in proc.stderr


def test_evaluate_draws_the_bar_on_a_terminal(tmp_path: Path) -> None:
    master, slave = pty.openpty()
    # a new pty is 0 columns wide, where tqdm draws nothing: give it a terminal's size
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    proc = subprocess.Popen(
        [sys.executable, "-c", _EVALUATE, *_folders(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=slave,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    os.close(slave)
    try:
        err = _read_all(master, proc)
    finally:
        os.close(master)
    assert proc.returncode == 0, err
    assert proc.stdout is not None and '"fake": true' in proc.stdout.read().decode()
    assert "realizations" in err
