"""Code digests: a rule's ``params: code=`` entry, so that editing a package module re-runs
exactly the rules that use it (Snakemake itself only tracks the rule's own script)."""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

#: The ``ugvplan`` package folder.
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ugvplan"):
            names.add(node.module)
            for alias in node.names:
                names.add(f"{node.module}.{alias.name}")
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names if a.name.startswith("ugvplan"))
    return names


def _module_file(name: str) -> Path | None:
    parts = name.split(".")[1:]
    if not parts:
        return PACKAGE_DIR / "__init__.py"
    rel = Path(*parts)
    for cand in (PACKAGE_DIR / rel.with_suffix(".py"), PACKAGE_DIR / rel / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def code_digest(*modules: str) -> str:
    """SHA-256 (first 16 hex digits) of the source of ``modules`` and every ``ugvplan``
    module they import, transitively.

    Passed as a ``params:`` entry so that editing a library function re-runs exactly the
    rules that use it (Snakemake only tracks the rule's own script).
    """
    todo = [m if m.startswith("ugvplan") else f"ugvplan.{m}" for m in modules]
    seen: dict[str, Path] = {}
    while todo:
        name = todo.pop()
        path = _module_file(name)
        if path is None or name in seen:
            continue
        seen[name] = path
        todo.extend(_imports(path) - set(seen))
    h = hashlib.sha256()
    for name in sorted(seen):
        h.update(name.encode())
        h.update(seen[name].read_bytes())
    return h.hexdigest()[:16]
