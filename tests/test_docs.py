"""The documentation stands alone: every link and citation points into this repository.

* Every relative Markdown link ``[text](path)`` / ``[text](path#anchor)`` / ``(#anchor)``
  (and reference definition ``[id]: path``) of the tracked Markdown files (``README.md``,
  ``CONTRIBUTING.md``, ``docs/**/*.md``, …) resolves to a file or folder of the repository,
  and an anchor into a Markdown file to one of its headings (GitHub's slug rule).
* Every ``docs/….md`` path cited in code, rules, scripts and config exists, and a cited
  section (``docs/x.md``, Heading — or ``docs/x.md §N``) is a heading of that page.
* Nothing tracked outside the Markdown files refers to the external design notes or the
  shared folder they lived in, and no Markdown file cites a design note as a path.

Fast and offline: it reads the tracked text files (``git ls-files``; a walk of the
repository when git is not available).
"""

from __future__ import annotations

import re
import subprocess
import unicodedata
from functools import cache
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
SELF = Path(__file__).resolve()

#: Folders never scanned when walking the repository without git.
_SKIP_DIRS = {
    ".git", ".venv", "venv", "results", ".snakemake", "__pycache__", ".pytest_cache",
    ".ruff_cache", "node_modules", "build", "dist",
}  # fmt: skip
#: Where code cites the documentation.
CODE_DIRS = ("src", "scripts", "rules", "Snakefile", "config", "tests", "bench")
#: The external notes the code once cited (spelled in pieces so that this file does not
#: match itself).
EXTERNAL = re.compile(r"(?<![\w-])" + "design" + r"/|\.\./" + "shared")
DESIGN_NOTE = re.compile(r"(?<![\w-])" + "design" + r"/[\w./-]*\.md")


# --------------------------------------------------------------------------- files


def _git_files(*args: str) -> list[str]:
    try:
        out = subprocess.run(
            ["git", "-C", str(ROOT), "ls-files", "-z", *args],
            capture_output=True,
            check=True,
            timeout=30,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return []
    return [n for n in out.decode().split("\0") if n]


@cache
def tracked_files() -> tuple[Path, ...]:
    """The files a clone of the repository holds: the tracked ones and the new files git
    does not ignore (absolute paths that exist). Without git: every file of the
    repository outside the work folders."""
    names = _git_files()
    if names:
        names += _git_files("--others", "--exclude-standard")
        files = (ROOT / n for n in names)
    else:
        files = (
            p
            for p in ROOT.rglob("*")
            if p.is_file() and not _SKIP_DIRS.intersection(p.relative_to(ROOT).parts)
        )
    return tuple(sorted(p for p in files if p.is_file()))


@cache
def text(path: Path) -> str | None:
    """The file's text, or None for a binary or undecodable file."""
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


@cache
def markdown_files() -> tuple[Path, ...]:
    """The Markdown files of the repository (README.md, CONTRIBUTING.md, docs/**/*.md, …)."""
    return tuple(p for p in tracked_files() if p.suffix.lower() == ".md")


def code_files() -> list[Path]:
    out = []
    for p in tracked_files():
        rel = p.relative_to(ROOT)
        if p == SELF or p.suffix.lower() == ".md" or rel.parts[0] not in CODE_DIRS:
            continue
        if text(p) is not None:
            out.append(p)
    return out


def rel(p: Path) -> str:
    return p.relative_to(ROOT).as_posix()


# --------------------------------------------------------------------------- markdown


_FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")


def strip_fences(md: str) -> str:
    """The Markdown without fenced code blocks (their lines kept empty, so that line
    numbers still count)."""
    out, fence = [], None
    for line in md.split("\n"):
        m = _FENCE.match(line)
        if fence is None and m:
            fence = m.group(1)[0] * len(m.group(1))
            out.append("")
        elif fence is not None:
            if line.strip().startswith(fence) and set(line.strip()) <= {fence[0]}:
                fence = None
            out.append("")
        else:
            out.append(line)
    return "\n".join(out)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: the rendered text lower-cased, punctuation removed
    (letters, digits, marks, ``_``, ``-`` and spaces kept), each space a ``-``."""
    t = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links, images: their text
    t = re.sub(r"<[^>]+>", "", t)  # inline HTML
    t = t.strip().lower()
    keep = []
    for ch in t:
        cat = unicodedata.category(ch)
        if ch in "-_ " or cat[0] in "LNM":
            keep.append(ch)
    return "".join(keep).replace(" ", "-")


_HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.*?)[ \t]*(?:[ \t]#+[ \t]*)?$")


@cache
def headings(path: Path) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(heading texts, their anchors with GitHub's -1, -2 … for repeats) of a Markdown file."""
    texts, anchors, seen = [], [], {}
    for line in strip_fences(path.read_text(encoding="utf-8")).split("\n"):
        m = _HEADING.match(line)
        if not m:
            continue
        h = m.group(2).strip()
        s = slug(h)
        n = seen.get(s, 0)
        seen[s] = n + 1
        texts.append(h)
        anchors.append(s if n == 0 else f"{s}-{n}")
    for name in re.findall(r"<a\s+(?:name|id)=\"([^\"]+)\"", path.read_text(encoding="utf-8")):
        anchors.append(name)
    return tuple(texts), tuple(anchors)


_LINK = re.compile(r"\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+[\"'(][^)]*)?\)")
_REFDEF = re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)", re.M)
_SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:|^//")


def links(md: str) -> list[tuple[int, str]]:
    """(line number, target) of every inline link, image and reference definition."""
    body = strip_fences(md)
    found = [(m.start(1), m.group(1)) for m in _LINK.finditer(body)]
    found += [(m.start(1), m.group(1)) for m in _REFDEF.finditer(body)]
    return [(body.count("\n", 0, pos) + 1, target) for pos, target in sorted(found)]


def resolve(source: Path, target: str) -> Path:
    """Where a relative link of ``source`` points (``/x`` is relative to the repository)."""
    path = unquote(target)
    if path.startswith("/"):
        return ROOT / path.lstrip("/")
    return source.parent / path


def in_repository(p: Path) -> bool:
    """An existing file or folder inside the repository (and tracked, when git knows)."""
    p = Path(p).resolve()
    try:
        p.relative_to(ROOT)
    except ValueError:
        return False
    if not p.exists():
        return False
    tracked = tracked_files()
    if p.is_dir():
        return any(t.is_relative_to(p) for t in tracked)
    return p in tracked


def anchor_error(page: Path, anchor: str) -> str | None:
    anchor = unquote(anchor)
    _, anchors = headings(page)
    if anchor in anchors or anchor.lower() in anchors:
        return None
    return f"no heading with anchor #{anchor} in {rel(page)}"


def check_link(source: Path, target: str) -> str | None:
    """None when the link resolves, else why not."""
    if not target or _SCHEME.match(target):
        return None
    path, _, anchor = target.partition("#")
    page = source if path == "" else resolve(source, path)
    if path and not in_repository(page):
        where = page.resolve()
        how = "does not exist" if not where.exists() else "is ignored by git (not in a clone)"
        return f"{path} {how} (resolved to {where})"
    if anchor and page.suffix.lower() == ".md" and page.is_file():
        return anchor_error(page, anchor)
    return None


MARKDOWN = list(markdown_files())


@pytest.mark.parametrize("path", MARKDOWN, ids=rel)
def test_markdown_links_resolve(path: Path) -> None:
    bad = []
    for line, target in links(path.read_text(encoding="utf-8")):
        why = check_link(path, target)
        if why:
            bad.append(f"{rel(path)}:{line}: [..]({target}): {why}")
    assert not bad, "broken links:\n" + "\n".join(bad)


# --------------------------------------------------------------------------- citations


#: ``docs/x.md``, Heading: a capitalised run of words after the comma, of which some
#: leading words must be a heading (the text goes on after the name in prose)
_SECTION = re.compile(r"(docs/[\w./-]+\.md)`{0,2}, +([A-Z][\w'’-]*(?: [\w'’-]+){0,7})")
#: ``docs/x.md`` §3.1 (or a bare §3.1 inside a Markdown file: its own sections)
_PARAGRAPH = re.compile(r"(?:(docs/[\w./-]+\.md)`{0,2}\s*)?§\s*(\d+(?:\.\d+)*)")
_DOC_PATH = re.compile(r"(?<![\w./-])(docs/[\w./-]+\.md)")


def joined(source: str) -> str:
    """Text with continuation lines joined (docstring indentation, ``#`` comment marks)."""
    return re.sub(r"[ \t]*\n[ \t]*(?:#+:?[ \t]*)?", " ", source)


def section_error(page: Path, words: str) -> str | None:
    """None when some leading words of ``words`` name a heading of ``page``."""
    _, anchors = headings(page)
    parts = words.split(" ")
    for k in range(len(parts), 0, -1):
        name = " ".join(parts[:k]).strip(" -")
        if name and slug(name) in anchors:
            return None
    return f"{rel(page)} has no section named by {words!r}"


def paragraph_error(page: Path, number: str) -> str | None:
    texts, _ = headings(page)
    if any(re.match(rf"{re.escape(number)}(?:[.)]|\s|$)", t) for t in texts):
        return None
    return f"{rel(page)} has no section numbered {number}"


def citation_errors(path: Path, source: str, own_page: Path | None) -> list[str]:
    """Broken ``docs/…`` paths, sections and § numbers cited in one file."""
    bad = []
    body = joined(source)
    for m in _DOC_PATH.finditer(body):
        if not in_repository(ROOT / m.group(1)):
            bad.append(f"{rel(path)}: cites {m.group(1)}, which is not in the repository")
    for m in _SECTION.finditer(body):
        page = ROOT / m.group(1)
        if page.is_file():
            why = section_error(page, m.group(2))
            if why:
                bad.append(f"{rel(path)}: cites {m.group(0)!r}: {why}")
    for m in _PARAGRAPH.finditer(body):
        page = ROOT / m.group(1) if m.group(1) else own_page
        if page is None:
            bad.append(f"{rel(path)}: '§{m.group(2)}' cites no page of this repository")
        elif page.is_file():
            why = paragraph_error(page, m.group(2))
            if why:
                bad.append(f"{rel(path)}: cites '§{m.group(2)}': {why}")
    return bad


@pytest.mark.parametrize("path", code_files(), ids=rel)
def test_code_cites_existing_docs(path: Path) -> None:
    bad = citation_errors(path, text(path) or "", None)
    assert not bad, "broken citations:\n" + "\n".join(bad)


@pytest.mark.parametrize("path", MARKDOWN, ids=rel)
def test_markdown_cites_existing_docs(path: Path) -> None:
    md = strip_fences(path.read_text(encoding="utf-8"))
    bad = citation_errors(path, md, path)
    bad += [
        f"{rel(path)}: cites {m.group(0)}, an external design note (not in the repository)"
        for m in DESIGN_NOTE.finditer(md)
    ]
    assert not bad, "broken citations:\n" + "\n".join(bad)


def test_nothing_outside_markdown_refers_to_the_external_notes() -> None:
    bad = []
    for p in tracked_files():
        if p == SELF or p.suffix.lower() == ".md":
            continue
        t = text(p)
        if t is None:
            continue
        for m in EXTERNAL.finditer(t):
            line = t.count("\n", 0, m.start()) + 1
            bad.append(f"{rel(p)}:{line}: {t.splitlines()[line - 1].strip()[:100]}")
    assert not bad, "references to files outside the repository:\n" + "\n".join(bad)


# --------------------------------------------------------------------------- the checker


def test_the_checker_itself(tmp_path: Path) -> None:
    """The slug rule and the link, section and § checks on known cases."""
    assert slug("Ring-2 flank piece") == "ring-2-flank-piece"
    assert slug("Corrections to the thesis' algorithm") == "corrections-to-the-thesis-algorithm"
    assert slug("`summary.json`") == "summaryjson"
    assert slug("Exposure probability p and R_max") == "exposure-probability-p-and-r_max"
    assert slug("A* guidance") == "a-guidance"
    risk = "4-risk-over-members-ugvplanmodelsrisk"
    assert slug("4. Risk over members (`ugvplan.models.risk`)") == risk
    assert slug("[Link](x.md) — here") == "link--here"
    md = "a [x](y.md#z) b\n```\n[not](a link)\n```\n![img](i.png) [r]: ref.md\n[ref]: r.md\n"
    assert links(md) == [(1, "y.md#z"), (5, "i.png"), (6, "r.md")]
    speed = ROOT / "docs" / "models" / "speed.md"
    assert check_link(speed, "#no-go-rules") is None
    assert check_link(speed, "#not-a-heading") is not None
    assert check_link(speed, "../mobility.md#vehicle-profiles-configvehiclesyaml") is None
    assert check_link(speed, "../missing.md") is not None
    assert check_link(speed, "https://example.org/x.md") is None
    assert citation_errors(speed, "``docs/models/speed.md``, NO-GO rules; more", None) == []
    assert citation_errors(speed, "# see docs/models/speed.md, Soil table\nTABLE = {", None) == []
    assert citation_errors(speed, "(``docs/models/speed.md``, Time\n    conventions)", None) == []
    assert citation_errors(speed, "docs/models/speed.md, No such part)", None)
    assert citation_errors(speed, "see the spec §1.5", None)
    assert citation_errors(speed, "docs/models/speed.md §3", None)
    assert EXTERNAL.search("see " + "design" + "/hyperstar.md") and not EXTERNAL.search("redesign/")
