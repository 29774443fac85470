"""This process's resident memory: what a job reads of it to decide how much it may
hold at once (the held-out trade-off's threads, :mod:`ugvplan.evaluation.evaluate`)."""

from __future__ import annotations

import os
import threading
from pathlib import Path


def resident_bytes() -> int | None:
    """This process's resident memory in bytes (Linux's ``/proc/self/statm``), or None
    where the system does not tell it."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE")


class ResidentPeak:
    """The largest resident memory of this process while a ``with`` block runs, sampled
    every ``every_s`` seconds by a thread of its own (:func:`resident_bytes`; ``peak`` is
    None where the system does not tell it)."""

    def __init__(self, every_s: float = 0.1) -> None:
        self.every_s = every_s
        self.peak: int | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _take(self) -> None:
        now = resident_bytes()
        if now is not None:
            self.peak = now if self.peak is None else max(self.peak, now)

    def _sample(self) -> None:
        while not self._stop.wait(self.every_s):
            self._take()

    def __enter__(self) -> ResidentPeak:
        self._take()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self._take()
