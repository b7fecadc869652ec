"""The docs are reference, not a lab notebook: every page of README.md, docs/ and docs/experiments/
is short, names no scratch paths, dates nothing by the project's own work periods, and every link
and repository path it gives exists.

Each rule is checked on every page; a page a rule does not hold for yet fails it unless it is in
PENDING (below), which must stay short and shrink to nothing.
"""

from __future__ import annotations

import functools
import glob
import os
import re
import subprocess

import pytest
from markdown_it import MarkdownIt

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAGES = ["README.md"] + sorted(os.path.relpath(p, ROOT) for p in
                               glob.glob(os.path.join(ROOT, "docs", "**", "*.md"), recursive=True))
MAX_LINES = 600

# Pages still being rewritten by other tasks, and the rules they may fail until then.
# Remove an entry as soon as its page is rewritten; the test fails for an entry that passes.
PENDING = {
}

# Dating by the project's own work periods ("session 11", "the session-5 machine", "this
# session"); a WebXR session and the like are not matched.
DATING = re.compile(
    r"\bsessions?[ -]?\d+|\bsession's\b|"
    r"\b(?:this|last|previous|next|first|second|third|fourth|fifth|sixth|earlier|later|same|each|every)"
    r"\s+sessions?\b(?!\s*(?:=|\())",
    re.IGNORECASE)
# Top-level entries of the repository a path in the docs can start with.
TOP = ("engine", "plugins", "flows", "conf", "tests", "docs", "viewer", ".ci")
_TOPS = "|".join(re.escape(t) for t in TOP)
PATH = re.compile(rf"^(?:\./)?(?:{_TOPS})/[\w.\-/]*$|^(?:README\.md|pyproject\.toml)$")
BARE = re.compile(rf"(?<![\w/.$<{{\-])((?:{_TOPS})/[\w.\-/]*[\w/])")
PLACEHOLDER = re.compile(r"[A-Z]{2,}|<|\*|\.\.\.|\{")  # conf/suite/NAME.yaml, outputs/<flow>/
MD_NAME = re.compile(r"(?<![\w/.\-])([\w\-]+\.md)\b")  # a page named without its folder: GUIDE.md


def _read(page: str) -> str:
    return open(os.path.join(ROOT, page), encoding="utf-8").read()


def _applies(page: str, rule: str) -> bool:
    return rule not in PENDING.get(page, set())


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to dashes."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(page: str) -> set[str]:
    out, seen = set(), {}
    for line in _read(page).splitlines():
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            slug = _slug(m.group(1))
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def _tokens(page: str):
    """(kind, text, line) for every link target and inline code span outside code blocks, and
    every text run (for bare paths in prose)."""
    for tok in MarkdownIt("commonmark").parse(_read(page)):
        if tok.type != "inline":
            continue
        line = tok.map[0] + 1
        for child in tok.children or []:
            if child.type == "link_open":
                yield "link", child.attrs.get("href", ""), line
            elif child.type == "code_inline":
                yield "code", child.content, line
            elif child.type == "text":
                yield "text", child.content, line


def _exists(path: str) -> bool:
    """A file or folder of the checkout, or an output location git ignores (outputs/, ...)."""
    return os.path.exists(os.path.join(ROOT, path.rstrip("/"))) or _ignored(path)


@functools.cache
def _ignored(path: str) -> bool:
    try:
        return subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT).returncode == 0
    except OSError:  # no git: only existing paths count
        return False


def test_pending_pages_exist_and_still_need_it():
    """An entry of PENDING is a page that fails that rule today; a fixed page leaves the list."""
    for page, rules in PENDING.items():
        assert page in PAGES, f"{page} is pending but does not exist: drop it from PENDING"
        text = _read(page)
        still = {r for r, bad in (("lines", len(text.splitlines()) > MAX_LINES),
                                  ("dating", bool(DATING.search(text))),
                                  ("tmp", "/tmp/" in text),
                                  ("paths", bool(_path_problems(page)))) if bad}
        assert rules <= still, f"{page} passes {sorted(rules - still)} now: drop that from PENDING"


@pytest.mark.parametrize("page", PAGES)
def test_page_is_short(page):
    if _applies(page, "lines"):
        n = len(_read(page).splitlines())
        assert n <= MAX_LINES, f"{page}: {n} lines (at most {MAX_LINES}; history belongs in git)"


@pytest.mark.parametrize("page", PAGES)
def test_no_scratch_paths(page):
    if _applies(page, "tmp"):
        bad = [f"{page}:{i}" for i, line in enumerate(_read(page).splitlines(), 1) if "/tmp/" in line]
        assert not bad, f"/tmp/ paths in {bad}: write DIR or a folder the reader chooses"


@pytest.mark.parametrize("page", PAGES)
def test_no_dating_by_work_periods(page):
    if _applies(page, "dating"):
        bad = [f"{page}:{i}: {m.group(0)!r}" for i, line in enumerate(_read(page).splitlines(), 1)
               for m in [DATING.search(line)] if m]
        assert not bad, f"dated by work periods: {bad}"


@pytest.mark.parametrize("page", PAGES)
def test_links_and_paths_exist(page):
    if _applies(page, "paths"):
        bad = _path_problems(page)
        assert not bad, "\n".join(bad)


def _path_problems(page: str) -> list[str]:
    here = os.path.dirname(page)
    bad = []
    for kind, text, line in _tokens(page):
        if kind == "link":
            if re.match(r"^[a-z][a-z0-9+.\-]*:", text) or not text:
                continue  # http:, mailto: ...
            target, _, anchor = text.partition("#")
            target = os.path.normpath(os.path.join(here, target)) if target else page
            if not _exists(target):
                bad.append(f"{page}:{line}: link {text!r}: no file {target}")
            elif anchor and target.endswith(".md") and anchor not in _anchors(target):
                bad.append(f"{page}:{line}: link {text!r}: {target} has no heading #{anchor}")
        elif kind == "code":
            path = text.strip()
            if PATH.match(path) and not PLACEHOLDER.search(path) and not _exists(path):
                bad.append(f"{page}:{line}: `{path}` does not exist")
        else:
            for m in BARE.finditer(text):
                path = m.group(1)
                if not PLACEHOLDER.search(path) and not _exists(path):
                    bad.append(f"{page}:{line}: {path} does not exist")
            for m in MD_NAME.finditer(text):
                name = m.group(1)
                if not any(_exists(os.path.join(d, name)) for d in (here, "", "docs")):
                    bad.append(f"{page}:{line}: {name} is no page of the repository")
    return bad


@pytest.mark.parametrize("preset", sorted(os.path.relpath(p, ROOT) for p in
                                           glob.glob(os.path.join(ROOT, "conf", "**", "*.yaml"),
                                                     recursive=True)))
def test_presets_name_no_scratch_paths_or_work_periods(preset):
    """A preset's header says what it is for and which data chose its values, not its history."""
    bad = [f"{preset}:{i}: {line.strip()}" for i, line in enumerate(_read(preset).splitlines(), 1)
           if "/tmp/" in line or DATING.search(line)]
    assert not bad, "\n".join(bad)


def test_architecture_maps_every_engine_module():
    """docs/architecture.md's module table names every module and subpackage of engine/."""
    text = _read("docs/architecture.md")
    table = text[text.index("## Modules of the engine"):]
    table = table[:table.index("\n## ", 1)]
    named = set(re.findall(r"^\| `([\w/]+(?:\.py)?)`", table, re.M))
    modules = {n for n in os.listdir(os.path.join(ROOT, "engine"))
               if n.endswith(".py") and n != "__init__.py"}
    modules |= {n + "/" for n in os.listdir(os.path.join(ROOT, "engine"))
                if os.path.isfile(os.path.join(ROOT, "engine", n, "__init__.py"))}
    assert modules - named == set(), f"engine modules missing from docs/architecture.md: {modules - named}"
    assert named - modules == set(), f"docs/architecture.md names modules engine/ lacks: {named - modules}"


def test_the_rules_catch_what_they_are_for():
    """The patterns themselves: dating and paths that must be found, and text that must not be."""
    for dated in ("in session 11", "Session 12: one sign", "the session-5 machine", "sessions 8 and 9",
                  "this session", "the first session's planner", "session's code"):
        assert DATING.search(dated), dated
    for fine in ("a real WebXR session", "the session ends", "session = prefect.Session()"):
        assert not DATING.search(fine), fine
    assert PATH.match("engine/ranges.py") and PATH.match("README.md") and not PATH.match("doorway run")
    assert [m.group(1) for m in BARE.finditer("see engine/cache.py, and docs/tour.md.")] == \
        ["engine/cache.py", "docs/tour.md"]
    assert PLACEHOLDER.search("conf/suite/NAME.yaml") and PLACEHOLDER.search("outputs/<flow>/")
    assert [m.group(1) for m in MD_NAME.finditer("GUIDE.md's layout; see docs/tour.md")] == ["GUIDE.md"]
    assert _exists("engine/ranges.py") and _exists("outputs/panofloor/") and not _exists("engine/nope.py")
    assert _slug("Runs and sweeps") == "runs-and-sweeps" and _slug("`ldm` v3: how") == "ldm-v3-how"
