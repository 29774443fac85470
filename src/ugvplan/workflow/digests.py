"""Code digests: a rule's ``params: code=`` entry, so that editing a package module re-runs
exactly the rules that use it (Snakemake itself only tracks the rule's own script)."""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path

#: The ``ugvplan`` package folder.
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def _is_type_checking(node: ast.If) -> bool:
    """Whether ``node`` is ``if TYPE_CHECKING:`` (imports for the type checker only)."""
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path) -> frozenset[str]:
    """The ``ugvplan`` modules a file imports at run time (at the top or in a function;
    not the imports under ``if TYPE_CHECKING:``, whose ``else:`` branch counts)."""
    return _imports_in(path.read_text())


@functools.cache
def _imports_in(source: str) -> frozenset[str]:
    """:func:`_imports` of a module's source, parsed once per process for the same text
    (the Snakefile asks for the digests of several rules, which share most modules)."""
    names = set()
    todo: list[ast.AST] = [ast.parse(source)]
    while todo:
        node = todo.pop()
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ugvplan"):
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names if a.name.startswith("ugvplan"))
        elif isinstance(node, ast.If) and _is_type_checking(node):
            todo.extend(node.orelse)
            continue
        todo.extend(ast.iter_child_nodes(node))
    return frozenset(names)


def _module_files(name: str, whole_package: bool = True) -> list[Path]:
    """The file of module ``name``; for a subpackage, every module in it
    (``whole_package``) or its ``__init__.py`` alone (what importing a name from the
    package runs: ``from ugvplan.engine import index_dtype`` does not import
    ``ugvplan.engine.hyperstar``)."""
    parts = name.split(".")[1:]
    rel = Path(*parts) if parts else Path()
    module = PACKAGE_DIR / rel.with_suffix(".py") if parts else None
    if module is not None and module.is_file():
        return [module]
    init = PACKAGE_DIR / rel / "__init__.py"
    if init.is_file():
        return sorted((PACKAGE_DIR / rel).rglob("*.py")) if whole_package else [init]
    return []


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE_DIR).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(["ugvplan", *parts])


def code_digest(*modules: str) -> str:
    """SHA-256 (first 16 hex digits) of the source of ``modules`` (a module, or a
    subpackage: all its modules) and every ``ugvplan`` module they import, transitively.

    Passed as a ``params:`` entry so that editing a library function re-runs exactly the
    rules that use it (Snakemake only tracks the rule's own script). A rule names the
    subpackage it stands on (``ugvplan.evaluation``: editing the evaluation re-runs only
    the evaluations) or, where a subpackage serves stages that must not re-run each other
    (``ugvplan.models``: the speed model and the line of sight), its modules. An import of
    a subpackage's name follows its ``__init__.py`` (and what that imports), not every
    module in it.
    """
    named = [m if m.startswith("ugvplan") else f"ugvplan.{m}" for m in modules]
    todo = [(name, True) for name in named]
    done: dict[str, bool] = {}  # name → followed as a whole package
    seen: dict[str, Path] = {}
    while todo:
        name, whole = todo.pop()
        if name in done and (done[name] or not whole):
            continue  # a package named after an import of it still counts whole
        done[name] = whole
        for path in _module_files(name, whole):
            key = _module_name(path)
            if key not in seen:
                seen[key] = path
                todo.extend((imported, False) for imported in _imports(path) - done.keys())
    h = hashlib.sha256()
    for name in sorted(seen):
        h.update(name.encode())
        h.update(seen[name].read_bytes())
    return h.hexdigest()[:16]
