"""The command line's progress bars: a tqdm bar on stderr, only when stderr is a terminal.

The rule scripts never use it: their logs say "realization k/n in s" through the same
``progress(done, total, seconds)`` callbacks, and a bar's carriage returns would litter
them. A command that pipes or redirects stderr gets no bar either.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def progress_bar(total: int | None, desc: str) -> Iterator[Callable[[int, int, float], None]]:
    """A ``progress(done, total, seconds)`` callback that moves a bar of ``total`` steps.

    Parameters
    ----------
    total : int or None
        The number of steps, None when not yet known (the callbacks' ``total`` replaces it).
    desc : str
        The bar's label, e.g. ``"realizations"``.

    Yields
    ------
    callable
        ``progress(done, total, seconds)``: ``done`` steps of ``total`` are finished. It
        may be called from any thread. The bar is closed on leaving the block, and is
        disabled (draws nothing) when stderr is not a terminal.
    """
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit=desc, disable=not sys.stderr.isatty(), leave=False)

    def progress(done: int, total: int, seconds: float) -> None:
        if bar.total != total:
            bar.total = total
        bar.update(done - bar.n)

    try:
        yield progress
    finally:
        bar.close()
