"""The search engines: the numba kernels, which share their binary heap in one file
because numba's cache is invalidated per file (:mod:`~ugvplan.engine.kernels`), the
modified Hyperstar (:mod:`~ugvplan.engine.hyperstar`) and shortest routes
(:mod:`~ugvplan.engine.shortest`), whose Python APIs call the kernels.
"""
