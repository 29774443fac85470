"""This process's resident memory, as the held-out trade-off reads it to size its threads."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from ugvplan.io.memory import ResidentPeak, resident_bytes

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc: Linux")


def test_the_peak_sees_an_array_held_and_freed_within_the_block():
    """200 MB written, held a moment (the sampling thread's) and freed inside the block:
    the peak is at least that much above what was resident before, and what is resident
    after is back below it."""
    before = resident_bytes()
    assert before is not None and before > 0
    with ResidentPeak(every_s=0.01) as peak:
        a = np.ones(25_000_000)  # 200 MB, every page written
        held = resident_bytes()
        time.sleep(0.2)
        del a
    assert held is not None and held - before >= 150e6
    assert peak.peak is not None and peak.peak - before >= 150e6
    after = resident_bytes()
    assert after is not None and after < peak.peak
