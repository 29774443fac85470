"""The search engines: the numba kernels, which share their binary heap in one file
because numba's cache is invalidated per file (:mod:`~ugvplan.engine.kernels`), the
modified Hyperstar (:mod:`~ugvplan.engine.hyperstar`) and shortest routes
(:mod:`~ugvplan.engine.shortest`), whose Python APIs call the kernels.
"""

import numpy as np


def index_dtype(n: int) -> type[np.signedinteger]:
    """The integer type of positions in arrays of ``n`` elements: int32 below 2³¹ (half
    the memory of numpy's default int64, which arrays over every arc of a big region
    feel), int64 above."""
    return np.int32 if n < 2**31 else np.int64


def search_floats(a: object) -> np.ndarray:
    """``a`` as a contiguous float array for the search kernels: float32 kept as it is
    (the kernels add it to float64 labels and distances, which gives exactly what its
    float64 copy would, for half the memory and no copy per search), anything else as
    float64."""
    arr = np.asarray(a)
    dtype = arr.dtype if arr.dtype in (np.float32, np.float64) else np.float64
    return np.ascontiguousarray(arr, dtype=dtype)


def sorted_unique(a: np.ndarray) -> np.ndarray:
    """The distinct values of ``a``, sorted: ``np.unique`` by a sort (with millions of
    distinct ids, numpy 2.4's hash-based ``np.unique`` is ~25× slower than a sort)."""
    s = np.sort(a)
    return s[np.concatenate(([True], s[1:] != s[:-1]))] if s.size else s
