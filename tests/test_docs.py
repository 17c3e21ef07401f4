"""The README and docs/ tell the truth about the repository: links, anchors, paths, names.

Every relative link resolves to a file, every ``#anchor`` to a heading of its target
(GitHub's heading ids), every repository path named in backticks or in a code block
exists, every dotted ``app.…`` name imports, and the speed figures are the ones
``benchmarks/readme_tables.py`` writes from ``docs/bench/*.json``.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PREFIXES = ("app/", "docs/", "scenes/", "robot/", "tests/", "benchmarks/", "scripts/")
# Named by the recipes in docs/development.md for the design being built in parallel
# (the UI rooms' narrow interface); drop an entry once its file exists.
PENDING = {"app/ui/context.py"}

_FENCE = re.compile(r"^```.*?^```", re.M | re.S)
_LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_CODE = re.compile(r"`([^`]+)`")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.M)
_DOTTED = re.compile(r"^app(?:\.[A-Za-z_]\w*)+")


def _prose(text: str) -> str:
    """The text with fenced code blocks blanked (headings and links in them do not count)."""
    return _FENCE.sub("", text)


def slug(heading: str) -> str:
    """GitHub's id for a heading: inline markup dropped, lower case, punctuation removed
    (letters, digits, spaces, '-' and '_' kept), spaces as '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link keeps its text
    text = re.sub(r"[`*]", "", text).replace("\\", "").lower()
    kept = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in ("L", "N"))
    return kept.replace(" ", "-")


def anchors(doc: Path) -> set[str]:
    """Every heading id of ``doc``, repeats numbered as GitHub does (-1, -2, ...)."""
    seen: dict[str, int] = {}
    out = set()
    for m in _HEADING.finditer(_prose(doc.read_text(encoding="utf-8"))):
        s = slug(m.group(2))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def links(doc: Path) -> list[str]:
    return _LINK.findall(_prose(doc.read_text(encoding="utf-8")))


def named_paths(doc: Path) -> set[str]:
    """Repository paths named in backticks or in code blocks (tokens that start with one
    of the repository's top-level folders)."""
    text = doc.read_text(encoding="utf-8")
    spans = [m.group(1) for m in _CODE.finditer(_prose(text))]
    spans += [m.group(0) for m in _FENCE.finditer(text)]
    out = set()
    for span in spans:
        for token in re.split(r"[\s,=]+", span):
            token = token.strip("\"'()[]{};:.")
            if token.startswith(PREFIXES) and not re.search(r"[<>{}$…]", token):
                out.add(token)
    return out


def dotted_names(doc: Path) -> set[str]:
    text = _prose(doc.read_text(encoding="utf-8"))
    return {m.group(0) for s in _CODE.findall(text) if (m := _DOTTED.match(s.strip()))}


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_relative_link_and_anchor_resolves(doc: Path) -> None:
    """Each relative link names an existing file, and its #anchor a heading in it."""
    bad = []
    for target in links(doc):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and (dest.suffix != ".md" or anchor not in anchors(dest)):
            bad.append(f"{target}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not bad, f"{doc.relative_to(ROOT)}: " + "; ".join(bad)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_named_repository_path_exists(doc: Path) -> None:
    """`app/...`, `docs/...`, `tests/...` and the like name files or folders that exist."""
    missing = sorted(
        p
        for p in named_paths(doc) - PENDING
        if not (any(ROOT.glob(p)) if "*" in p else (ROOT / p).exists())
    )
    assert not missing, f"{doc.relative_to(ROOT)} names missing paths: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_dotted_app_name_imports(doc: Path) -> None:
    """`app.planning.export.load_trajectory` and the like are real modules or attributes."""
    bad = sorted(n for n in dotted_names(doc) if not _resolves(n))
    assert not bad, f"{doc.relative_to(ROOT)} names what does not import: {bad}"


def test_the_checks_catch_what_they_are_for(tmp_path: Path) -> None:
    """The extractors see a broken link, a missing anchor, a stale path and a dead name."""
    doc = tmp_path / "x.md"
    doc.write_text(
        "# Scene format\n\n## From CAD: `narrowspace import`\n\n"
        "See [a](missing.md), [b](#from-cad-narrowspace-import), `app/collision.py` and\n"
        "`app.search.astar`.\n\n```\npython benchmarks/nope.py\n# not a heading\n```\n",
        encoding="utf-8",
    )
    assert anchors(doc) == {"scene-format", "from-cad-narrowspace-import"}
    assert links(doc) == ["missing.md", "#from-cad-narrowspace-import"]
    assert named_paths(doc) == {"app/collision.py", "benchmarks/nope.py"}
    assert dotted_names(doc) == {"app.search.astar"} and not _resolves("app.search.astar")
    assert _resolves("app.planning.search.astar")
    assert slug("The paper's results, reproduced") == "the-papers-results-reproduced"
    assert slug("Which reading of the paper reproduces its claims?") == (
        "which-reading-of-the-paper-reproduces-its-claims"
    )


def test_the_readme_test_command_is_what_ci_runs() -> None:
    """.ci/run runs "the README's test command": the README still shows it."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert 'pip install -e ".[test]" && python -m pytest' in readme
    assert 'python -m pip install -q -e ".[test]"' in ci and "\npython -m pytest" in ci


def _readme_tables():
    spec = importlib.util.spec_from_file_location(
        "readme_tables", ROOT / "benchmarks" / "readme_tables.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_speed_figures_are_the_benchmarks_own() -> None:
    """docs/speed.md and the README's summary are what readme_tables.py writes from
    docs/bench/*.json: rerun `python benchmarks/readme_tables.py` after a benchmark."""
    tables = _readme_tables()
    assert (ROOT / "docs" / "speed.md").read_text(encoding="utf-8") == tables.speed_md()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert tables.with_summary(readme, tables.readme_summary()) == readme
    assert tables.main(["--check"]) == 0
