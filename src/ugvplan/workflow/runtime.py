"""What a job script imports: rule logging and the prefix of user errors.

Kept apart from the configuration checks so that a job loads neither jsonschema nor
pyproj nor the digest machinery.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from ugvplan.errors import InputError


@contextlib.contextmanager
def mission_error(region: str, mission: str) -> Iterator[None]:
    """Prefix a user error (:class:`InputError` or a subclass, which it keeps; nothing
    else) with the region and mission."""
    try:
        yield
    except InputError as exc:
        raise type(exc)(f"region {region}, mission {mission}: {exc}") from exc


@contextlib.contextmanager
def rule_logging(
    log_path: str | Path | None, name: str = "ugvplan", threads: int | None = None
) -> Iterator[logging.Logger]:
    """Send the ``ugvplan`` loggers to the rule's log file for the duration of a job.

    ``threads`` (the job's ``threads``) caps numba's thread pool, so that jobs running side
    by side do not each start a thread per core. A user error (:class:`InputError`: a bad
    input, a full disk) is one line, in the log and on stderr, and the job exits with
    code 2 (no traceback); any other exception is a bug: it is written to the log with its
    traceback and re-raised. Either way the job fails and Snakemake removes its partial
    outputs.
    """
    if threads is not None:
        import numba

        # NUMBA_NUM_THREADS (the pool's size) is missing from numba's type hints
        cap = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
        numba.set_num_threads(max(1, min(int(threads), cap)))
    root = logging.getLogger("ugvplan")
    root.setLevel(logging.INFO)
    handler: logging.Handler
    handler = (
        logging.FileHandler(log_path, mode="w") if log_path else logging.StreamHandler(sys.stderr)
    )
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root.addHandler(handler)
    log = logging.getLogger(name)
    start = time.perf_counter()
    try:
        yield log
        log.info("done in %.2f s", time.perf_counter() - start)
    except InputError as exc:
        log.error("failed after %.2f s: %s", time.perf_counter() - start, exc)
        print(f"ugvplan: error: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None
    except Exception:
        log.exception("failed after %.2f s", time.perf_counter() - start)
        raise
    finally:
        root.removeHandler(handler)
        handler.close()
