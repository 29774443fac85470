"""Defaults shipped inside the package: the soil table and the vehicle profiles.

They are package data (``pyproject.toml``, ``[tool.setuptools.package-data]``), so a plain
``pip install`` has them wherever it puts ``ugvplan``. The workflow's ``config/soils`` and
``config/vehicles`` hold identical copies for users to edit (``tests/test_packaging.py``
checks that they do not drift).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def data_path(*parts: str) -> Path:
    """The shipped data file or folder ``ugvplan/data/<parts>`` as a filesystem path.

    Raises
    ------
    RuntimeError
        If ``ugvplan`` is imported from an archive (a zip) rather than from files: the
        loaders and numba's kernel cache need real files.
    """
    resource = files(__name__).joinpath(*parts)
    if not isinstance(resource, Path):
        raise RuntimeError(f"ugvplan must be installed as files, not imported from {resource}")
    return resource
